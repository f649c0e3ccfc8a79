"""Finding the target robot in one follower frame with OpenCV: no network, no simulator truth.

The robot is a dark grey blob above the follower's own deck; among several, the one most
like the previous detection (``most_like``), or every one of them (``every_robot``: the
candidates the learned follower's association weighs). Its range comes from where it stands
on the floor, or from its apparent height when its bottom is hidden; its bearing from its
base's image column. The visual-servo policies and the learning-free baseline read the target
through these.
"""

from __future__ import annotations

import math

import cv2
import numpy as np

from deeptrack_cli.configs.sim import CameraConfig
from deeptrack_cli.perception import record

ROBOT_HEIGHT = 0.415  # m, floor to the top plate of a TurtleBot-2
DARK_VALUE = 110  # HSV value below which a pixel may belong to the robot (dark parts, lit) ...
DARK_SATURATION = 40  # ... and saturation below: the robot is grey, the floor's grout and walls are tinted
OWN_DECK_FRACTION = 0.12  # the bottom of the frame shows the follower's own plate
MIN_ASPECT = 0.4  # a blob narrower than this fraction of its height is wall trim, not a robot
MIN_FILL = 0.25  # a blob covering less of its box is a door frame's outline
FLOOR_ROWS = 2  # px, the least a box's bottom must lie below the horizon to be read as standing on the floor
ROBOT_WIDTH = 0.36  # m, a TurtleBot-2's diameter (the Kobuki base with its bumper)
# a blob standing on the floor is robot-sized when its height and width, read at the range its
# floor contact gives, are within this factor of a TurtleBot-2's (a grey pillar is too tall, a
# stretch of dark floor too flat or too wide)
SIZE_FACTOR = 1.4
# the score its sightings carry in the perception record: under the tracker's confident 0.5, so an OpenCV blob
# keeps a robot's track (the network's reading of it missed, or outside the gate) but starts none (walls, boxes)
OPENCV_SCORE = 0.3

Box = tuple[int, int, int, int]  # (x, y, width, height) px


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
               min_fill: float = 0.0) -> list[Box]:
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


def most_like(boxes: list[Box], width: int, previous: tuple[float, float] | None) -> Box | None:
    """The box most like the previous (centre, height) detection, the largest at first; or None."""
    if not boxes:
        return None
    if previous is None:
        return boxes[0]
    px, ph = previous
    return min(boxes, key=lambda b: abs(b[0] + b[2] / 2 - px) / width + abs(np.log(b[3] / max(ph, 1.0))))


def stands_on_floor(box: Box, camera: CameraConfig) -> bool:
    """True when the box's bottom lies below the horizon, as a robot's does on the floor before a level camera."""
    return box[1] + box[3] - camera.height / 2 >= FLOOR_ROWS


def ground_contact_visible(box: Box, camera: CameraConfig) -> bool:
    """True when the box's bottom is the robot's contact with the floor: above the own deck, below the horizon."""
    return box[1] + box[3] < deck_row(camera.height) - 1 and stands_on_floor(box, camera)


def range_and_bearing(mask: np.ndarray, box: Box, camera: CameraConfig) -> tuple[float, float]:
    """(range m, bearing rad, positive left) of the robot in ``box`` of the dark-pixel ``mask``.

    Range: z = f h_cam / (y_bottom - c_y) for a level camera at height h_cam, the forward
    distance from the camera to where the robot meets the floor; when that is hidden, f H / h
    from its apparent height. Bearing: the centre of the blob's lowest quarter, the base, which
    stays clear of dark wall trim the blob may have merged with above.
    """
    x, y, w, h = box
    bottom = y + h
    base = mask[max(bottom - max(h // 4, 2), y):bottom, x:x + w]
    columns = np.nonzero(base.any(axis=0))[0]
    centre = x + (columns.mean() + 0.5 if len(columns) else w / 2)
    bearing = -math.atan((centre - camera.width / 2) / camera.focal_px)
    if ground_contact_visible(box, camera):
        return camera.focal_px * camera.mount_z / (bottom - camera.height / 2), bearing
    return camera.focal_px * ROBOT_HEIGHT / max(h, 1), bearing


def every_robot(image: np.ndarray, camera: CameraConfig, score: float = OPENCV_SCORE) -> tuple[record.Sighting, ...]:
    """Every robot-shaped dark grey blob above the own deck (not wall trim, not a door frame) and,
    where it stands on the floor in view, robot-sized at its range, largest first, as the perception
    record's sightings with their boxes, each scored ``score`` (by default weak: ``OPENCV_SCORE``).
    ``camera`` must be the one ``image`` was taken with (its size included)."""
    mask = dark_mask(image)
    return tuple(record.Sighting.polar(*range_and_bearing(mask, box, camera), score=score, source=record.OPENCV,
                                       box=tuple(float(v) for v in box))
                 for box in find_boxes(image, mask, MIN_ASPECT, MIN_FILL) if robot_sized(box, camera))


def robot_sized(box: Box, camera: CameraConfig) -> bool:
    """Whether a box whose floor contact is in view is as tall and as wide as a TurtleBot-2 there
    (within ``SIZE_FACTOR``); a box whose bottom is hidden cannot be checked and passes, and the
    width of one cut by the frame's side is not checked."""
    if not ground_contact_visible(box, camera):
        return True
    x, y, width, height = box
    distance = camera.focal_px * camera.mount_z / (y + height - camera.height / 2)
    ratio = height / (camera.focal_px * ROBOT_HEIGHT / distance)
    if not 1 / SIZE_FACTOR <= ratio <= SIZE_FACTOR:
        return False
    if x == 0 or x + width == camera.width:
        return True
    return 1 / SIZE_FACTOR <= width / (camera.focal_px * ROBOT_WIDTH / distance) <= SIZE_FACTOR
