"""A unicycle's motion: the pose a differential-drive robot reaches driving (v, w) for a while."""

from __future__ import annotations

import math

import numpy as np


def drive_arc(pose: np.ndarray, v: float, w: float, dt: float) -> np.ndarray:
    """A unicycle's pose [x, y, yaw] after driving (v, w) for dt (the exact arc)."""
    x, y, theta = pose
    if abs(w) < 1e-9:
        return np.array([x + v * dt * math.cos(theta), y + v * dt * math.sin(theta), theta])
    radius = v / w
    new_theta = theta + w * dt
    return np.array([x + radius * (math.sin(new_theta) - math.sin(theta)),
                     y - radius * (math.cos(new_theta) - math.cos(theta)), new_theta])
