"""Live mode's pacing, without ROS: the wall instant each sim instant falls due at."""

from __future__ import annotations


class Pacer:
    """Sim time ``t_s`` falls due at wall time ``wall0 + (t_s - sim0) / rate``
    (``rate``: ``real_time_factor``, sim s per wall s), from the anchor
    ``(wall0, sim0)`` taken at the first instant paced after the start or
    after :meth:`reanchor` (a change of rate)."""

    def __init__(self) -> None:
        self._anchor: tuple[float, float] | None = None

    def reanchor(self) -> None:
        """Anchor again at the next instant paced (the rate changed)."""
        self._anchor = None

    def due(self, t_s: float, rate: float, wall_s: float, sim_s: float) -> float | None:
        """The wall instant sim time ``t_s`` falls due at, the run being at
        ``sim_s`` at wall time ``wall_s``; None when ``rate <= 0`` (as fast as
        possible: nothing is paced, no anchor taken)."""
        if rate <= 0.0:
            return None
        if self._anchor is None:
            self._anchor = (wall_s, sim_s)
        wall0, sim0 = self._anchor
        return wall0 + (t_s - sim0) / rate
