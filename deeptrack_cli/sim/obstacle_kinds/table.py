"""A pedestal table: a thin box top on one round leg, the top's underside above a robot's height.

A robot lower than the underside drives under the top and can hit only the leg, so the leg is
what the room's checks keep clear of and what the free-floor scan meets; the follower's camera
(0.297 m up, under every top) sees the floor and the robots under it, and the top hides what
stands behind it at its own height. A table whose underside a robot does not clear (a top drawn
or made lower than ``ROBOT_HEIGHT``) is met at the top's edge instead, as a box of the top's size.
"""

from __future__ import annotations

import math

import numpy as np

from deeptrack_cli.sim.bullet import p
from deeptrack_cli.sim.obstacle_kinds.base import Obstacle, Place, draw_color
from deeptrack_cli.sim.rays import to_box, to_disc
from deeptrack_cli.sim.robot import HEIGHT as ROBOT_HEIGHT

TOP_HALF = (0.3, 0.45)  # m, the range each half extent of the top is drawn from: 0.6-0.9 m across
TOP_HEIGHT = (0.5, 0.75)  # m, the range the top's upper face is drawn from: side and dining tables
TOP_THICKNESS = 0.03  # m: the underside is 0.47-0.72 m up, clear of the robot's 0.414 m
LEG_RADIUS = 0.05  # m, the pedestal's column


def passes_under(table: Obstacle) -> bool:
    """A robot clears the top's underside: it meets the leg alone."""
    return table.height - TOP_THICKNESS > ROBOT_HEIGHT


class Table:
    name = "table"

    def draw(self, rng: np.random.Generator, place: Place) -> Obstacle:
        half = (float(rng.uniform(*TOP_HALF)), float(rng.uniform(*TOP_HALF)))
        yaw = float(rng.uniform(-math.pi, math.pi))
        x, y = place(math.hypot(*half))  # the whole top keeps to its cell, so no two tops meet
        return Obstacle(self.name, x, y, yaw, half, float(rng.uniform(*TOP_HEIGHT)), draw_color(rng))

    def footprint(self, table: Obstacle) -> float:
        return LEG_RADIUS if passes_under(table) else math.hypot(*table.half)

    def floor_hit(self, table: Obstacle, origin: np.ndarray, direction: np.ndarray) -> np.ndarray:
        centre = np.array([table.x, table.y])
        if passes_under(table):
            return to_disc(origin, direction, centre, LEG_RADIUS)
        return to_box(origin, direction, centre, table.yaw, table.half)

    def build(self, client: int, table: Obstacle) -> int:
        """One static body: the leg its base, the top a link fixed on it, so a frame's segmentation and a contact
        name the table by one id."""
        leg = table.height - TOP_THICKNESS
        color = [*table.color, 1.0]
        leg_collision = p.createCollisionShape(p.GEOM_CYLINDER, radius=LEG_RADIUS, height=leg, physicsClientId=client)
        leg_visual = p.createVisualShape(p.GEOM_CYLINDER, radius=LEG_RADIUS, length=leg, rgbaColor=color,
                                         physicsClientId=client)
        top = [table.half[0], table.half[1], TOP_THICKNESS / 2]
        top_collision = p.createCollisionShape(p.GEOM_BOX, halfExtents=top, physicsClientId=client)
        top_visual = p.createVisualShape(p.GEOM_BOX, halfExtents=top, rgbaColor=color, physicsClientId=client)
        orientation = p.getQuaternionFromEuler([0, 0, table.yaw], physicsClientId=client)
        return p.createMultiBody(
            0, leg_collision, leg_visual, [table.x, table.y, leg / 2], orientation, linkMasses=[0],
            linkCollisionShapeIndices=[top_collision], linkVisualShapeIndices=[top_visual],
            linkPositions=[[0, 0, leg / 2 + TOP_THICKNESS / 2]], linkOrientations=[[0, 0, 0, 1]],
            linkInertialFramePositions=[[0, 0, 0]], linkInertialFrameOrientations=[[0, 0, 0, 1]],
            linkParentIndices=[0], linkJointTypes=[p.JOINT_FIXED], linkJointAxis=[[0, 0, 1]], physicsClientId=client)


TABLE = Table()
