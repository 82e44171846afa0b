"""Digout spectrum: how plans change with the dig weight gamma.

    python -m planner_node.spectrum --out docs/planner_spectrum [--n 40] [--side 7] [--free 3]

Plans the same random dense blocks (every edge cell a boundary cell, target
at a random depth) for each gamma of a grid over [0, 20] with alpha = beta
= 1, and writes ``<out>.json``, ``<out>.md`` (a markdown table) and
``<out>.png`` (mean digs, slides and lifts per plan vs gamma): the paper's
Figure 3 regimes, dig-heavy at low gamma, slide-only at high gamma, hybrids
between. Means are over plans that finished OK; the other statuses are
counted in the table.
"""

from __future__ import annotations

import argparse
import json
import random
from collections import Counter
from pathlib import Path
from typing import Any

from fc_digout.plan import FREE, CostWeights, DigoutRequest, PlanStatus
from planner_node.search import plan_digout

GAMMAS = (0.0, 0.5, 1.0, 1.5, 2.0, 3.0, 4.0, 6.0, 8.0, 12.0, 16.0, 20.0)


def dense_blocks(n: int, side: int, free_cells: int, seed: int) -> list[DigoutRequest]:
    """``n`` square blocks with ``free_cells`` free cells and the target at
    a depth (distance to the edge) drawn uniformly from 1 to the deepest."""
    rng = random.Random(seed)
    cells = side * side
    depth = [min(r, c, side - 1 - r, side - 1 - c) for r in range(side) for c in range(side)]
    requests = []
    for _ in range(n):
        wanted = rng.randint(1, max(depth))
        target = rng.choice([c for c in range(cells) if depth[c] == wanted])
        free = set(rng.sample([c for c in range(cells) if c != target], free_cells))
        occupancy = [FREE if c in free else c for c in range(cells)]
        requests.append(DigoutRequest(side, side, tuple(occupancy), target))
    return requests


def spectrum_row(requests: list[DigoutRequest], gamma: float, max_expansions: int) -> dict[str, Any]:
    """Mean action counts of the OK plans at one gamma, and all statuses
    (an expansion budget, so the table does not depend on machine load)."""
    weights = CostWeights(1.0, 1.0, gamma)
    plans = [plan_digout(r, weights, max_expansions=max_expansions, time_budget_s=600.0) for r in requests]
    done = [p for p in plans if p.status == PlanStatus.OK]

    def mean(attr: str) -> float | None:
        return round(sum(getattr(p, attr) for p in done) / len(done), 3) if done else None

    return {
        "gamma": gamma,
        "digs": mean("n_dig"),
        "slides": mean("n_slide"),
        "lifts": mean("n_lift"),
        "slide_only_share": round(sum(p.n_dig == 0 for p in done) / len(done), 3) if done else None,
        "statuses": dict(Counter(p.status.name for p in plans)),
    }


def markdown(rows: list[dict[str, Any]]) -> str:
    """The spectrum as a markdown table."""
    lines = ["| gamma | digs | slides | lifts | slide-only share | statuses |",
             "|---:|---:|---:|---:|---:|---|"]
    for row in rows:
        statuses = ", ".join(f"{k} {v}" for k, v in sorted(row["statuses"].items()))
        lines.append(f"| {row['gamma']:g} | {row['digs']} | {row['slides']} | {row['lifts']} "
                     f"| {row['slide_only_share']} | {statuses} |")
    return "\n".join(lines) + "\n"


def plot(rows: list[dict[str, Any]], path: Path, title: str) -> None:
    """Mean digs, slides and lifts per plan vs gamma, as a PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 3.6))
    gammas = [r["gamma"] for r in rows]
    for key, marker in (("digs", "o"), ("slides", "s"), ("lifts", "^")):
        ax.plot(gammas, [r[key] for r in rows], marker=marker, label=key)
    ax.set_xlabel("gamma (dig weight), alpha = beta = 1")
    ax.set_ylabel("mean actions per plan")
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description="Digout plan mix vs gamma")
    parser.add_argument("--out", default="docs/planner_spectrum", help="output path without suffix")
    parser.add_argument("--n", type=int, default=40, help="blocks per gamma")
    parser.add_argument("--side", type=int, default=7)
    parser.add_argument("--free", type=int, default=3, help="free cells per block")
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--max-expansions", type=int, default=20_000, help="search budget per plan")
    args = parser.parse_args(argv)
    requests = dense_blocks(args.n, args.side, args.free, args.seed)
    rows = [spectrum_row(requests, g, args.max_expansions) for g in GAMMAS]
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    setup = {"side": args.side, "free_cells": args.free, "n": args.n, "seed": args.seed,
             "alpha": 1.0, "beta": 1.0}
    out.with_suffix(".json").write_text(json.dumps({"setup": setup, "rows": rows}, indent=1) + "\n")
    out.with_suffix(".md").write_text(markdown(rows))
    plot(rows, out.with_suffix(".png"),
         f"{args.side}x{args.side}, {args.free} free cells, {args.n} blocks")
    print(markdown(rows), end="")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
