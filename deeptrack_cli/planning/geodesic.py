"""How far a place is from the target by the floor, round walls and obstacles: the planner's cost-to-go.

A rollout of a few seconds cannot see that the way to a target behind an obstacle starts by
driving away from it; a distance along the free floor can. The map is cut into square cells,
a cell is free when its centre keeps the footprint clear of walls and obstacles, and the
free cells are a graph (eight neighbours each); the distance from the target's cell to every
other is one Dijkstra pass (``scipy.sparse.csgraph``), stopped where farther distances no longer
change the cost. The graph is built once per map; the distances once per target cell.

Beside the distance to the target, ``ViewField`` measures the distance to the nearest place that
sees it: a free cell within the distance band with a clear line of sight. Beside an obstacle that
hides the target, the way to such a place may first hide it longer, and a few seconds of rollout
see only that; the distance to the nearest view says the way is worth it.
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

from deeptrack_cli.planning.scene import ClearanceMap

UNREACHABLE = 1.0e3  # m, the distance given to a place no free path reaches


class GeodesicField:
    """Distances along the free floor of one map from one goal at a time."""

    def __init__(self, map: ClearanceMap, low: np.ndarray, high: np.ndarray, cell: float, free_above: float):
        self.map, self.cell = map, cell
        self.low = np.asarray(low, dtype=np.float64)
        self.shape = tuple(int(math.ceil(s)) for s in (np.asarray(high) - self.low) / cell)
        ix, iy = np.meshgrid(np.arange(self.shape[0]), np.arange(self.shape[1]), indexing="ij")
        centres = self.low + (np.stack([ix, iy], axis=-1) + 0.5) * cell
        self.free = map.clearances(centres) >= free_above
        self.graph = _grid_graph(self.free, cell)
        self.goal: int | None = None
        self.blocked_key: bytes | None = None
        self.within = math.inf  # m: farther distances than this read as UNREACHABLE
        self.distances = np.full(self.free.size, UNREACHABLE)

    def cell_of(self, points: np.ndarray) -> np.ndarray:
        """(...,) the flat index of the cell holding each point (..., 2), clipped to the grid."""
        index = np.floor((points - self.low) / self.cell).astype(np.int64)
        ix = np.minimum(np.maximum(index[..., 0], 0), self.shape[0] - 1)  # np.clip, without its wrapper's time
        iy = np.minimum(np.maximum(index[..., 1], 0), self.shape[1] - 1)
        return ix * self.shape[1] + iy

    def aim_at(self, goal: np.ndarray, within: float = math.inf, blocked: np.ndarray | None = None) -> None:
        """Measure every distance from ``goal`` (2,) (from the nearest free cell when its own is not free) up to
        ``within`` m (farther ones read as UNREACHABLE; every distance up to it is the same as without it);
        ``blocked`` (C,) flat cells taken out of the floor for this goal (robots standing there)."""
        cell = int(self.cell_of(np.asarray(goal, dtype=np.float64)))
        free_now = self.free
        if blocked is not None and len(blocked):
            free_now = self.free.copy()
            free_now.flat[blocked] = False
        if not free_now.flat[cell]:
            free = np.flatnonzero(free_now.ravel())
            if not len(free):
                self.goal, self.distances = None, np.full(self.free.size, UNREACHABLE)
                return
            centres = self.centres(free)
            cell = int(free[np.argmin(np.hypot(*(centres - goal).T))])
        key = None if blocked is None or not len(blocked) else np.unique(blocked).tobytes()
        if cell == self.goal and self.within >= within and key == self.blocked_key:
            return
        self.goal, self.within, self.blocked_key = cell, within, key
        graph = self.graph if key is None else _grid_graph(free_now, self.cell)
        distances = dijkstra(graph, indices=cell, limit=within)
        self.distances = np.where(np.isfinite(distances), distances, UNREACHABLE)

    def distance(self, points: np.ndarray) -> np.ndarray:
        """(...,) the floor distance from the goal to each point (..., 2)."""
        return self.distances[self.cell_of(points)]

    def cells_near(self, places: np.ndarray, radius: float) -> np.ndarray:
        """The flat cells whose centres lie within ``radius`` m of any of ``places`` (K, 2)."""
        if not len(places) or radius <= 0:
            return np.zeros(0, np.int64)
        reach = int(math.ceil(radius / self.cell))
        offsets = np.arange(-reach, reach + 1)
        found = []
        for place in np.asarray(places, dtype=np.float64):
            index = np.floor((place - self.low) / self.cell).astype(np.int64)
            ix, iy = np.meshgrid(index[0] + offsets, index[1] + offsets, indexing="ij")
            ok = (ix >= 0) & (ix < self.shape[0]) & (iy >= 0) & (iy < self.shape[1])
            cells = ix[ok] * self.shape[1] + iy[ok]
            found.append(cells[np.hypot(*(self.centres(cells) - place).T) <= radius])
        return np.unique(np.concatenate(found))

    def centres(self, cells: np.ndarray) -> np.ndarray:
        """(N, 2) the centres of the flat ``cells`` (N,)."""
        return self.low + (np.stack(np.unravel_index(cells, self.shape), axis=-1) + 0.5) * self.cell


class ViewField:
    """Floor distances from the places that see a goal: free cells within ``near``..``far`` m of it in a straight
    line, with nothing between them and it. Shares a ``GeodesicField``'s cells and graph."""

    def __init__(self, floor: GeodesicField):
        self.floor = floor
        self.key: tuple | None = None
        self.distances = np.full(floor.free.size, UNREACHABLE)

    def aim_at(self, goal: np.ndarray, near: float, far: float, within: float = math.inf) -> None:
        """Measure every distance to the nearest cell that sees ``goal`` (2,) from ``near``..``far`` m, up to
        ``within`` m (farther ones read as UNREACHABLE). Measured again only when the goal's cell changes."""
        goal = np.asarray(goal, dtype=np.float64)
        key = (int(self.floor.cell_of(goal)), near, far, within)
        if key == self.key:
            return
        self.key = key
        free = np.flatnonzero(self.floor.free.ravel())
        centres = self.floor.centres(free)
        apart = np.hypot(*(centres - goal).T)
        ring = (apart >= near) & (apart <= far)
        views = free[ring][self.floor.map.sight_is_clear(centres[ring], np.broadcast_to(goal, centres[ring].shape))]
        if not len(views):
            self.distances = np.full(self.floor.free.size, UNREACHABLE)
            return
        distances = dijkstra(self.floor.graph, indices=views, limit=within, min_only=True)
        self.distances = np.where(np.isfinite(distances), distances, UNREACHABLE)

    def distance(self, points: np.ndarray) -> np.ndarray:
        """(...,) the floor distance from each point (..., 2) to the nearest place that sees the goal."""
        return self.distances[self.floor.cell_of(points)]


