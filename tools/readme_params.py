"""The README's parameter tables, generated from the nodes' parameter declarations.

    python tools/readme_params.py [--check] [README]

Each block between ``<!-- params: NODE -->`` and ``<!-- /params -->`` in README
(default: the README.md beside tools/) becomes the table of the parameters NODE
declares: name, default, range, whether it can be set at run time, and
description, as the node's ParameterDescriptors give them. The esc_tuner_node
table also lists the per-parameter settings of its default ``tuned`` list.
The declarations are read from the nodes' modules (the installed package, or
PYTHONPATH's); no ROS graph is started.

Rewrites README in place, or with ``--check`` writes nothing and exits 1
naming the tables that differ. Exits 2 when a node has no block, or a block
names an unknown node.
"""

from __future__ import annotations

import argparse
import re
import sys
from pathlib import Path

from esc_tuner_node import params as tuner
from fc_foxglove import node as foxglove
from fc_ros.params import ParamSpec
from fc_sim_node import params as sim
from planner_node import node as planner

BLOCK = re.compile(r"(<!-- params: (\S+) -->\n)(.*?)(<!-- /params -->)", re.S)


def declared() -> dict[str, tuple[ParamSpec, ...]]:
    """Each node's declared parameters, in declaration order."""
    tuned = next(s.default for s in tuner.PARAMS if s.name == "tuned")
    per_param = tuple(s for name in tuned for s in tuner.tuned_specs(name, len(tuned)))
    return {"planner_node": planner.PARAMS, "fc_sim_node": sim.PARAMS, "esc_tuner_node": tuner.PARAMS + per_param,
            "fc_foxglove": foxglove.PARAMS}


def _literal(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_literal(v) for v in value) + "]"
    if isinstance(value, str):
        return value or '""'
    return repr(value)


def _number(value) -> str:
    return str(value) if isinstance(value, int) else f"{value:g}"


def _range(spec: ParamSpec) -> str:
    d = spec.descriptor()
    ranges = list(d.integer_range) or list(d.floating_point_range)
    return f"[{_number(ranges[0].from_value)}, {_number(ranges[0].to_value)}]" if ranges else ""


def table(specs: tuple[ParamSpec, ...]) -> str:
    """A markdown table of ``specs``, one row each, ending with a newline."""
    rows = ["| parameter | default | range | set at run time | meaning |", "|---|---|---|---|---|"]
    for spec in specs:
        d = spec.descriptor()
        cells = (spec.name, f"`{_literal(spec.default)}`", _range(spec), "no" if d.read_only else "yes",
                 d.description)
        rows.append("| " + " | ".join(c.replace("|", "\\|") for c in cells) + " |")
    return "\n".join(rows) + "\n"


def render(text: str) -> tuple[str, list[str]]:
    """``text`` with every params block regenerated, and the nodes whose block changed.

    Raises KeyError naming a node without a block or a block for an unknown node.
    """
    tables = {node: table(specs) for node, specs in declared().items()}
    found, changed = [], []

    def replace(match: re.Match) -> str:
        node = match.group(2)
        if node not in tables:
            raise KeyError(f"a params block names {node!r}, which is not one of {sorted(tables)}")
        found.append(node)
        if match.group(3) != tables[node]:
            changed.append(node)
        return match.group(1) + tables[node] + match.group(4)

    out = BLOCK.sub(replace, text)
    missing = sorted(set(tables) - set(found))
    if missing:
        raise KeyError(f"no <!-- params: NODE --> block for {', '.join(missing)}")
    return out, changed


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="readme_params.py", description=__doc__.split("\n")[0])
    ap.add_argument("readme", nargs="?", type=Path, default=Path(__file__).resolve().parents[1] / "README.md")
    ap.add_argument("--check", action="store_true", help="write nothing; exit 1 if a table is out of date")
    args = ap.parse_args(argv)
    try:
        text, changed = render(args.readme.read_text())
    except KeyError as err:
        print(f"readme_params.py: {args.readme}: {err.args[0]}", file=sys.stderr)
        return 2
    if args.check:
        if changed:
            print(f"{args.readme}: out-of-date parameter tables: {', '.join(changed)} "
                  f"(regenerate: python tools/readme_params.py)")
        return 1 if changed else 0
    args.readme.write_text(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
