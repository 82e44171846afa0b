"""``fc-plan``: plan one digout from a text grid and print the plan as JSON.

    fc-plan block.txt [--alpha 1] [--beta 1] [--gamma 8]
                      [--max-expansions 2000] [--time-budget 5]
    fc-plan - < block.txt

Grid format: one block row per line, ``.`` a free cell, ``#`` a pod, ``T``
the target pod (exactly one). All rows have the same length. Blank lines
are ignored. Every edge cell is a boundary cell unless an optional first
line ``boundary: SIDES`` (the colon may be left out) names the sides next to
a lane: ``N``, ``S``, ``W``, ``E`` separated by commas or spaces, or
``none``. Pods are numbered 0, 1, ... in row-major order (the target
included); cells are printed as ``[row, col]``.

Exit codes: 0 plan OK; 1 planned but not OK (NO_PLAN, BUDGET_EXHAUSTED: the
JSON says why); 2 bad input (unreadable or malformed grid, bad flags,
weights or budgets, a block the planner refuses): one line on stderr and
nothing on stdout.
"""

from __future__ import annotations

import argparse
import json
import math
import re
import sys

from fc_digout.plan import FREE, CostWeights, DigoutRequest, Plan, PlanStatus
from planner_node.search import MAX_EXPANSIONS, TIME_BUDGET_S, plan_with_bound

SIDES = ("N", "S", "W", "E")


class GridError(ValueError):
    """A text grid that cannot be read as a block."""


_HEADER = re.compile(r"boundary(?![a-z0-9_])\s*:?(.*)", re.IGNORECASE)
"""A boundary header line: the word ``boundary``, an optional colon, the sides."""


def _boundary(header: str, sides: str, rows: int, cols: int) -> tuple[bool, ...]:
    """Per-cell boundary flags from the sides named on ``header`` (its text
    after the keyword is ``sides``); raises GridError naming the header when
    a side is unknown or none is given."""
    names = [s.upper() for s in re.split(r"[\s,]+", sides.strip()) if s]
    if names == ["NONE"]:
        names = []
    elif not names or set(names) - set(SIDES):
        bad = sorted(set(names) - set(SIDES))
        what = f"names unknown sides {bad}" if bad else "names no sides"
        raise GridError(f"boundary header {header!r} {what}; use N,S,W,E or none")
    on_side = {"N": lambda r, c: r == 0, "S": lambda r, c: r == rows - 1,
               "W": lambda r, c: c == 0, "E": lambda r, c: c == cols - 1}
    return tuple(any(on_side[s](r, c) for s in names) for r in range(rows) for c in range(cols))


def _split_header(lines: list[str]) -> tuple[re.Match | None, list[str]]:
    """The boundary header (if the first line is one) and the grid rows;
    raises GridError when a header line comes after the first line."""
    later = next((i for i, line in enumerate(lines) if i and _HEADER.fullmatch(line)), None)
    if later is not None:
        raise GridError(f"boundary header {lines[later]!r} on non-blank line {later + 1}: "
                        "it must be the first line")
    header = _HEADER.fullmatch(lines[0]) if lines else None
    return header, lines[1:] if header else lines


def parse_grid(text: str) -> DigoutRequest:
    """A digout request from the text grid format; raises GridError."""
    header, lines = _split_header([line.strip() for line in text.splitlines() if line.strip()])
    if not lines:
        raise GridError("grid has no rows")
    cols = len(lines[0])
    for number, line in enumerate(lines, 1):
        if len(line) != cols:
            raise GridError(f"row {number} has {len(line)} cells, row 1 has {cols}")
        bad = set(line) - set(".#T")
        if bad:
            raise GridError(f"row {number} has characters {''.join(sorted(bad))!r}; use . # T")
    cells = "".join(lines)
    if cells.count("T") != 1:
        raise GridError(f"grid needs exactly one target T, found {cells.count('T')}")
    occupancy, pod = [], 0
    for char in cells:
        if char == ".":
            occupancy.append(FREE)
        else:
            occupancy.append(pod)
            pod += 1
    rows = len(lines)
    boundary = _boundary(header.group(0), header.group(1), rows, cols) if header else ()
    return DigoutRequest(rows, cols, tuple(occupancy), occupancy[cells.index("T")], boundary)


