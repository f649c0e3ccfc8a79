"""Today's single-target pair network as a perceiver: its frame buffer, the pair it was trained on, and its reading
as the one perception record every source emits (perception/record.py).

The network reads the target from two frames ``gap`` seconds apart (the newest and the one at least that old),
told what the robot drove between them. ``PairPerceiver.perceive`` keeps the frames and, once it has the pair,
gives a ``Perception`` with the network's one robot (its place, scored by the network's own probability that
the target is in view; its heading and velocity stay in ``reading``), every robot the OpenCV detector finds
(weak sightings: they keep a robot's track but start none, vision/detection.py), and the free floor where
the network reads it (its free-range head) or a scan is given. ``Follower`` (follower.py) and the
``follower`` policies read it.
"""

from __future__ import annotations

import dataclasses
import math
from collections import deque

import numpy as np

from deeptrack_cli.configs.network import (
    FREE_RANGE,
    FREE_RANGE_SCALE,
    POSE,
    POSE_SCALE,
    VELOCITY,
    VELOCITY_SCALE,
    VISIBLE_LOGIT,
)
from deeptrack_cli.configs.sim import MIN_IMAGE_HEIGHT, MIN_IMAGE_WIDTH, CameraConfig
from deeptrack_cli.model.inference import PairPredictor
from deeptrack_cli.perception.record import NETWORK, FreeFloor, Perception, Sighting
from deeptrack_cli.vision.detection import every_robot

GAP_TOLERANCE = 0.9  # the pair's frames must be at least this fraction of the trained gap apart
MIN_FRAME_SIDE = 2  # px: a frame's band of rows and columns must survive the resize


@dataclasses.dataclass(frozen=True)
class NetworkReading:
    """What the network read from one pair: the target's place, heading and motion, and how sure it is."""

    visible: float  # probability that the target is in the newest frame
    distance: float  # m
    bearing: float  # rad, positive left
    heading: float  # rad, relative to the follower's
    speed: float  # m/s
    turn_rate: float  # rad/s

    @classmethod
    def of(cls, outputs: dict[str, np.ndarray]) -> NetworkReading:
        d, b, phi = (outputs[POSE] * np.asarray(POSE_SCALE)).tolist()
        v, w = (outputs[VELOCITY] * np.asarray(VELOCITY_SCALE)).tolist()
        return cls(1.0 / (1.0 + math.exp(-float(outputs[VISIBLE_LOGIT]))), d, b, phi, v, w)

    def sighting(self) -> Sighting:
        """The target's place as the record's sighting. Its heading and velocity readings are left out: the
        tracker's own estimate of the target's motion from the places serves the follower better (on the tuning
        seed's empty world, 6 x 30 s: the distance kept 0.07 m off the standoff from the places alone, 0.16 m with
        the network's heading and velocity taken in, at any heading spread up to 180 degrees)."""
        return Sighting.polar(self.distance, self.bearing, score=self.visible, source=NETWORK)


