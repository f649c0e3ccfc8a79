"""A round pillar standing on the floor (its ``half`` is its radius twice)."""

from __future__ import annotations

import numpy as np

from deeptrack_cli.sim.bullet import p
from deeptrack_cli.sim.obstacle_kinds.base import Obstacle, Place, draw_color, draw_height
from deeptrack_cli.sim.obstacle_kinds.bodies import static_body
from deeptrack_cli.sim.rays import to_disc

RADIUS = (0.1, 0.3)  # m, the range its radius is drawn from


class Pillar:
    name = "pillar"

    def draw(self, rng: np.random.Generator, place: Place) -> Obstacle:
        radius = float(rng.uniform(*RADIUS))
        x, y = place(radius)
        return Obstacle(self.name, x, y, 0.0, (radius, radius), draw_height(rng), draw_color(rng))

    def footprint(self, obstacle: Obstacle) -> float:
        return obstacle.half[0]

    def floor_hit(self, obstacle: Obstacle, origin: np.ndarray, direction: np.ndarray) -> np.ndarray:
        return to_disc(origin, direction, np.array([obstacle.x, obstacle.y]), obstacle.half[0])

    def build(self, client: int, obstacle: Obstacle) -> int:
        radius = obstacle.half[0]
        collision = p.createCollisionShape(p.GEOM_CYLINDER, radius=radius, height=obstacle.height,
                                           physicsClientId=client)
        visual = p.createVisualShape(p.GEOM_CYLINDER, radius=radius, length=obstacle.height,
                                     rgbaColor=[*obstacle.color, 1.0], physicsClientId=client)
        return static_body(client, collision, visual, obstacle, obstacle.height / 2)


PILLAR = Pillar()
