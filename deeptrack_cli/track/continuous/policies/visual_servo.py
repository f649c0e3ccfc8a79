"""The classical monocular follower at camera rate: detect the robot, steer on bearing and range.

After the ROS ``turtlebot_follower`` (linear = (z - goal_z) * z_scale, angular = -x * x_scale)
with the range z read from the image instead of a depth camera. The target is the dark grey
blob (at least 0.4 times as wide as tall and filling a quarter of its box: not wall trim,
not a door frame) most like the previous detection. Its range comes from where it stands on the floor,
z = f h_cam / (y_bottom - c_y) for a level camera at height h_cam (within 0.2 m of the
base-to-base distance from 1 to 4.5 m at 160x120), or, when its bottom is hidden behind the
own deck, from its apparent height, z = f H / h (H = 0.415 m). Its bearing comes from the
centre of its lowest quarter, the base, which stays clear of dark wall trim the blob may have
merged with above. The goal distance is the standoff; no simulator ground truth is used.
When the detection is lost it turns on the spot towards the side the target was last seen on,
as a user of the ROS node would add.

Gains were tuned on episodes no reported figure uses (seeds 1000-1009, docs/protocol.md §12).
"""

from __future__ import annotations

import math

from deeptrack_cli.track.continuous.policies.base import ServoAction, ServoObservation, ServoPolicy, register
from deeptrack_cli.track.detection import MIN_ASPECT, MIN_FILL, dark_mask, find_boxes, most_like, range_and_bearing

K_Z = 1.6  # 1/s, speed per metre of range error (turtlebot_follower's z_scale)
K_X = 2.5  # 1/s, turn rate per radian of bearing
SEARCH_TURN = 0.4  # rad/s, turn towards the last side seen while the target is not detected


@register("visual-servo")
class ContinuousVisualServo(ServoPolicy):
    def __init__(self, context):
        super().__init__(context)
        self.last: tuple[float, float] | None = None  # (centre x, height) px
        self.last_bearing = 0.0

    def reset(self) -> None:
        self.last, self.last_bearing = None, 0.0

    def act(self, observation: ServoObservation) -> ServoAction:
        image = observation.frames.back(0).image
        mask = dark_mask(image)
        box = most_like(find_boxes(image, mask, MIN_ASPECT, MIN_FILL), image.shape[1], self.last)
        limits = self.context.limits
        if box is None:
            return ServoAction(limits.clip(0.0, math.copysign(SEARCH_TURN, self.last_bearing)), note="searching")
        self.last = (box[0] + box[2] / 2.0, float(box[3]))
        z, bearing = range_and_bearing(mask, box, self.context.camera)
        self.last_bearing = bearing
        velocity = limits.clip(K_Z * (z - self.context.standoff), K_X * bearing)
        note = f"z {z:.2f} m, bearing {math.degrees(bearing):+.0f} deg"
        return ServoAction(velocity, detection=box, note=note)
