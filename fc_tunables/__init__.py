"""The parameters the graph can tune, each declared once.

A :class:`Tunable` row names the node that owns the parameter, the values
that node accepts (its ROS descriptor's range), the default tuning range (a
map's ``tuning:`` section replaces it), the rule for theta_0 and the dither
frequency used when several parameters are tuned together. Everything else
reads the row:

- the owner node declares its ROS parameter from it (:func:`fc_ros.params.tunable_spec`),
  so the README's parameter tables, generated from the nodes, show it too;
- a map's ``tuning:`` section may range only over these names, inside
  ``accepted`` (:mod:`fc_sim_node.floor`);
- the tuner takes its per-parameter defaults (``<name>.node``, ``.lower``, ...)
  and fc-run and the in-process mode their ranges and theta_0
  (:mod:`esc_tuner_node.tuned`);
- the in-process mode applies a value through the owner's setter
  (:func:`fc_harness.inprocess.run`: the planner's cost weights by name, the
  simulator's :meth:`fc_sim_node.simulation.Simulation.set_parameter`).

Adding a tuned parameter is a row here, ``tunable_spec(TUNABLES[name])`` in
its owner node's ``PARAMS`` (a new parameter of that node), and, for one the
simulator owns, its getter and setter in ``Simulation._tunable``. This package is pure Python, below
every other: the cores and the in-process mode read it without ROS.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Tunable:
    """One tunable parameter of node ``owner``.

    ``accepted`` is what the owner takes (a set outside it is refused);
    ``tuning`` the default tuning range, inside ``accepted``. theta_0 is
    ``initial`` (raw) or, when ``initial_fraction`` is set, that fraction of
    whatever tuning range is in use. ``omega`` (rad/s) is the dither frequency
    when tuned with others (alone, the paper's single omega). Raises
    ValueError for a tuning range that is empty or not inside ``accepted``,
    or a theta_0 outside it.
    """

    name: str
    owner: str
    description: str
    accepted: tuple[float, float]
    tuning: tuple[float, float]
    omega: float
    initial: float | None = None
    initial_fraction: float | None = None
    integer: bool = False

    def __post_init__(self) -> None:
        (a_lo, a_hi), (lo, hi) = self.accepted, self.tuning
        if not a_lo <= lo < hi <= a_hi:
            raise ValueError(f"{self.name}: tuning range [{lo:g}, {hi:g}] must be non-empty and inside "
                             f"[{a_lo:g}, {a_hi:g}]")
        if (self.initial is None) == (self.initial_fraction is None):
            raise ValueError(f"{self.name}: give initial or initial_fraction, not both or neither")
        if not lo <= self.default <= hi:
            raise ValueError(f"{self.name}: theta_0 {self.default:g} is outside [{lo:g}, {hi:g}]")

    def initial_in(self, lower: float, upper: float) -> float:
        """The default theta_0 (raw) on the tuning range [lower, upper]."""
        if self.initial_fraction is None:
            assert self.initial is not None
            return self.initial
        return lower + self.initial_fraction * (upper - lower)

    @property
    def default(self) -> float:
        """theta_0 on the default tuning range: the owner node's start-up value."""
        return self.initial_in(*self.tuning)


TUNABLES: dict[str, Tunable] = {t.name: t for t in (
    Tunable("gamma", "planner_node", "Cost of one DIG (sending a pod to another block), in the unit of alpha and "
            "beta", accepted=(0.0, 20.0), tuning=(0.0, 20.0), omega=0.0007, initial_fraction=0.4),
    Tunable("rho", "fc_sim_node", "Queue scale: each station queues up to round(rho * nominal) requests",
            accepted=(0.1, 10.0), tuning=(0.5, 5.0), omega=0.0028, initial=2.0),
    Tunable("alpha", "planner_node", "Cost of one SLIDE: 1 counts actions; fc-run --weights seconds sets its "
            "robot-seconds (4.19 at the default kinematics, fc_harness/weights.py)",
            accepted=(0.0, 10.0), tuning=(0.0, 10.0), omega=0.0045, initial=1.0),
)}
"""Every tunable parameter by name. gamma (0.4 of its range: the paper's 8 on
[0, 20]) and rho are the paper's, with its two-parameter frequencies (Section
V-A); the tuner tunes these two by default. rho's tuning range covers the
paper's 1 to 4.3 with room either side (the simulator rounds rho times the
nominal queue itself). alpha, which the paper fixes
"based on operational considerations", may be tuned as well
(``--tuned alpha,gamma``); its omega, 0.0045 rad/s, sits in the widest gap
between the other two frequencies, their doubles, sum and difference (0.0035
to 0.0056), more than one low-pass bandwidth (1/1440 s) from each."""