def _finite(x: float) -> float | None:
    """``x``, or None (JSON null) when it is not finite."""
    return x if math.isfinite(x) else None


def plan_json(plan: Plan, cols: int, lower_bound: float) -> dict:
    """The plan as a JSON-ready dict, with ``lower_bound`` (a proven lower
    bound on the optimum cost, null if none) and ``bound_ratio`` (cost over
    that bound: the plan costs at most this many times the optimum; 1 when
    OK, null when the bound is 0 or missing)."""
    def at(cell: int) -> list[int] | None:
        return None if cell < 0 else list(divmod(cell, cols))

    return {
        "status": plan.status.name,
        "reason": plan.reason,
        "cost": _finite(plan.cost),
        "lower_bound": _finite(lower_bound),
        "bound_ratio": _finite(plan.cost / lower_bound) if lower_bound > 0 else None,
        "counts": {"slide": plan.n_slide, "lift": plan.n_lift, "lower": plan.n_lower, "dig": plan.n_dig},
        "robots": len({a.robot for a in plan.actions}),
        "steps": max((a.step for a in plan.actions), default=-1) + 1,
        "nodes_expanded": plan.nodes_expanded,
        "ms": round(plan.planning_time_ms, 3),
        "weights": {"alpha": plan.weights.alpha, "beta": plan.weights.beta, "gamma": plan.weights.gamma},
        "actions": [
            {"type": a.type.name, "pod": a.pod, "from": at(a.src), "to": at(a.dst),
             "robot": a.robot, "step": a.step}
            for a in plan.actions
        ],
    }


class _Parser(argparse.ArgumentParser):
    """argparse whose usage errors are one line on stderr (exit 2)."""

    def error(self, message: str):
        self.exit(2, f"{self.prog}: {message} (see {self.prog} --help)\n")


def main(argv: list[str] | None = None) -> int:
    """Run ``fc-plan``; returns the exit code (see the module docstring)."""
    defaults = CostWeights()
    parser = _Parser(prog="fc-plan", description="Plan one digout from a text grid.",
                     epilog="Grid: rows of . # T; optional first line 'boundary: N,S,W,E'.")
    parser.add_argument("grid", help="grid file, or - for stdin")
    parser.add_argument("--alpha", type=float, default=defaults.alpha, help="slide weight")
    parser.add_argument("--beta", type=float, default=defaults.beta, help="lift weight")
    parser.add_argument("--gamma", type=float, default=defaults.gamma, help="dig weight")
    parser.add_argument("--max-expansions", type=int, default=MAX_EXPANSIONS)
    parser.add_argument("--time-budget", type=float, default=TIME_BUDGET_S,
                        help="seconds (default %(default)s, a hang guard; 0.04 answers within 50 ms)")
    parser.add_argument("--max-lifted", type=int, default=1,
                        help="pods lifted at once, each on its own robot (2+: the multi-robot model)")
    args = parser.parse_args(argv)
    try:
        if args.grid == "-":
            text = sys.stdin.read()
        else:
            with open(args.grid, encoding="utf-8") as handle:
                text = handle.read()
        request = parse_grid(text)
    except (OSError, UnicodeDecodeError, GridError) as exc:
        print(f"fc-plan: {args.grid}: {exc}", file=sys.stderr)
        return 2
    plan, lower_bound = plan_with_bound(request, CostWeights(args.alpha, args.beta, args.gamma),
                                        max_expansions=args.max_expansions, time_budget_s=args.time_budget,
                                        max_lifted=args.max_lifted)
    if plan.status == PlanStatus.BAD_REQUEST:
        print(f"fc-plan: {args.grid}: bad request: {plan.reason}", file=sys.stderr)
        return 2
    print(json.dumps(plan_json(plan, request.cols, lower_bound)))
    return 0 if plan.status == PlanStatus.OK else 1


if __name__ == "__main__":
    raise SystemExit(main())
