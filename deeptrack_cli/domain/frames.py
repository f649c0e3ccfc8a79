"""Planar frames: a rotation by a heading, and points of a frame seen from a pose in it as (forward, left)."""

from __future__ import annotations

import math

import numpy as np


def rotation(yaw: float) -> np.ndarray:
    """(2, 2) the rotation by ``yaw`` rad (counter-clockwise)."""
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s], [s, c]])


def to_frame(pose: np.ndarray, points: np.ndarray) -> np.ndarray:
    """(..., 2) ``points`` of the frame ``pose`` [x, y, yaw] is given in, as (forward, left) m from that pose."""
    return (points - pose[:2]) @ rotation(pose[2])
