"""A box standing on the floor, turned by a yaw: what a robot meets is its own footprint."""

from __future__ import annotations

import math

import numpy as np

from deeptrack_cli.sim.bullet import p
from deeptrack_cli.sim.obstacle_kinds.base import Obstacle, Place, draw_color, draw_height
from deeptrack_cli.sim.obstacle_kinds.bodies import static_body
from deeptrack_cli.sim.rays import to_box

HALF = (0.15, 0.4)  # m, the range each half extent is drawn from


class Box:
    name = "box"

    def draw(self, rng: np.random.Generator, place: Place) -> Obstacle:
        half = (float(rng.uniform(*HALF)), float(rng.uniform(*HALF)))
        yaw = float(rng.uniform(-math.pi, math.pi))
        x, y = place(math.hypot(*half))
        return Obstacle(self.name, x, y, yaw, half, draw_height(rng), draw_color(rng))

    def footprint(self, obstacle: Obstacle) -> float:
        return math.hypot(*obstacle.half)

    def floor_hit(self, obstacle: Obstacle, origin: np.ndarray, direction: np.ndarray) -> np.ndarray:
        return to_box(origin, direction, np.array([obstacle.x, obstacle.y]), obstacle.yaw, obstacle.half)

    def build(self, client: int, obstacle: Obstacle) -> int:
        extents = [obstacle.half[0], obstacle.half[1], obstacle.height / 2]
        collision = p.createCollisionShape(p.GEOM_BOX, halfExtents=extents, physicsClientId=client)
        visual = p.createVisualShape(p.GEOM_BOX, halfExtents=extents, rgbaColor=[*obstacle.color, 1.0],
                                     physicsClientId=client)
        return static_body(client, collision, visual, obstacle, obstacle.height / 2)


BOX = Box()
