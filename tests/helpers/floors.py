"""Floors the tests build their simulations on."""

import copy

GOOD = {
    "name": "tiny", "cell_m": 1.2, "robots": 10,
    "floor": {"width_cells": 17, "height_cells": 14},
    "blocks": {"size_cells": 3, "rows": 2, "cols": 3, "origin_cells": [2, 4], "lane_cells": 2,
               "storage_density": 0.7},
    "stations": {"nominal_queue": 2, "queue_cells": 3, "list": [{"id": "A", "position": [3, 0]},
                                                                {"id": "B", "position": [12, 0]}]},
}
"""A tiny valid map document (``build_floor(GOOD, ...)``): 2 x 3 blocks of 3 x 3 cells, two stations."""

# SMALL: GOOD with 3 x 4 blocks on a larger floor, four stations; DENSE: SMALL
# packed, one free cell per block, so put-aways shuffle.
SMALL = copy.deepcopy(GOOD)
SMALL["blocks"].update(rows=3, cols=4)
SMALL["floor"].update(width_cells=22, height_cells=19)
SMALL["stations"]["list"] = [{"id": f"S{i}", "position": [3 + 5 * i, 0]} for i in range(4)]
DENSE = copy.deepcopy(SMALL)
DENSE["blocks"]["storage_density"] = 0.89

SMALL5 = {
    "name": "small5", "robots": 12,
    "floor": {"width_cells": 16, "height_cells": 17},
    "blocks": {"size_cells": 5, "rows": 2, "cols": 2, "origin_cells": [2, 3], "lane_cells": 2,
               "storage_density": 0.8},
    "stations": {"nominal_queue": 2, "queue_cells": 3,
                 "list": [{"id": "A", "position": [2, 0]}, {"id": "B", "position": [9, 0]}]},
}
"""2 x 2 blocks of 5 x 5 cells, two stations: the range tool's tiny floor."""
