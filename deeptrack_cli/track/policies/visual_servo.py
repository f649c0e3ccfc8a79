"""The classical monocular baseline: find the robot in the image, steer on offset and size.

What a roboticist would write instead of a network, after the ROS ``turtlebot_follower``
(linear = (z - goal) * k_z, angular = -x * k_x), with the depth z read from the image rather
than a depth camera: the target is the largest dark blob above the follower's own deck, its
apparent height gives z, its horizontal centre gives x. No simulator ground truth is used.
"""

from __future__ import annotations

import math

import cv2
import numpy as np

from deeptrack_cli.track.policies.base import Action, EpisodeContext, Observation, Policy, register

ROBOT_HEIGHT = 0.415  # m, floor to the top plate of a TurtleBot-2
DARK_VALUE = 70  # HSV value below which a pixel may belong to the robot (its parts are near-black)
DARK_SATURATION = 90
OWN_DECK_FRACTION = 0.12  # the bottom of the frame shows the follower's own plate


def find_target(image: np.ndarray) -> tuple[float, float] | None:
    """(horizontal centre in px, height in px) of the largest dark blob, or None."""
    hsv = cv2.cvtColor(image, cv2.COLOR_RGB2HSV)
    mask = ((hsv[:, :, 2] < DARK_VALUE) & (hsv[:, :, 1] < DARK_SATURATION)).astype(np.uint8)
    height = image.shape[0]
    mask[int(height * (1 - OWN_DECK_FRACTION)):] = 0
    mask = cv2.morphologyEx(mask, cv2.MORPH_CLOSE, np.ones((5, 5), np.uint8))
    count, _, stats, _ = cv2.connectedComponentsWithStats(mask)
    if count <= 1:
        return None
    best = 1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA]))
    x, _y, w, h, area = stats[best]
    if area < 12:
        return None
    return x + w / 2.0, float(h)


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

    def reset(self) -> None:
        self.goal = None

    def act(self, observation: Observation) -> Action:
        if self.goal is None:
            first = find_target(observation.image1)
            self.goal = self._distance(first[1]) if first else self.context.start_distance
        seen = find_target(observation.image2)
        if seen is None:
            return Action(np.zeros(2))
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
