"""The plan cost's alpha and beta: action counts, or seconds of robot time.

The planner's cost is ``alpha * n_slide + beta * n_lift + gamma * n_dig``
(fc_digout/plan.py); the paper fixes alpha and beta "based on operational
considerations". ``weights`` names how, for ``RunSpec.weights``,
``fc-run --weights`` and ``python -m fc_harness.tuning_ranges --weights``:

- ``count`` (the default, as before): alpha = beta = 1, every SLIDE and LIFT
  counts one; gamma is then in "actions".
- ``seconds``: alpha and beta are the robot-seconds of one SLIDE and one
  LIFT in the simulator's kinematics
  (:func:`fc_sim_node.kinematics.operational_weights`: 4.19 s and 5.69 s
  with the defaults); gamma is then in seconds of robot time too.

The planner itself takes alpha and beta as numbers (ROS parameters of
``planner_node``) and never imports the simulator; the harness derives them
here from the floor's cell size and the run's ``SimConfig``.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from fc_sim_node.config import SimConfig
    from fc_sim_node.floor import Floor

WEIGHTS = ("count", "seconds")
"""The values ``weights`` takes; the first is the default."""

WEIGHTS_HELP = ("plan-cost weights alpha, beta: 'count' = 1 and 1 (each SLIDE and LIFT counts one), 'seconds' = "
                "the robot-seconds of one SLIDE and one LIFT from the simulator's kinematics (4.19 s and 5.69 s "
                "with the defaults), so gamma is in seconds too (docs/esc.md \"Weights in operational units\")")


def plan_weights(weights: str, floor: Floor | None, config: SimConfig | None = None) -> dict[str, float]:
    """``{"alpha": ..., "beta": ...}`` for ``weights`` (one of :data:`WEIGHTS`)
    on ``floor`` (its ``cell_m``; not needed for ``count``) with ``config``'s
    kinematics (speed, acceleration, turn and lift times; the SimConfig
    defaults when None). ValueError naming the choices for another
    ``weights``, or for ``seconds`` without a floor."""
    if weights not in WEIGHTS:
        raise ValueError(f"weights must be one of {', '.join(WEIGHTS)}, got {weights!r}")
    if weights == "count":
        return {"alpha": 1.0, "beta": 1.0}
    if floor is None:
        raise ValueError(f"weights {weights}: needs the floor (its cell size)")
    from fc_sim_node.config import SimConfig
    from fc_sim_node.kinematics import operational_weights, run_kinematics

    alpha, beta = operational_weights(run_kinematics(floor.cell_m, SimConfig(robots=1) if config is None else config))
    return {"alpha": alpha, "beta": beta}
