"""Floors the tests build their simulations on."""

GOOD = {
    "name": "tiny", "cell_m": 1.2, "robots": 10,
    "floor": {"width_cells": 17, "height_cells": 14},
    "blocks": {"size_cells": 3, "rows": 2, "cols": 3, "origin_cells": [2, 4], "lane_cells": 2,
               "storage_density": 0.7},
    "stations": {"nominal_queue": 2, "queue_cells": 3, "list": [{"id": "A", "position": [3, 0]},
                                                                {"id": "B", "position": [12, 0]}]},
}
"""A tiny valid map document (``build_floor(GOOD, ...)``): 2 x 3 blocks of 3 x 3 cells, two stations."""
