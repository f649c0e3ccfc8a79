"""Static obstacles of the registered kinds (``sim/obstacle_kinds/``: boxes, pillars, ...) laid out per episode.

The room's floor is cut into square cells of ``CELL`` metres; each obstacle takes one cell
at random and sits inside it with ``GAP`` to spare on every side, so two obstacles are
always at least ``2 * GAP`` apart and a robot (0.36 m across) can drive between any two. The
cells the robots start in are kept free. So the number that fits is a property of the room,
said in the error when more are asked for. Each obstacle's kind is picked from the world's
kinds by the same stream; what it looks like, where it can be hit and its body are its kind's.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from deeptrack_cli.configs.sim import ArenaConfig
from deeptrack_cli.configs.world import WorldSpec
from deeptrack_cli.errors import UserInputError
from deeptrack_cli.sim.obstacle_kinds.base import Obstacle, ObstacleKind, Place, kind_of, kinds_named

CELL = 2.0  # m, side of a layout cell
GAP = 0.45  # m, free floor an obstacle keeps to its cell's edges
WALL_CLEAR = 0.3  # m, a cell must keep this from the walls
KEPT_FREE = 4  # cells kept for the robots' start

def cells(arena: ArenaConfig) -> list[tuple[float, float]]:
    """Centres of the layout cells that keep clear of the walls."""
    inner = arena.size - 2 * WALL_CLEAR
    n = int(inner // CELL)
    offset = -n * CELL / 2 + CELL / 2
    return [(offset + i * CELL, offset + j * CELL) for i in range(n) for j in range(n)]


def most_obstacles(arena: ArenaConfig) -> int:
    return max(len(cells(arena)) - KEPT_FREE, 0)


def check_obstacle_count(arena: ArenaConfig, count: int) -> None:
    largest = most_obstacles(arena)
    if count > largest:
        raise UserInputError(f"--obstacles {count} do not fit in the {arena.size:g} m room with room to drive around "
                             f"them; the largest that fits is {largest}")


def check_world_obstacles(arena: ArenaConfig, world: WorldSpec) -> None:
    """The world's obstacles fit its room and are of registered kinds: one line before anything is drawn."""
    check_obstacle_count(arena, world.kind.obstacles)
    kinds_named(world.obstacle_kinds)


def lay_out(rng: np.random.Generator, arena: ArenaConfig, count: int, kind_names: Sequence[str]) -> list[Obstacle]:
    """``count`` obstacles in distinct cells, each of a kind of ``kind_names`` picked from ``rng``, then drawn by
    its kind in size, colour and place."""
    check_obstacle_count(arena, count)
    drawn = kinds_named(kind_names)
    free = cells(arena)
    chosen = rng.choice(len(free), size=count, replace=False) if count else []
    return [_pick(rng, drawn).draw(rng, _in_cell(rng, free[int(k)])) for k in chosen]


def _pick(rng: np.random.Generator, drawn: tuple[ObstacleKind, ...]) -> ObstacleKind:
    """One of ``drawn`` from one uniform, each as likely: of two, the first below 1/2, so the default box and
    pillar are picked as they were before there were kinds."""
    return drawn[min(int(rng.random() * len(drawn)), len(drawn) - 1)]


def _in_cell(rng: np.random.Generator, centre: tuple[float, float]) -> Place:
    """Where an obstacle of a given reach sits in the cell at ``centre``: ``GAP`` kept to the cell's edges."""
    def place(reach: float) -> tuple[float, float]:
        slack = max(CELL / 2 - GAP - reach, 0.0)
        return centre[0] + float(rng.uniform(-slack, slack)), centre[1] + float(rng.uniform(-slack, slack))
    return place


def build_obstacles(client: int, obstacles: Sequence[Obstacle]) -> list[int]:
    """Static bodies with collision shapes (they block, occlude and can be hit); their ids."""
    return [kind_of(o.shape).build(client, o) for o in obstacles]
