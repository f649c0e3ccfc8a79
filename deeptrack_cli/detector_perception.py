"""The robot detector as a perceiver: every robot and the free floor of each frame, as one perception record.

``detected`` reads one frame at the detector's size; ``DetectorPerceiver`` keeps what a two-frame
detector needs between calls (the frame before) and resizes a frame of another size to the
detector's, so the ``Follower`` API (follower.py) and the ``detector-follower`` policies read frames
the same way.
"""

from __future__ import annotations

import cv2
import numpy as np

from deeptrack_cli.model.detector import RobotDetector, answer, decode, free_floor_ranges
from deeptrack_cli.perception.record import FreeFloor, Perception


def detected(model: RobotDetector, image: np.ndarray, before: np.ndarray | None, now: float, threshold: float,
             bearings: np.ndarray) -> Perception:
    """The detector's record of one RGB frame (H, W, 3) uint8 at the detector's size: every robot scored at least
    ``threshold`` and the free floor along ``bearings``; a two-frame detector also reads ``before`` (the frame
    itself again when there is none yet)."""
    images = image
    if model.config.frames == 2:
        images = np.concatenate([image, image if before is None else before], axis=2)
    outputs = answer(model, images[None])
    robots = decode(outputs, model.config, threshold=threshold)[0]
    return Perception(now, robots, FreeFloor(bearings, free_floor_ranges(outputs, model.config)[0]))


class DetectorPerceiver:
    """A robot detector, its frame size and the frame before (the module's text)."""

    takes_hint = False  # a detector finds every robot: it is told nothing of the target

    def __init__(self, model: RobotDetector, bearings: np.ndarray, threshold: float):
        """``bearings``: the free-floor scan's, left to right; ``threshold``: the lowest score a robot is kept at."""
        self.model, self.bearings, self.threshold = model, bearings, threshold
        self.size = (model.config.width, model.config.height)
        self.reset()

    def reset(self) -> None:
        self.previous: np.ndarray | None = None  # the last frame, for a two-frame detector

    def snapshot(self) -> np.ndarray | None:
        return self.previous

    def restore(self, saved: np.ndarray | None) -> None:
        self.previous = saved

    def checked(self, frame: np.ndarray) -> np.ndarray:
        """``frame`` if it can be read (at least 2x2 pixels), else a ``ValueError``."""
        if min(frame.shape[:2]) < 2:
            raise ValueError(f"frame of shape {frame.shape} is too small; send the camera's frame, at least 2x2")
        return frame

    def perceive(self, frame: np.ndarray, t: float, own_now: np.ndarray, expected: np.ndarray | None = None,
                 scan: np.ndarray | None = None) -> Perception:
        """The record of the RGB ``frame`` taken at ``t`` s; ``scan`` (ranges along ``bearings``), when given,
        takes the place of the detector's free-floor reading. ``own_now`` and ``expected`` are the pair network's."""
        image = self._resized(frame)
        record = detected(self.model, image, self.previous, t, self.threshold, self.bearings)
        self.previous = image
        if scan is not None:
            record = Perception(record.time, record.robots, FreeFloor(self.bearings, np.asarray(scan, float)))
        return record

    def _resized(self, frame: np.ndarray) -> np.ndarray:
        """The frame at the detector's size (its own copy: the caller may reuse its buffer)."""
        if (frame.shape[1], frame.shape[0]) == self.size:
            return frame.copy()
        return cv2.resize(frame, self.size, interpolation=cv2.INTER_AREA)
