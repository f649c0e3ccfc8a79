"""The classical monocular follower: detect the robot, steer on bearing and range; both modes.

After the ROS ``turtlebot_follower`` (linear = (z - goal_z) * z_scale, angular = -x * x_scale)
with the range z read from the image instead of a depth camera. No simulator truth is used.

At camera rate (continuous): the target is the dark grey blob (at least 0.4 times as wide as
tall and filling a quarter of its box: not wall trim, not a door frame) most like the previous
detection. Its range comes from where it stands on the floor, z = f h_cam / (y_bottom - c_y)
for a level camera at height h_cam (within 0.2 m of the base-to-base distance from 1 to 4.5 m
at 160x120), or, when its bottom is hidden behind the own deck, from its apparent height,
z = f H / h (H = 0.415 m). Its bearing comes from the centre of its lowest quarter, the base,
which stays clear of dark wall trim the blob may have merged with above. The goal distance is
the standoff. When the detection is lost it turns on the spot towards the side the target was
last seen on, as a user of the ROS node would add. Gains were tuned on episodes no reported
figure uses (seeds 1000-1009, docs/protocol.md §12).

In stop-and-go (the paper's protocol): the blob above the follower's own deck most like the
previous detection; its apparent height gives z, its horizontal centre gives x; the goal is
the distance seen in the first frame, and the gains are 1 / step (dead-beat: the whole
measured error is closed in one step), bounded by the ranges of the classes.
"""

from __future__ import annotations

import math

import numpy as np

from deeptrack_cli.control.law import SEARCH_TURN
from deeptrack_cli.policies.base import CONTINUOUS, NO_AIM, STOP_AND_GO, Action, Policy, PolicyContext, register
from deeptrack_cli.vision.detection import (
    MIN_ASPECT,
    MIN_FILL,
    ROBOT_HEIGHT,
    dark_mask,
    find_boxes,
    most_like,
    range_and_bearing,
)

K_Z = 1.6  # 1/s, speed per metre of range error (turtlebot_follower's z_scale)
K_X = 2.5  # 1/s, turn rate per radian of bearing


def find_target(image: np.ndarray, previous: tuple[float, float] | None = None) -> tuple[float, float] | None:
    """(centre x, height) px of the blob most like the previous detection (the largest at first), or None."""
    box = most_like(find_boxes(image), image.shape[1], previous)
    return None if box is None else (box[0] + box[2] / 2.0, float(box[3]))


@register("visual-servo")
class VisualServoPolicy(Policy):
    """At camera rate (continuous mode)."""

    modes = frozenset({CONTINUOUS})

    def __init__(self, context: PolicyContext):
        super().__init__(context)
        self.reset()

    def reset(self) -> None:
        self.last: tuple[float, float] | None = None  # (centre x, height) px
        self.last_bearing = 0.0
        self.followed_box = None

    def act(self, observation, info) -> Action:
        image = observation["image"]
        mask = dark_mask(image)
        box = most_like(find_boxes(image, mask, MIN_ASPECT, MIN_FILL), image.shape[1], self.last)
        self.followed_box = box  # the video marks the blob it follows (``Policy.video_marks``)
        if box is None:
            return Action(self.limited(0.0, math.copysign(SEARCH_TURN, self.last_bearing)), note="searching",
                          aim=NO_AIM)
        self.last = (box[0] + box[2] / 2.0, float(box[3]))
        z, bearing = range_and_bearing(mask, box, self.context.camera)
        self.last_bearing = bearing
        velocity = self.limited(K_Z * (z - self.context.standoff), K_X * bearing)
        note = f"z {z:.2f} m, bearing {math.degrees(bearing):+.0f} deg"
        aim = (self.context.camera.mount_x + z, z * math.tan(bearing))  # the blob's base, in the base frame
        return Action(velocity, note=note, aim=aim)


@register("visual-servo")
class PairVisualServoPolicy(Policy):
    """On the pair of the paper's protocol (stop-and-go mode)."""

    modes = frozenset({STOP_AND_GO})

    def __init__(self, context: PolicyContext):
        super().__init__(context)
        self.reset()

    def reset(self) -> None:
        self.last: tuple[float, float] | None = None  # (centre x, height) px
        self.goal: float | None = None  # the distance to keep, seen in the first frame

    def act(self, observation, info) -> Action:
        image1, image2 = observation["image"]
        step = self.context.step_seconds
        if self.goal is None:
            self.last = find_target(image1)
            self.goal = self._distance(self.last[1]) if self.last else self.context.start_distance
        seen = find_target(image2, self.last)
        if seen is None:
            return Action(np.zeros(2))
        self.last = seen
        cx, h = seen
        camera = self.context.camera
        bearing = math.atan((cx - camera.width / 2) / camera.focal_px)  # positive: target to the right
        z = self._distance(h)
        v_hi, w_lo, w_hi = self.context.v_range[1], *self.context.w_range
        linear = float(np.clip((z - self.goal) * (1.0 / step), 0.0, v_hi))
        angular = float(np.clip(-bearing * (1.0 / step), w_lo, w_hi))
        return Action(np.array([linear, angular]))

    def _distance(self, height_px: float) -> float:
        return self.context.camera.focal_px * ROBOT_HEIGHT / max(height_px, 1.0)
