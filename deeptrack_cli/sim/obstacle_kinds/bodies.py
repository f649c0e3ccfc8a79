"""The one way an obstacle's PyBullet body is put in the room: static (no mass), turned by its yaw."""

from __future__ import annotations

from deeptrack_cli.sim.bullet import p
from deeptrack_cli.sim.obstacle_kinds.base import Obstacle


def static_body(client: int, collision: int, visual: int, obstacle: Obstacle, z: float) -> int:
    """A body of the shapes ``collision`` and ``visual`` at the obstacle's place, its base frame ``z`` m up."""
    orientation = p.getQuaternionFromEuler([0, 0, obstacle.yaw], physicsClientId=client)
    return p.createMultiBody(0, collision, visual, [obstacle.x, obstacle.y, z], orientation, physicsClientId=client)
