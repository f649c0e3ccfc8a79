"""One perception record for one frame: every robot seen, and the free floor ahead.

Every source of what a follower perceives emits this record: the simulator's truth
(``truth.py``: every robot whose own pixels are in the frame), the learned networks and the
OpenCV detector. The tracker (``tracking/``) reads nothing else, so a new perceiver is a new
function that returns a ``Perception``.

Places are in the follower's base frame at the frame's time: ``forward`` along its heading,
``left`` to its left, metres; bearings are positive to the left. A field a source cannot give
is ``None`` (the OpenCV detector gives no heading; only the truth gives identities).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

TRUTH, NETWORK, DETECTOR, OPENCV = "truth", "network", "detector", "opencv"
SOURCES = (TRUTH, NETWORK, DETECTOR, OPENCV)
TARGET_IDENTITY = 0  # the truth's identity of the target; distractors are 1, 2, ...

Box = tuple[float, float, float, float]  # (x, y, width, height) px of the frame


@dataclass(frozen=True)
class Sighting:
    """One robot seen in one frame."""

    forward: float  # m, in the follower's base frame
    left: float  # m
    score: float  # 0..1: how sure the source is that this is a robot
    source: str  # one of SOURCES
    box: Box | None = None  # px, where it shows in the frame
    heading: float | None = None  # rad, its heading relative to the follower's
    velocity: tuple[float, float] | None = None  # (v m/s, w rad/s) of the robot itself, where the source reads it
    identity: int | None = None  # the truth only: TARGET_IDENTITY for the target, 1.. for the distractors
    pixels: int | None = None  # its own visible pixels (the truth, or a detector's mask)
    visible_share: float | None = None  # the truth only: its visible pixels over those it would show unoccluded

    def __post_init__(self) -> None:
        if self.source not in SOURCES:
            raise ValueError(f"sighting source {self.source!r} is not one of {', '.join(SOURCES)}")
        if not (math.isfinite(self.forward) and math.isfinite(self.left)):
            raise ValueError(f"sighting place ({self.forward}, {self.left}) is not finite")
        if not 0.0 <= self.score <= 1.0:
            raise ValueError(f"sighting score {self.score} is outside 0..1")

    @property
    def distance(self) -> float:
        return math.hypot(self.forward, self.left)

    @property
    def bearing(self) -> float:
        return math.atan2(self.left, self.forward)

    @classmethod
    def polar(cls, distance: float, bearing: float, **fields) -> Sighting:
        """A sighting given by distance (m) and bearing (rad, positive left)."""
        return cls(distance * math.cos(bearing), distance * math.sin(bearing), **fields)


@dataclass(frozen=True)
class FreeFloor:
    """How far the floor ahead is free, bearing by bearing (a scan): ``ranges[k]`` m along ``bearings[k]``."""

    bearings: np.ndarray  # (B,) rad, left to right as the image's columns go
    ranges: np.ndarray  # (B,) m, capped at the source's reach

    def __post_init__(self) -> None:
        if self.bearings.shape != self.ranges.shape or self.bearings.ndim != 1:
            raise ValueError(f"a free-floor scan needs one range per bearing, got {self.ranges.shape} ranges for "
                             f"{self.bearings.shape} bearings")


@dataclass(frozen=True)
class Perception:
    """What one frame shows: its time, every robot seen in it and, where the source reads it, the free floor."""

    time: float  # s since the episode began
    robots: tuple[Sighting, ...] = ()
    free_floor: FreeFloor | None = None
    sources: tuple[str, ...] = field(default=())  # the sources merged into this record

    def places(self) -> np.ndarray:
        """(N, 2) [forward, left] of every robot seen."""
        return np.array([[s.forward, s.left] for s in self.robots], dtype=np.float64).reshape(-1, 2)

    def of_identity(self, identity: int) -> Sighting | None:
        """The truth's sighting of one robot, or None when it is not seen."""
        return next((s for s in self.robots if s.identity == identity), None)

    @property
    def target(self) -> Sighting | None:
        """The truth's sighting of the target (None from any other source, or when the target is not seen)."""
        return self.of_identity(TARGET_IDENTITY)