class PairPerceiver:
    """The frame buffer of a pair network and its reading as a record (the module's text)."""

    def __init__(self, predictor: PairPredictor, gap_seconds: float, camera: CameraConfig | None,
                 bearings: np.ndarray):
        """``camera``: the one the frames come from (None: no OpenCV sightings, the network's reading alone);
        ``bearings``: the free-range head's bins, left to right."""
        self.predictor, self.gap_seconds, self.camera = predictor, gap_seconds, camera
        self.bearings = bearings
        self.reads_free_range = FREE_RANGE in predictor.heads
        self.reset()

    def reset(self) -> None:
        self.frames: deque[tuple[float, np.ndarray, np.ndarray]] = deque()  # (t, prepared frame, own velocity)
        self.reading: NetworkReading | None = None

    @property
    def takes_hint(self) -> bool:
        """Whether the network is told where the target should be (``train --target-hint``)."""
        return self.predictor.takes_hint

    def snapshot(self) -> tuple:
        """What ``perceive`` changes, to ``restore`` after a refused call."""
        return self.frames.copy(), self.reading, self.predictor.seconds

    def restore(self, saved: tuple) -> None:
        frames, self.reading, self.predictor.seconds = saved
        self.frames = frames.copy()

    def checked(self, frame: np.ndarray) -> np.ndarray:
        """``frame`` if its band of rows the network reads keeps at least ``MIN_FRAME_SIDE`` rows, else a
        ``ValueError``."""
        low, high = self.predictor.input_rows
        rows = round(high * frame.shape[0]) - round(low * frame.shape[0])
        if min(rows, frame.shape[1]) < MIN_FRAME_SIDE:
            raise ValueError(f"frame of shape {frame.shape} is too small (its band of rows {low}..{high} keeps "
                             f"{rows} rows); send the camera's frame, at least {MIN_FRAME_SIDE}x{MIN_FRAME_SIDE}")
        return frame

    def perceive(self, frame: np.ndarray, t: float, own_now: np.ndarray, expected: np.ndarray | None = None,
                 scan: np.ndarray | None = None) -> Perception | None:
        """The record of the RGB ``frame`` taken at ``t`` s, the robot driving ``own_now`` [v, w] since the last;
        None until the buffer holds a pair the network was trained on. ``expected``: where the target should be,
        for a network that takes a hint; ``scan``: a free-range scan of this frame from elsewhere."""
        frame = np.ascontiguousarray(frame, dtype=np.uint8)
        kept = self.frames.copy()
        try:
            return self._perceive(frame, t, own_now, expected, scan)
        except BaseException:
            self.frames = kept  # a refused frame leaves the buffer as it was
            raise

    def _perceive(self, frame: np.ndarray, t: float, own_now: np.ndarray, expected: np.ndarray | None,
                  scan: np.ndarray | None) -> Perception | None:
        # a network with a window places it from the pair's first frame: keep the frames whole until then
        small = frame.copy() if self.predictor.windowed else self.predictor.prepare(frame)
        if small is frame:
            small = small.copy()  # a frame already at the input size: keep our own, the caller may reuse it
        self.frames.append((float(t), small, own_now))
        while len(self.frames) > 2 and self.frames[1][0] <= t - self.gap_seconds + 1e-9:
            self.frames.popleft()  # keep the newest frame at least gap seconds old, and all after it
        first_t, first, _ = self.frames[0]
        if t - first_t < self.gap_seconds * GAP_TOLERANCE:
            return None
        # what the robot drove between the two frames, as in training: the velocities reported
        # with every frame after the first (each one driven since the frame before it)
        own = np.mean([entry[2] for entry in list(self.frames)[1:]], axis=0)
        second = small
        if self.predictor.windowed:
            first, second = self.predictor.prepare_pair(first, second)
        outputs = self.predictor.answer_prepared(first, second, own, expected)
        reading = NetworkReading.of(outputs)
        if not all(map(math.isfinite, dataclasses.astuple(reading))):
            raise ValueError(f"the frame at t={t} led to a non-finite reading {reading}; nothing was changed: "
                             "check the frames and the odometry")
        self.reading = reading
        if scan is None and self.reads_free_range:
            scan = outputs[FREE_RANGE] * FREE_RANGE_SCALE
        floor = None if scan is None else FreeFloor(self.bearings, np.asarray(scan))
        return Perception(float(t), (reading.sighting(), *self._opencv(frame)), floor)

    def _opencv(self, frame: np.ndarray) -> tuple[Sighting, ...]:
        """Every robot the OpenCV detector finds in ``frame`` (none without a camera, or in a frame too small)."""
        height, width = frame.shape[:2]
        if self.camera is None or width < MIN_IMAGE_WIDTH or height < MIN_IMAGE_HEIGHT:
            return ()
        return every_robot(frame, dataclasses.replace(self.camera, width=width, height=height))
