"""A robot's visible share: its pixels in the frame over those it shows alone (sim/silhouette.py)."""

from __future__ import annotations

import numpy as np

from deeptrack_cli.configs.collect import with_image_size
from deeptrack_cli.configs.sim import SimConfig
from deeptrack_cli.perception.truth import mask_box
from deeptrack_cli.sim.bullet import p
from deeptrack_cli.sim.camera import Camera
from deeptrack_cli.sim.robot import Robot
from deeptrack_cli.sim.silhouette import Silhouettes, might_be_hidden, visible_share

SIM = with_image_size(SimConfig(), 160, 120)


def pixels_behind_a_box(lateral_cover: tuple[float, float]) -> tuple[int, np.ndarray, int, tuple]:
    """A robot 2 m ahead and a thin box 1 m ahead covering ``lateral_cover`` (m, left positive) of the view:
    the robot's own pixels, the frame's ids, the box's body id and the box of the robot's pixels."""
    client = p.connect(p.DIRECT)
    try:
        robot = Robot(client, SIM.robot, np.array([2.0, 0.0, 0.0]), 1.0 / SIM.physics_hz)
        low, high = lateral_cover
        half = [0.02, (high - low) / 2, 0.6]
        shape = p.createVisualShape(p.GEOM_BOX, halfExtents=half, physicsClientId=client)
        box = p.createMultiBody(0, -1, shape, [1.0, (low + high) / 2, 0.6], physicsClientId=client)
        _, ids = Camera(client, SIM.camera, SIM.arena).capture(np.zeros(3))
        mask = ids == robot.body
        return int(np.count_nonzero(mask)), ids, box, mask_box(mask)
    finally:
        p.disconnect(client)


def test_a_robot_half_behind_a_box_shows_about_half_of_itself():
    with Silhouettes(SIM) as silhouettes:
        alone = silhouettes.unoccluded_pixels(2.0, 0.0, 0.0)
    seen, ids, box, robot_box = pixels_behind_a_box((0.0, 0.6))  # the box hides the robot's left half
    assert alone > 100
    assert 0.35 < visible_share(seen, alone) < 0.65
    assert might_be_hidden(ids, robot_box, np.array([box]))


def test_a_robot_in_plain_view_shows_all_of_itself():
    with Silhouettes(SIM) as silhouettes:
        alone = silhouettes.unoccluded_pixels(2.0, 0.0, 0.0)
    seen, ids, box, robot_box = pixels_behind_a_box((1.5, 1.6))  # the box stands far to the left, out of view
    assert visible_share(seen, alone) > 0.97
    assert not might_be_hidden(ids, robot_box, np.array([box]))
    assert visible_share(10, 0) == 1.0  # a robot that shows nothing alone: nothing to divide by
