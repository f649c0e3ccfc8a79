"""The simulator's truth as a perception record: every robot whose own pixels are in the frame.

A robot is seen when at least ``min_pixels`` pixels of the frame's segmentation are its body,
so a robot hidden behind an obstacle or another robot is not seen, even inside the field of
view; its box is the bounding box of those pixels. Its place, heading and velocity are the
simulator's. This is what the privileged expert perceives: the same record a network or a
detector gives the follower, with no error in it.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from deeptrack_cli.perception.record import TRUTH, FreeFloor, Perception, Sighting

MIN_PIXELS = 1  # a robot with fewer own pixels in the frame is not seen


@dataclass(frozen=True)
class TrueRobot:
    """One robot of the scene as the simulator knows it."""

    identity: int  # TARGET_IDENTITY for the target, 1.. for the distractors
    body: int  # its body id in the segmentation
    relative: np.ndarray  # [forward m, left m, heading rad] in the follower's frame
    velocity: tuple[float, float]  # (v, w) it is driving


def mask_box(mask: np.ndarray) -> tuple[float, float, float, float]:
    """(x, y, width, height) px of the bounding box of a non-empty boolean mask."""
    rows, cols = np.flatnonzero(mask.any(axis=1)), np.flatnonzero(mask.any(axis=0))
    return float(cols[0]), float(rows[0]), float(cols[-1] - cols[0] + 1), float(rows[-1] - rows[0] + 1)


def truth_perception(time: float, ids: np.ndarray, robots: Sequence[TrueRobot], free_floor: FreeFloor | None = None,
                     min_pixels: int = MIN_PIXELS) -> Perception:
    """The record of one frame from its segmentation ``ids`` (H, W) and the scene's robots."""
    seen = []
    for robot in robots:
        mask = ids == robot.body
        pixels = int(np.count_nonzero(mask))
        if pixels < min_pixels:
            continue
        forward, left, heading = (float(x) for x in robot.relative)
        seen.append(Sighting(forward, left, 1.0, TRUTH, box=mask_box(mask), heading=heading,
                             velocity=(float(robot.velocity[0]), float(robot.velocity[1])), identity=robot.identity,
                             pixels=pixels))
    return Perception(float(time), tuple(seen), free_floor, (TRUTH,))
