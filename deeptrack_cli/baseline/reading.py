"""One pair read without learning: where the target stands in I1 and in I2, and the arc between.

The target is found by the visual servo's detector (``track/detection.py``). Its base centre
in the follower's frame comes from the detection's range and bearing, corrected for what the
ground row sees: the base's lower rim or a drive wheel's contact with the floor, both nearer
than the centre. The follower stands still during the step, so the change between the two
frames is the target's own motion; the protocol starts every target with the follower's
heading (docs/protocol.md §6), so the arc from that heading through the two positions gives
(v, w) exactly, up to the detection's errors (docs/protocol.md §14).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from deeptrack_cli.configs.collect import CollectConfig
from deeptrack_cli.configs.sim import CameraConfig
from deeptrack_cli.domain.classes import nearest_class
from deeptrack_cli.sim.pose import arc_velocity
from deeptrack_cli.vision.detection import (
    MIN_ASPECT,
    MIN_FILL,
    dark_mask,
    find_boxes,
    ground_contact_visible,
    most_like,
    range_and_bearing,
    stands_on_floor,
)

BASE_RADIUS = 0.176  # m, the Kobuki base cylinder (urdf/turtlebot2.urdf)
BASE_BOTTOM = 0.02  # m, the base cylinder's lower face above the floor (urdf/turtlebot2.urdf)
START_HEADING = 0.0  # rad, the target's heading at I1 relative to the follower: the protocol places it so
# I2 is read again with the heading its arc gives until it moves less than HEADING_TOLERANCE; a chord of a
# few centimetres (v near 0) gives too uncertain a heading to settle, so it stops after HEADING_PASSES
HEADING_TOLERANCE = 1e-3  # m
HEADING_PASSES = 10


@dataclass(frozen=True)
class Detection:
    """The target found in one frame, as the visual servo reads it."""

    range_m: float  # camera to the robot along the optical axis: where it meets the floor, or from its height
    bearing: float  # rad, positive left, of its base
    on_floor: bool  # the range is read from the ground-contact row (else from the apparent height)
    cue: tuple[float, float]  # (centre x, height) px of its box: what the next frame's detection is matched to


def detect(image: np.ndarray, camera: CameraConfig, previous: tuple[float, float] | None = None) -> Detection | None:
    """The target in one frame: the detection most like ``previous`` (the largest at first), or None.

    Only blobs standing on the floor count: one whose bottom is above the horizon is not a
    robot, and its range would be read from its height.
    """
    mask = dark_mask(image)
    boxes = [box for box in find_boxes(image, mask, MIN_ASPECT, MIN_FILL) if stands_on_floor(box, camera)]
    box = most_like(boxes, image.shape[1], previous)
    if box is None:
        return None
    z, bearing = range_and_bearing(mask, box, camera)
    return Detection(z, bearing, ground_contact_visible(box, camera), (box[0] + box[2] / 2.0, float(box[3])))


def base_centre(detection: Detection, camera: CameraConfig, wheel_offset: float, heading: float) -> np.ndarray:
    """[forward, left] m of the target's base centre in the follower's frame, the target turned ``heading``.

    The lowest dark row is the lower of two edges: the base's, 0.02 m above the floor and one
    radius nearer than the centre, and the nearer drive wheel's contact with the floor,
    ``wheel_offset`` |sin heading| nearer. Each row falls as the robot recedes, so the centre
    is the farther of the two depths that explain the row seen.
    """
    z = detection.range_m
    if detection.on_floor:
        edge = z * (camera.mount_z - BASE_BOTTOM) / camera.mount_z + BASE_RADIUS
        depth = max(edge, z + wheel_offset * abs(math.sin(heading)))
    else:
        depth = z + BASE_RADIUS  # the apparent height spans the near side
    return np.array([camera.mount_x + depth, depth * math.tan(detection.bearing)])


@dataclass(frozen=True)
class PairReading:
    """What the baseline makes of one pair."""

    velocity: np.ndarray  # (2,) [v, w], its estimate, or the fallback when the target was not found
    label: int  # the class nearest to ``velocity``
    found: bool  # the target was found in both frames
    before: np.ndarray  # (2,) [forward, left] m at I1 (NaN when not found)
    after: np.ndarray  # (2,) ... at I2


@dataclass(frozen=True)
class PairReader:
    """The baseline for one dataset: its camera, step length, velocity ranges and class table."""

    camera: CameraConfig
    wheel_offset: float  # m, a drive wheel's distance from the base centre (half the wheel separation)
    step_seconds: float
    v_range: tuple[float, float]
    w_range: tuple[float, float]
    classes: np.ndarray  # (K, 2)

    @classmethod
    def for_collection(cls, config: CollectConfig, classes: np.ndarray) -> PairReader:
        return cls(config.sim.camera, config.sim.robot.wheel_separation / 2, config.step_seconds, config.v_range,
                   config.w_range, np.asarray(classes))

    @property
    def fallback(self) -> np.ndarray:
        """The answer when the target is not found: the middle of the speed range, straight on."""
        return np.array([sum(self.v_range) / 2, 0.0])

    @property
    def fallback_label(self) -> int:
        return self._label(self.fallback)

    def read(self, image1: np.ndarray, image2: np.ndarray) -> PairReading:
        first = detect(image1, self.camera)
        second = detect(image2, self.camera, first.cue) if first else None
        missing = np.full(2, np.nan)
        if first is None:
            return self._fallback(missing, missing)
        before = base_centre(first, self.camera, self.wheel_offset, START_HEADING)
        if second is None:
            return self._fallback(before, missing)
        start = np.array([*before, START_HEADING])
        after = self._after(start, second)
        velocity = self.clip(arc_velocity(start, after, self.step_seconds))
        return PairReading(velocity, self._label(velocity), True, before, after)

    def _after(self, start: np.ndarray, second: Detection) -> np.ndarray:
        """The base centre at I2: its depth depends on the heading the target turned to, which the arc gives."""
        after = base_centre(second, self.camera, self.wheel_offset, START_HEADING)
        for _ in range(HEADING_PASSES):
            heading = START_HEADING + arc_velocity(start, after, self.step_seconds)[1] * self.step_seconds
            again = base_centre(second, self.camera, self.wheel_offset, heading)
            if np.abs(again - after).max() < HEADING_TOLERANCE:
                return again
            after = again
        return after

    def _fallback(self, before: np.ndarray, after: np.ndarray) -> PairReading:
        return PairReading(self.fallback, self._label(self.fallback), False, before, after)

    def _label(self, velocity: np.ndarray) -> int:
        return int(nearest_class(self.classes, velocity)[0])

    def clip(self, velocity: np.ndarray) -> np.ndarray:
        """The estimate within the ranges every command is drawn from (a misdetection can read anything)."""
        return np.array([np.clip(velocity[0], *self.v_range), np.clip(velocity[1], *self.w_range)])
