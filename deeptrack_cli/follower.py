"""The learned follower as a library a robot can call: frames in, (v, w) out.

    from deeptrack_cli import Follower
    follower = Follower.load("models/follower.pt")
    v, w = follower.act(rgb_frame, t, own_velocity=(v_now, w_now))

No simulator is involved: the follower keeps its own frame buffer, forms the pair its network
was trained on (the newest frame and the one ``gap`` seconds before it), reads the target's
pose and velocity, tracks the target's motion over time (track/continuous/target_filter.py: a
Kalman filter in the robot's odometry frame) and drives the same law as the simulator's expert
(track/continuous/control.py): feedback on the newest reading's distance and bearing,
feed-forward from the filter's velocity of the target. Until it has the frames it needs it answers a
stop; when it cannot see the target it turns on the spot towards the side the filter puts it.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from deeptrack_cli.configs.track import FOLLOWER_V_RANGE, FOLLOWER_W_MAX
from deeptrack_cli.control.law import SEARCH_TURN, TargetEstimate, follow
from deeptrack_cli.control.target_filter import FilterNoise, TargetFilter
from deeptrack_cli.errors import UserInputError
from deeptrack_cli.model.checkpoint import load_checkpoint, model_from_checkpoint
from deeptrack_cli.model.inference import PairPredictor
from deeptrack_cli.model.network import POSE, POSE_SCALE, VELOCITY, VELOCITY_SCALE, VISIBLE_LOGIT

NEEDED = (POSE, VELOCITY, VISIBLE_LOGIT)
GAP_TOLERANCE = 0.9  # the pair's frames must be at least this fraction of the trained gap apart


@dataclass(frozen=True)
class FollowerReading:
    """What the network read from the last pair."""

    visible: float  # probability that the target is in the newest frame
    target: TargetEstimate  # its distance, bearing, relative heading and speed
    turn_rate: float  # its w, rad/s


class Follower:
    """A checkpoint trained on a continuous dataset, its frame buffer and the follower law."""

    def __init__(self, predictor: PairPredictor, gap_seconds: float, standoff: float | None = None,
                 feed_forward: bool = True, v_range: tuple[float, float] = FOLLOWER_V_RANGE,
                 w_max: float = FOLLOWER_W_MAX, filtered: bool = True, noise: FilterNoise = FilterNoise()):
        self.predictor = predictor
        self.gap_seconds = gap_seconds
        self.standoff = standoff  # None: keep the distance the target is first seen at
        self.feed_forward = feed_forward
        self.filter = TargetFilter(noise) if filtered else None
        self.v_range, self.w_max = v_range, w_max
        self.reset()

    @classmethod
    def load(cls, path: str | Path, standoff: float | None = None, feed_forward: bool = True,
             filtered: bool = True) -> Follower:
        """The follower in checkpoint ``path`` (made by `deeptrack train` on a continuous dataset).

        ``feed_forward=False`` drops the target's velocity from the law; ``filtered=False`` drives
        each reading as it comes, without the Kalman filter over time.
        """
        checkpoint = load_checkpoint(path)
        heads = tuple(checkpoint.get("model_config", {}).get("heads", ()))
        missing = [head for head in NEEDED if head not in heads]
        if checkpoint.get("kind") != "follower" or missing:
            raise UserInputError(f"{path} is not a follower checkpoint (it has no {', '.join(missing) or 'follower'} "
                                 "head); train one with `deeptrack train --data <continuous dataset>`")
        camera_hz = float(checkpoint["collect_config"]["continuous"]["camera_hz"])
        predictor = PairPredictor(model_from_checkpoint(checkpoint))
        return cls(predictor, int(checkpoint["gap_ticks"]) / camera_hz, standoff, feed_forward, filtered=filtered)

    def reset(self) -> None:
        """Forget the frames and the target (a new episode)."""
        self.frames: deque[tuple[float, np.ndarray, np.ndarray]] = deque()  # (t, resized frame, own velocity)
        self.goal = self.standoff
        self.last_bearing = 0.0
        self.last_time: float | None = None
        self.reading: FollowerReading | None = None
        self.estimate: TargetEstimate | None = None  # what the law was last given
        if self.filter:
            self.filter.reset()

    @property
    def network_seconds(self) -> float:
        return self.predictor.seconds

    def act(self, frame: np.ndarray, t: float, own_velocity=(0.0, 0.0)) -> tuple[float, float]:
        """(v, w) to send now, for the RGB ``frame`` (any size) taken at ``t`` seconds.

        ``own_velocity``: the [v, w] the robot drove since the previous frame (its odometry, or
        the command it was sent).
        """
        if frame.ndim != 3 or frame.shape[2] != 3:
            raise ValueError(f"expected an RGB frame (H, W, 3), got shape {frame.shape}")
        small = self.predictor.prepare(np.ascontiguousarray(frame, dtype=np.uint8))
        if small is frame:
            small = small.copy()  # a frame already at the input size: keep our own, the caller may reuse it
        own_now = np.asarray(own_velocity, dtype=np.float64)
        if self.filter and self.last_time is not None:
            self.filter.predict(own_now, float(t) - self.last_time)
        self.last_time = float(t)
        self.frames.append((float(t), small, own_now))
        while len(self.frames) > 2 and self.frames[1][0] <= t - self.gap_seconds + 1e-9:
            self.frames.popleft()  # keep the newest frame at least gap seconds old, and all after it
        first_t, first, _ = self.frames[0]
        if t - first_t < self.gap_seconds * GAP_TOLERANCE:
            return 0.0, 0.0  # not yet the frames it was trained on: stand still
        # what the robot drove between the two frames, as in training: the velocities reported
        # with every frame after the first (each one driven since the frame before it)
        own = np.mean([entry[2] for entry in list(self.frames)[1:]], axis=0)
        self.reading = self._read(first, small, own)
        return self._command(self.reading)

    def _read(self, first: np.ndarray, second: np.ndarray, own: np.ndarray) -> FollowerReading:
        outputs = self.predictor.answer_prepared(first, second, own)  # both prepared when they came
        d, b, phi = (outputs[POSE] * np.asarray(POSE_SCALE)).tolist()
        v, w = (outputs[VELOCITY] * np.asarray(VELOCITY_SCALE)).tolist()
        visible = 1.0 / (1.0 + math.exp(-float(outputs[VISIBLE_LOGIT])))
        return FollowerReading(visible, TargetEstimate(d, b, phi, v), w)

    def _command(self, reading: FollowerReading) -> tuple[float, float]:
        if reading.visible < 0.5:
            if self.filter and self.filter.started:
                self.last_bearing = self.filter.estimate().bearing  # where the target should be now
            return 0.0, math.copysign(SEARCH_TURN, self.last_bearing)
        target = reading.target
        if self.filter:  # feedback on the newest reading, feed-forward from the filter's velocity
            self.filter.update(target, reading.turn_rate)
            moving = self.filter.estimate()
            target = TargetEstimate(target.distance, target.bearing, moving.heading, moving.speed)
        self.estimate = target
        self.last_bearing = target.bearing
        if self.goal is None:
            self.goal = target.distance
        v, w = follow(target, self.goal, feed_forward=self.feed_forward)
        return min(max(v, self.v_range[0]), self.v_range[1]), min(max(w, -self.w_max), self.w_max)
