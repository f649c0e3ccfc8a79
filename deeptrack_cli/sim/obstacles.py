"""Static obstacles — boxes and pillars of several sizes and colours — laid out per episode.

The room's floor is cut into square cells of ``CELL`` metres; each obstacle takes one cell
at random and sits inside it with ``GAP`` to spare on every side, so two obstacles are
always at least ``2 * GAP`` apart and a robot (0.36 m across) can drive between any two. The
cells the robots start in are kept free. So the number that fits is a property of the room,
said in the error when more are asked for.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from deeptrack_cli.configs.sim import ArenaConfig
from deeptrack_cli.errors import UserInputError
from deeptrack_cli.sim.bullet import p

CELL = 2.0  # m, side of a layout cell
GAP = 0.45  # m, free floor an obstacle keeps to its cell's edges
WALL_CLEAR = 0.3  # m, a cell must keep this from the walls
KEPT_FREE = 4  # cells kept for the robots' start
PALETTE = ((0.75, 0.2, 0.15), (0.15, 0.45, 0.75), (0.85, 0.7, 0.2), (0.3, 0.6, 0.3), (0.6, 0.6, 0.62),
           (0.55, 0.35, 0.2), (0.8, 0.8, 0.78), (0.45, 0.25, 0.55))


@dataclass(frozen=True)
class Obstacle:
    shape: str  # 'box' or 'pillar'
    x: float  # m, centre
    y: float
    yaw: float  # rad (boxes)
    half: tuple[float, float]  # m, half extents (a pillar: its radius twice)
    height: float  # m
    color: tuple[float, float, float]

    @property
    def radius(self) -> float:
        """The circle that holds its footprint, for room checks."""
        return math.hypot(*self.half) if self.shape == "box" else self.half[0]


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


def lay_out(rng: np.random.Generator, arena: ArenaConfig, count: int) -> list[Obstacle]:
    """``count`` obstacles in distinct cells, each drawn in shape, size, colour and place."""
    check_obstacle_count(arena, count)
    free = cells(arena)
    chosen = rng.choice(len(free), size=count, replace=False) if count else []
    out = []
    for k in chosen:
        cx, cy = free[int(k)]
        if rng.random() < 0.5:
            half = (float(rng.uniform(0.15, 0.4)), float(rng.uniform(0.15, 0.4)))
            shape, yaw = "box", float(rng.uniform(-math.pi, math.pi))
            reach = math.hypot(*half)
        else:
            radius = float(rng.uniform(0.1, 0.3))
            half, shape, yaw, reach = (radius, radius), "pillar", 0.0, radius
        slack = max(CELL / 2 - GAP - reach, 0.0)
        x, y = cx + float(rng.uniform(-slack, slack)), cy + float(rng.uniform(-slack, slack))
        height = float(rng.uniform(0.4, 1.2))
        color = PALETTE[int(rng.integers(len(PALETTE)))]
        out.append(Obstacle(shape, x, y, yaw, half, height, color))
    return out


def build_obstacles(client: int, obstacles: list[Obstacle]) -> list[int]:
    """Static bodies with collision shapes (they block, occlude and can be hit); their ids."""
    bodies = []
    for o in obstacles:
        if o.shape == "box":
            extents = [o.half[0], o.half[1], o.height / 2]
            collision = p.createCollisionShape(p.GEOM_BOX, halfExtents=extents, physicsClientId=client)
            visual = p.createVisualShape(p.GEOM_BOX, halfExtents=extents, rgbaColor=[*o.color, 1.0],
                                         physicsClientId=client)
        else:
            collision = p.createCollisionShape(p.GEOM_CYLINDER, radius=o.half[0], height=o.height,
                                               physicsClientId=client)
            visual = p.createVisualShape(p.GEOM_CYLINDER, radius=o.half[0], length=o.height,
                                         rgbaColor=[*o.color, 1.0], physicsClientId=client)
        orientation = p.getQuaternionFromEuler([0, 0, o.yaw], physicsClientId=client)
        bodies.append(p.createMultiBody(0, collision, visual, [o.x, o.y, o.height / 2], orientation,
                                        physicsClientId=client))
    return bodies
