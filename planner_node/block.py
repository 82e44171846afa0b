"""Geometry of one storage block for the digout searches: bit masks of its
cells, neighbour lists, depths, and the free-cell layers and paths a lifted
pod can slide along.

Pure Python, no ROS. Cells are row-major (``cell = row * cols + col``); a
mask has bit ``cell`` set for each cell in it. Built once per block shape
(:func:`block_of` is cached) in time and memory linear in the cells.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from functools import lru_cache


@dataclass(frozen=True)
class Block:
    """Geometry of a ``rows x cols`` block: bit masks and neighbour lists."""

    cols: int
    full: int
    boundary: int
    neighbours: tuple[tuple[int, ...], ...]
    around: tuple[int, ...]  # mask of each cell's neighbours
    depth: tuple[float, ...]  # grid distance of each cell to the nearest boundary cell (inf: none)
    shallow: tuple[int, ...]  # shallow[d]: mask of the cells of depth <= d
    grow: Callable[[int], int]  # cells 4-adjacent to a mask


def grower(cols: int, full: int, not_first_col: int, not_last_col: int) -> Callable[[int], int]:
    """``grow(mask)``: the cells 4-adjacent to ``mask``, as a closure (hot path)."""

    def grow(mask: int) -> int:
        return (((mask & not_last_col) << 1) | ((mask & not_first_col) >> 1)
                | (mask << cols) | (mask >> cols)) & full

    return grow


@lru_cache(maxsize=64)
def block_of(rows: int, cols: int, boundary: tuple[bool, ...]) -> Block:
    """Geometry of a block, in time and memory linear in its cells (times
    its depth for ``shallow``), so bounded by :data:`MAX_CELLS`."""
    n = rows * cols
    first = sum(1 << (r * cols) for r in range(rows))
    last = first << (cols - 1)
    full = (1 << n) - 1
    neighbours = []
    for cell in range(n):
        r, c = divmod(cell, cols)
        steps = ((r - 1, c), (r + 1, c), (r, c - 1), (r, c + 1))
        neighbours.append(
            tuple(rr * cols + cc for rr, cc in steps if 0 <= rr < rows and 0 <= cc < cols)
        )
    depth = [math.inf] * n
    frontier = [cell for cell in range(n) if boundary[cell]]
    for cell in frontier:
        depth[cell] = 0
    for cell in frontier:  # BFS: frontier grows while iterated
        for nb in neighbours[cell]:
            if depth[nb] == math.inf:
                depth[nb] = depth[cell] + 1
                frontier.append(nb)
    return Block(
        cols=cols,
        full=full,
        boundary=sum(1 << cell for cell in range(n) if boundary[cell]),
        neighbours=tuple(neighbours),
        around=tuple(sum(1 << nb for nb in cell_nbs) for cell_nbs in neighbours),
        depth=tuple(depth),
        shallow=tuple(sum(1 << c for c in range(n) if depth[c] <= d)
                      for d in range(int(max((x for x in depth if x != math.inf), default=0)) + 1)),
        grow=grower(cols, full, full & ~first, full & ~last),
    )


def cells_of(mask: int) -> Iterator[int]:
    """Cell indices of the set bits of ``mask``, ascending."""
    while mask:
        low = mask & -mask
        yield low.bit_length() - 1
        mask ^= low


def free_layers(block: Block, start: int, free: int) -> list[int]:
    """Cells reachable from ``start`` through ``free`` cells, by distance:
    ``layers[i]`` holds the cells at distance ``i + 1``."""
    grow, around = block.grow, block.around
    seen = 1 << start
    frontier = around[start] & free
    layers: list[int] = []
    while frontier:
        seen |= frontier
        layers.append(frontier)
        # a single cell (the usual case among few free cells) by table
        grown = around[frontier.bit_length() - 1] if frontier & (frontier - 1) == 0 else grow(frontier)
        frontier = grown & free & ~seen
    return layers


def shortest_path(block: Block, start: int, end: int, free: int) -> list[int]:
    """Cells of a shortest path from ``start`` to ``end`` through ``free``
    cells, both ends included (BFS, neighbours in N, S, W, E order)."""
    came = {start: start}
    frontier = [start]
    for cell in frontier:
        if cell == end:
            break
        for nb in block.neighbours[cell]:
            if free >> nb & 1 and nb not in came:
                came[nb] = cell
                frontier.append(nb)
    path = [end]
    while path[-1] != start:
        path.append(came[path[-1]])
    return path[::-1]
