"""The README's parameter tables are the nodes' declared parameters (names,
defaults, ranges, read-only, descriptions), as tools/readme_params.py renders them."""

import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
TOOL = REPO / "tools" / "readme_params.py"


def _check(readme: Path) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-P", str(TOOL), "--check", str(readme)], capture_output=True,
                          text=True, timeout=60)


def test_readme_tables_match_the_declarations():
    proc = _check(REPO / "README.md")
    assert proc.returncode == 0, proc.stdout + proc.stderr


def test_a_wrong_default_or_a_missing_table_is_caught(tmp_path):
    text = (REPO / "README.md").read_text()
    assert text.count("| gamma | `") == 1  # the planner's gamma row
    wrong = tmp_path / "wrong.md"
    wrong.write_text(text.replace("| gamma | `", "| gamma | `9"))
    proc = _check(wrong)
    assert proc.returncode == 1 and "planner_node" in proc.stdout and "fc_sim_node" not in proc.stdout

    start = text.index("<!-- params: fc_sim_node -->")
    missing = tmp_path / "missing.md"
    missing.write_text(text[:start] + text[text.index("<!-- /params -->", start) + len("<!-- /params -->"):])
    proc = _check(missing)
    assert proc.returncode == 2 and "no <!-- params: NODE --> block for fc_sim_node" in proc.stderr
