"""The compiled and the pure build of the cores (fc_native): the install
loads what its build compiled, both give the same runs and plans, and a
compiled module that does not load falls back to source, saying so once."""

import importlib
import importlib.machinery
import json
import os
import pathlib
import subprocess
import sys
import textwrap

import pytest

import fc_native

TESTS = pathlib.Path(__file__).parent
COMPILED = fc_native.built_compiled()


def _run(code_or_path: str | pathlib.Path, pure: bool, cwd=None, extra_path=()) -> subprocess.CompletedProcess:
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(TESTS), *map(str, extra_path)]))
    env.pop(fc_native.PURE_ENV, None)
    if pure:
        env[fc_native.PURE_ENV] = "1"
    args = [str(code_or_path)] if isinstance(code_or_path, pathlib.Path) else ["-c", code_or_path]
    return subprocess.run([sys.executable, *args], env=env, cwd=cwd, capture_output=True, text=True, timeout=300)


def test_the_install_loads_the_modules_its_build_compiled():
    """Every module the build compiled loads as an extension module (as its
    source when FC_ESC_PURE is set); a pure build compiled none."""
    pure = fc_native.pure_requested() or not COMPILED
    for name in COMPILED or ["fc_sim_node.lanes", "planner_node.search"]:
        path = importlib.import_module(name).__file__
        assert path is not None and path.endswith(".py") == pure, (name, path)
    package_builds = {fc_native.BUILDS[p] for p in ("fc_sim_node", "planner_node")}
    assert package_builds == {"pure" if pure else "compiled"}


@pytest.mark.skipif(not COMPILED, reason="a pure build: nothing compiled to compare with")
def test_compiled_and_pure_builds_give_identical_runs_and_plans():
    compiled, pure = (_run(TESTS / "helpers" / "parity.py", pure=p) for p in (False, True))
    assert compiled.returncode == 0 and pure.returncode == 0, compiled.stderr + pure.stderr
    got, want = json.loads(compiled.stdout), json.loads(pure.stdout)
    assert set(got.pop("builds").values()) == {"compiled"}
    assert set(want.pop("builds").values()) == {"pure"}
    assert got["floor"]["events"] > 10_000 and got["plans"]["n"] == 120
    assert got == want


def test_a_compiled_module_that_does_not_load_falls_back_to_source_and_says_so_once(tmp_path):
    """Two packages whose extension modules are not loadable (garbage bytes):
    both run their source, and the warning comes once."""
    suffix = importlib.machinery.EXTENSION_SUFFIXES[0]
    for package in ("pkg_a", "pkg_b"):
        root = tmp_path / package
        root.mkdir()
        (root / "__init__.py").write_text("from fc_native import choose\n\nchoose(__name__, __path__)\n")
        (root / "core.py").write_text(f"WHO = {package!r}\n")
        (root / f"core{suffix}").write_bytes(b"not a shared library")
    code = textwrap.dedent("""
        import fc_native, pkg_a.core, pkg_b.core
        print(pkg_a.core.WHO, pkg_b.core.WHO, fc_native.BUILDS["pkg_a"].split(":")[0], fc_native.BUILDS["pkg_b"])
    """)
    done = _run(code, pure=False, cwd=tmp_path, extra_path=[tmp_path])
    assert done.returncode == 0, done.stderr
    words = done.stdout.split()
    assert words[:4] == ["pkg_a", "pkg_b", "pure", "(fallback"] and " ".join(words[4:]).startswith("pure (fallback")
    assert done.stderr.count("warning: the compiled cores do not load") == 1, done.stderr
    asked = _run(code, pure=True, cwd=tmp_path, extra_path=[tmp_path])
    assert asked.returncode == 0 and asked.stdout.split()[2:] == ["pure", "pure"], asked.stderr
    assert "warning: the compiled cores" not in asked.stderr
