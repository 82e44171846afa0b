"""fc-plan: text grid in, JSON plan out, clean errors."""

import io
import json

import pytest

from planner_node.cli import main

BLOCK = """\
###
#T#
#..
"""


def run(tmp_path, capsys, text, *flags):
    grid = tmp_path / "block.txt"
    grid.write_text(text)
    try:
        code = main([str(grid), *flags])
    except SystemExit as exc:  # argparse's usage errors
        code = exc.code
    out, err = capsys.readouterr()
    return code, out, err


def test_plans_a_block(tmp_path, capsys):
    code, out, err = run(tmp_path, capsys, BLOCK, "--gamma", "20")
    assert code == 0 and err == ""
    plan = json.loads(out)
    assert plan["status"] == "OK" and plan["reason"] == ""
    # Target at [1, 1] slides down to the free edge cell [2, 1]: one lift, one slide.
    assert plan["counts"] == {"slide": 1, "lift": 1, "lower": 0, "dig": 0}
    # The first plan already meets the heuristic: proven with no expansion.
    assert plan["cost"] == 2.0 and plan["nodes_expanded"] == 0 and plan["ms"] >= 0
    assert plan["lower_bound"] == 2.0 and plan["bound_ratio"] == 1.0
    assert plan["actions"] == [
        {"type": "LIFT", "pod": 4, "from": [1, 1], "to": [1, 1], "robot": 0, "step": 0},
        {"type": "SLIDE", "pod": 4, "from": [1, 1], "to": [2, 1], "robot": 0, "step": 1},
    ]


def test_boundary_header_changes_the_plan(tmp_path, capsys):
    # Only the north side is a boundary: the target must go up through a pod.
    code, out, _ = run(tmp_path, capsys, "boundary: N\n" + BLOCK, "--gamma", "0.5")
    plan = json.loads(out)
    assert code == 0 and plan["counts"]["dig"] == 1
    assert plan["actions"][-1]["to"] == [0, 1]


def test_weights_flags_and_stdin(capsys, monkeypatch):
    monkeypatch.setattr("sys.stdin", io.StringIO("#T#\n"))
    assert main(["-", "--alpha", "2", "--beta", "3", "--gamma", "4"]) == 0
    plan = json.loads(capsys.readouterr().out)
    assert plan["weights"] == {"alpha": 2.0, "beta": 3.0, "gamma": 4.0} and plan["cost"] == 3.0


def test_no_boundary_is_status_not_error(tmp_path, capsys):
    code, out, _ = run(tmp_path, capsys, "boundary: none\n" + BLOCK)
    plan = json.loads(out)
    assert code == 1 and plan["status"] == "NO_PLAN"
    assert plan["cost"] is None and plan["lower_bound"] is None and plan["bound_ratio"] is None


def test_budget_flags(tmp_path, capsys):
    text = "\n".join(["#######"] * 3 + ["###T###"] + ["#######"] * 3) + "\n"
    code, out, _ = run(tmp_path, capsys, text, "--max-expansions", "1")
    plan = json.loads(out)
    assert code == 1 and plan["status"] == "BUDGET_EXHAUSTED" and plan["nodes_expanded"] == 1
    # The proven bound, in numbers and in the reason.
    assert 0 < plan["lower_bound"] < plan["cost"]
    assert plan["bound_ratio"] == pytest.approx(plan["cost"] / plan["lower_bound"])
    assert f"<= {plan['bound_ratio']:.4g} x optimum" in plan["reason"]


def one_line(err):
    return len(err.strip().splitlines()) == 1 and "Traceback" not in err


@pytest.mark.parametrize("flags, message", [
    (("--alpha", "-1"), "bad request: alpha must be finite"),
    (("--gamma", "nan"), "bad request: gamma must be finite"),
    (("--beta", "inf"), "bad request: beta must be finite"),
    (("--max-expansions", "0"), "bad request: max_expansions"),
    (("--time-budget", "0"), "bad request: time_budget_s"),
    (("--alpha", "x"), "invalid float value: 'x'"),
    (("--max-expansions", "1.5"), "invalid int value"),
    (("--max-lifted", "0"), "bad request: max_lifted"),
])
def test_bad_weights_and_budgets_exit_2_on_stderr(tmp_path, capsys, flags, message):
    code, out, err = run(tmp_path, capsys, BLOCK, *flags)
    assert code == 2 and out == ""
    assert err.startswith("fc-plan: ") and message in err and one_line(err)


@pytest.mark.parametrize("header", ["boundary N", "boundary:N", "BOUNDARY : n", "boundary N,", "boundary  n"])
def test_boundary_header_with_or_without_colon(tmp_path, capsys, header):
    code, out, _ = run(tmp_path, capsys, header + "\n" + BLOCK, "--gamma", "0.5")
    assert code == 0 and json.loads(out)["actions"][-1]["to"] == [0, 1]


def test_boundary_sides_by_commas_or_spaces(tmp_path, capsys):
    text = "\n".join(["###", "#T#", "###"])
    plans = [json.loads(run(tmp_path, capsys, f"boundary: {sides}\n{text}", "--gamma", "0.5")[1])
             for sides in ("S, W", "S W", "s,w")]
    assert plans[0]["actions"] == plans[1]["actions"] == plans[2]["actions"]
    assert plans[0]["actions"][-1]["to"] in ([2, 1], [1, 0])


@pytest.mark.parametrize("text, message", [
    ("", "no rows"),
    ("##\n#\n", "row 2 has 1 cells"),
    ("#x\n", "characters 'x'"),
    ("##\n##\n", "exactly one target"),
    ("TT\n", "exactly one target"),
    ("boundary: Q\n#T\n", "boundary header 'boundary: Q' names unknown sides ['Q']"),
    ("boundary N;S\n#T\n", "boundary header 'boundary N;S' names unknown sides ['N;S']"),
    ("boundary\n#T\n", "boundary header 'boundary' names no sides"),
    ("boundary:\n#T\n", "names no sides"),
    ("#T\nboundary: N\n", "boundary header 'boundary: N' on non-blank line 2: it must be the first line"),
    ("boundary: N\n#T\nboundary: S\n", "on non-blank line 3: it must be the first line"),
    ("boundary: N\n", "no rows"),
])
def test_malformed_grid_exits_2(tmp_path, capsys, text, message):
    code, out, err = run(tmp_path, capsys, text)
    assert code == 2 and out == ""
    assert message in err and one_line(err)


def test_unreadable_file_exits_2(tmp_path, capsys):
    assert main([str(tmp_path / "missing.txt")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("fc-plan: ") and len(err.strip().splitlines()) == 1


def test_max_lifted_plans_the_multi_robot_model(tmp_path, capsys):
    pair = "boundary: E\n.###\nT#.#\n"
    weights = ("--alpha", "0", "--beta", "1", "--gamma", "100")
    for flags, cost in (((), 7.0), (("--max-lifted", "2"), 5.0)):
        code, out, err = run(tmp_path, capsys, pair, *weights, *flags)
        assert code == 0 and err == "" and json.loads(out)["cost"] == cost