def _grid_graph(free: np.ndarray, cell: float):
    """The free cells' graph: an edge to each free neighbour of eight, its length the centres' distance. The
    grid's every edge is listed once per shape (``_grid_edges``, sorted by row) and the free ones kept, so the
    sparse matrix is made without sorting (a follower's own map makes one every tick)."""
    rows, cols, lengths = _grid_edges(free.shape, cell)
    flat = free.ravel()
    both = flat[rows] & flat[cols]
    indptr = np.concatenate([[0], np.cumsum(np.bincount(rows[both], minlength=free.size))])
    return csr_matrix((lengths[both], cols[both], indptr), shape=(free.size, free.size))


@lru_cache(maxsize=8)
def _grid_edges(shape: tuple[int, int], cell: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Every edge of a ``shape`` grid of eight neighbours, both ways, as (rows, columns, lengths) sorted by row
    and column."""
    nx, ny = shape
    index = np.arange(nx * ny).reshape(shape)
    rows, cols, lengths = [], [], []
    for dx, dy in ((1, 0), (0, 1), (1, 1), (1, -1)):
        a = index[max(0, -dx):nx - max(0, dx), max(0, -dy):ny - max(0, dy)].ravel()
        b = index[max(0, dx):nx + min(0, dx) or None, max(0, dy):ny + min(0, dy) or None].ravel()
        rows += [a, b]
        cols += [b, a]
        lengths += [np.full(2 * len(a), cell * math.hypot(dx, dy))]
    rows, cols, lengths = np.concatenate(rows), np.concatenate(cols), np.concatenate(lengths)
    order = np.lexsort((cols, rows))
    for array in (rows, cols, lengths):
        array.flags.writeable = False
    return rows[order], cols[order], lengths[order]
