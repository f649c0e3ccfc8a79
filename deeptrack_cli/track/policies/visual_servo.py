"""The classical monocular baseline: find the robot in the image, steer on offset and size.

What a roboticist would write instead of a network, after the ROS ``turtlebot_follower``
(linear = (z - goal) * k_z, angular = -x * k_x), with the depth z read from the image rather
than a depth camera: the target is a dark grey blob above the follower's own deck (the one most like
the previous detection), its apparent height gives z, its horizontal centre gives x. No simulator ground truth is used.
"""

from __future__ import annotations

import math

import numpy as np

from deeptrack_cli.track.detection import ROBOT_HEIGHT, find_boxes, most_like
from deeptrack_cli.track.policies.base import Action, EpisodeContext, Observation, Policy, register


def find_target(image: np.ndarray, previous: tuple[float, float] | None = None) -> tuple[float, float] | None:
    """(centre x, height) px of the blob most like the previous detection (the largest at first), or None."""
    box = most_like(find_boxes(image), image.shape[1], previous)
    return None if box is None else (box[0] + box[2] / 2.0, float(box[3]))


@register("visual-servo")
class VisualServoPolicy(Policy):
    """P-control on bearing and image-derived distance, gains set for the step length.

    With a gain of 1/step the follower closes the whole measured error in one step (the
    dead-beat choice for a stop-and-go loop); the ranges of the classes bound the answer.
    """

    def __init__(self, context: EpisodeContext):
        super().__init__(context)
        self.k_z = 1.0 / context.step_seconds
        self.k_x = 1.0 / context.step_seconds
        self.goal: float | None = None
        self.last: tuple[float, float] | None = None

    def reset(self) -> None:
        self.goal, self.last = None, None

    def act(self, observation: Observation) -> Action:
        if self.goal is None:
            self.last = find_target(observation.image1)
            self.goal = self._distance(self.last[1]) if self.last else self.context.start_distance
        seen = find_target(observation.image2, self.last)
        if seen is None:
            return Action(np.zeros(2))
        self.last = seen
        cx, h = seen
        camera = self.context.camera
        bearing = math.atan((cx - camera.width / 2) / camera.focal_px)  # positive: target to the right
        z = self._distance(h)
        v_hi, w_lo, w_hi = self.context.v_range[1], *self.context.w_range
        linear = float(np.clip((z - self.goal) * self.k_z, 0.0, v_hi))
        angular = float(np.clip(-bearing * self.k_x, w_lo, w_hi))
        return Action(np.array([linear, angular]))

    def _distance(self, height_px: float) -> float:
        return self.context.camera.focal_px * ROBOT_HEIGHT / max(height_px, 1.0)
