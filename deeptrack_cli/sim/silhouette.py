"""How many pixels a robot would show with nothing in front of it: the denominator of its visible share.

A robot's own pixels in a frame's segmentation say how much of it is seen; how much it would
show unoccluded needs the same camera looking at the same robot alone. This keeps a second
PyBullet client holding one robot and nothing else (no floor, no walls, no other body), places
the robot where the frame's robot stands relative to the follower, and counts its pixels in
that client's segmentation. The camera, the robot's model and its resting height are the
scene's, so a robot in plain view shows the same pixels in both (its visible share is 1).
"""

from __future__ import annotations

import numpy as np

from deeptrack_cli.configs.sim import SimConfig
from deeptrack_cli.perception.record import Sighting
from deeptrack_cli.sim.bullet import p
from deeptrack_cli.sim.camera import Camera
from deeptrack_cli.sim.robot import Robot
from deeptrack_cli.sim.scene import Scene

ORIGIN = np.zeros(3)  # the follower's pose in the silhouette client: places are relative to it


class Silhouettes:
    """``unoccluded_pixels(forward, left, heading)``: a robot's pixels in the follower's frame, seen alone."""

    def __init__(self, sim: SimConfig):
        self.client = p.connect(p.DIRECT)
        self.robot = Robot(self.client, sim.robot, np.array([2.0, 0.0, 0.0]), 1.0 / sim.physics_hz)
        self.camera = Camera(self.client, sim.camera, sim.arena)

    def unoccluded_pixels(self, forward: float, left: float, heading: float) -> int:
        self.robot.place(np.array([forward, left, heading]))
        _, ids = self.camera.capture(ORIGIN)
        return int(np.count_nonzero(ids == self.robot.body))

    def close(self) -> None:
        if self.client is not None and p.isConnected(self.client):
            p.disconnect(self.client)
        self.client = None

    def __enter__(self) -> Silhouettes:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def might_be_hidden(ids: np.ndarray, box: tuple[float, float, float, float], blockers: np.ndarray) -> bool:
    """Whether any pixel of a body that could stand in front of a robot (``blockers``: obstacles, other robots)
    lies in or around the robot's box (x, y, width, height px, grown by half its size): where none does,
    nothing hides it and its visible share is 1 without a second render."""
    x, y, width, height = box
    grow = 0.5 * max(width, height) + 2
    top, bottom = max(int(y - grow), 0), min(int(y + height + grow) + 1, ids.shape[0])
    left, right = max(int(x - grow), 0), min(int(x + width + grow) + 1, ids.shape[1])
    return bool(np.isin(ids[top:bottom, left:right], blockers).any())


def visible_share(pixels: int, unoccluded: int) -> float:
    """A robot's own pixels over those it shows alone, at most 1 (the two renders differ by a few pixels at
    the wheels, where the scene's robot sinks a millimetre into the floor)."""
    return min(pixels / unoccluded, 1.0) if unoccluded > 0 else 1.0


def share_of(scene: Scene, ids: np.ndarray, robot: Sighting, silhouettes: Silhouettes) -> float:
    """The visible share of a robot seen in a frame of ``scene`` (``ids``: the frame's body id per pixel; the
    robot's identity is 0 for the target, k for distractor k): 1 where no obstacle or other robot shows near it,
    else its pixels over those a second render of it alone gives. Both recorders of robot labels, the pair and
    the continuous one, call it."""
    bodies = [scene.target.body, *(d.body for d in scene.distractors)]
    blockers = np.array([*scene.obstacles, *(b for k, b in enumerate(bodies) if k != robot.identity)])
    if not len(blockers) or not might_be_hidden(ids, robot.box, blockers):
        return 1.0
    return visible_share(robot.pixels, silhouettes.unoccluded_pixels(robot.forward, robot.left, robot.heading))
