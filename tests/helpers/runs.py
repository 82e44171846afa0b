"""What an in-process run saves as its config, without running it."""

from __future__ import annotations

import dataclasses
import json
from typing import Any

from esc_tuner_node.esc import EscSettings
from fc_harness.inprocess import MODEL_VERSION, RunSpec


def saved_config(spec: RunSpec) -> dict[str, Any]:
    """The config ``fc_harness.inprocess.run`` saves for ``spec``: the resolved
    spec, the tuned parameters' ranges in use and the run's facts."""
    ranges = {n: list(r) for n, r in spec.tuning_ranges().items() if n in spec.tuned}
    return {**json.loads(json.dumps(dataclasses.asdict(spec.resolved()))), "wall_s": 1.0, "mode": "in-process",
            "model_version": MODEL_VERSION, "ranges": ranges,
            "esc_settings": json.loads(json.dumps(dataclasses.asdict(EscSettings())))}
