"""The classical monocular baseline: find the robot in the image, steer on offset and size.

What a roboticist would write instead of a network, after the ROS ``turtlebot_follower``
(linear = (z - goal) * k_z, angular = -x * k_x), with the depth z read from the image rather
than a depth camera: the target is a dark grey blob above the follower's own deck (the one most like
the previous detection), its apparent height gives z, its horizontal centre gives x. No simulator ground truth is used.
"""

from __future__ import annotations

import math

import cv2
import numpy as np

from deeptrack_cli.track.policies.base import Action, EpisodeContext, Observation, Policy, register

ROBOT_HEIGHT = 0.415  # m, floor to the top plate of a TurtleBot-2
DARK_VALUE = 110  # HSV value below which a pixel may belong to the robot (dark parts, lit) ...
DARK_SATURATION = 40  # ... and saturation below: the robot is grey, the floor's grout and walls are tinted
OWN_DECK_FRACTION = 0.12  # the bottom of the frame shows the follower's own plate


def dark_mask(image: np.ndarray) -> np.ndarray:
    """(H, W) uint8, 1 where a pixel may belong to a robot (dark grey) above the own deck."""
    hsv = cv2.cvtColor(image, cv2.COLOR_RGB2HSV)
    mask = ((hsv[:, :, 2] < DARK_VALUE) & (hsv[:, :, 1] < DARK_SATURATION)).astype(np.uint8)
    mask[deck_row(image.shape[0]):] = 0
    return cv2.morphologyEx(mask, cv2.MORPH_CLOSE, np.ones((5, 5), np.uint8))


def deck_row(height: int) -> int:
    """The first image row showing the follower's own deck."""
    return int(height * (1 - OWN_DECK_FRACTION))


def find_boxes(image: np.ndarray, mask: np.ndarray | None = None, min_aspect: float = 0.0,
               min_fill: float = 0.0) -> list[tuple[int, int, int, int]]:
    """(x, y, width, height) px of every dark grey blob above the own deck, largest first.

    ``min_aspect`` drops blobs narrower than that fraction of their height (wall trim is a
    thin line; a TurtleBot-2 is about as wide as it is tall) and ``min_fill`` those covering
    less of their box (a door's dark frame is an outline; a robot fills 0.6-0.95 of its box).
    """
    mask = dark_mask(image) if mask is None else mask
    count, _, stats, _ = cv2.connectedComponentsWithStats(mask)
    boxes = [(int(x), int(y), int(w), int(h), int(area)) for x, y, w, h, area in stats[1:count]
             if area >= 12 and w >= min_aspect * h and area >= min_fill * w * h]
    return [box[:4] for box in sorted(boxes, key=lambda b: -b[4])]


def find_blobs(image: np.ndarray) -> list[tuple[float, float]]:
    """(horizontal centre in px, height in px) of every dark grey blob above the own deck."""
    return [(x + w / 2.0, float(h)) for x, _y, w, h in find_boxes(image)]


def most_like(boxes: list[tuple[int, int, int, int]], width: int,
              previous: tuple[float, float] | None) -> tuple[int, int, int, int] | None:
    """The box most like the previous (centre, height) detection, the largest at first; or None."""
    if not boxes:
        return None
    if previous is None:
        return boxes[0]
    px, ph = previous
    return min(boxes, key=lambda b: abs(b[0] + b[2] / 2 - px) / width + abs(np.log(b[3] / max(ph, 1.0))))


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
