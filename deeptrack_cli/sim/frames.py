"""2-D rigid transforms of planar poses, for moving the robot pair without changing their relation."""

from __future__ import annotations

import math

import numpy as np


def matrix(pose: np.ndarray) -> np.ndarray:
    c, s = math.cos(pose[2]), math.sin(pose[2])
    return np.array([[c, -s, pose[0]], [s, c, pose[1]], [0.0, 0.0, 1.0]])


def pose_of(m: np.ndarray) -> np.ndarray:
    return np.array([m[0, 2], m[1, 2], math.atan2(m[1, 0], m[0, 0])])


def apply(transform: np.ndarray, pose: np.ndarray) -> np.ndarray:
    """``pose`` moved by the rigid ``transform`` (3x3)."""
    return pose_of(transform @ matrix(pose))
