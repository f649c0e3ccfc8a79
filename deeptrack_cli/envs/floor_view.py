"""Where a place on the floor, or a robot standing there, falls in the follower's camera frame.

The camera is the simulator's (``sim/camera.py``): a level pinhole ``mount_x`` m ahead of the
base centre and ``mount_z`` m above the floor, looking along the follower's heading, with square
pixels and the focal length its horizontal field of view gives (``CameraConfig.focal_px``). A
point ``depth`` m ahead of the camera and ``left`` m to its left, ``z`` m above the floor, shows at
column ``W/2 - f left / depth`` and row ``H/2 + f (mount_z - z) / depth``, in px of the frame where
pixel k spans [k, k + 1) (so a box's (x, y, w, h) and these points agree). The floor shows below
the horizon (row H/2) and only from where the lowest row meets it: a floor point nearer than that,
or behind the camera, is not in the frame.
"""

from __future__ import annotations

import numpy as np

from deeptrack_cli.configs.sim import CameraConfig
from deeptrack_cli.vision.detection import ROBOT_HEIGHT, ROBOT_WIDTH

Box = tuple[float, float, float, float]  # (x, y, w, h) px of the camera frame
NEAREST_DEPTH = 0.05  # m ahead of the camera: a robot nearer than this has no box worth drawing


def nearest_floor(camera: CameraConfig) -> float:
    """m ahead of the base centre where the frame's lowest row meets the floor."""
    return camera.mount_x + camera.focal_px * camera.mount_z / (camera.height / 2)


def floor_pixels(points: np.ndarray, camera: CameraConfig) -> np.ndarray:
    """(N, 2) px (column, row) of N floor points given as (forward, left) m from the follower's base centre;
    a row of NaN for a point behind the camera or nearer than ``nearest_floor``."""
    points = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    depth = points[:, 0] - camera.mount_x
    shown = depth * (camera.height / 2) >= camera.focal_px * camera.mount_z  # the row is inside the frame
    safe = np.where(shown, depth, 1.0)
    f = camera.focal_px
    pixels = np.stack([camera.width / 2 - f * points[:, 1] / safe, camera.height / 2 + f * camera.mount_z / safe],
                      axis=1)
    pixels[~shown] = np.nan
    return pixels


def robot_box(forward: float, left: float, camera: CameraConfig) -> Box | None:
    """The box (cut to the frame) a TurtleBot-2 standing with its centre at (forward, left) m from the follower
    would show, from its near side's depth; None when it is behind the camera or out of the frame."""
    depth = forward - camera.mount_x - ROBOT_WIDTH / 2
    if depth < NEAREST_DEPTH:
        return None
    f, half = camera.focal_px, ROBOT_WIDTH / 2
    centre = camera.width / 2 - f * left / depth
    x0, x1 = max(centre - f * half / depth, 0.0), min(centre + f * half / depth, float(camera.width))
    y0 = max(camera.height / 2 - f * (ROBOT_HEIGHT - camera.mount_z) / depth, 0.0)
    y1 = min(camera.height / 2 + f * camera.mount_z / depth, float(camera.height))
    if x1 <= x0 or y1 <= y0:
        return None
    return x0, y0, x1 - x0, y1 - y0
