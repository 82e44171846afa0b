"""A retrieval request: which station wants which pod (data, no behaviour).

A module of its own, below the sub-models that pass requests around (the
fleet's goals, the stations, the dispatcher, the metrics), so that none of
them imports another's module for it.
"""

from __future__ import annotations

from mypy_extensions import mypyc_attr


@mypyc_attr("serializable", "allow_interpreted_subclasses")  # checkpoints pickle it (fc_native)
class Request:
    """One retrieval: station ``station`` wants ``pod`` presented; ``block`` is
    where the pod was last stored (updated when a dug pod is stored again).

    ``t_presented`` is None until the pick starts; ``fails`` counts planner
    failures; ``n_dig`` and ``n_slide`` are its plan's counts.
    """

    __slots__ = ("id", "station", "pod", "block", "t_issued", "t_presented", "fails", "n_dig", "n_slide")

    def __init__(self, rid: int, station: int, pod: int, block: int, t_issued: float):
        self.id, self.station, self.pod, self.block, self.t_issued = rid, station, pod, block, t_issued
        self.t_presented: float | None = None
        self.fails = self.n_dig = self.n_slide = 0

    def __repr__(self) -> str:
        return f"Request({self.id}, station={self.station}, pod={self.pod}, block={self.block})"
