"""What the learned follower keeps between calls: the last reading, and the whole state ``act`` changes.

``Follower.act`` takes a copy of its state before a call and puts it back when the call is
refused, so a bad frame, time or velocity leaves the follower exactly as it was.
"""

from __future__ import annotations

import dataclasses
from collections import deque
from dataclasses import dataclass
from typing import Any

import numpy as np

from deeptrack_cli.control.association import Association
from deeptrack_cli.control.law import TargetEstimate


@dataclass(frozen=True)
class FollowerReading:
    """What the network read from the last pair."""

    visible: float  # probability that the target is in the newest frame
    target: TargetEstimate  # its distance, bearing, relative heading and speed
    turn_rate: float  # its w, rad/s


@dataclass
class FollowerState:
    """Everything ``act`` changes, kept so a refused call can put it back."""

    frames: deque
    goal: float | None
    last_bearing: float
    last_time: float | None
    reading: FollowerReading | None
    estimate: TargetEstimate | None
    last_association: Association | None
    last_accepted: float | None
    filter: tuple | None  # the filter's pose, state and covariance
    network_seconds: float
    seen: tuple | None = None  # the kept free-range hits and their times (envs/avoidance.py)
    network_reading: Any = None  # the perceiver's last reading (pair_perception.py)

    @classmethod
    def of(cls, follower: Any) -> FollowerState:
        """The state of ``follower`` (a ``deeptrack_cli.Follower``), copied."""
        f = follower.filter
        kept = None if f is None else (f.pose.copy(), None if f.state is None else f.state.copy(), f.covariance.copy())
        seen = follower.surroundings
        return cls(deque(follower.perceiver.frames), follower.goal, follower.last_bearing, follower.last_time,
                   follower.reading, follower.estimate, follower.last_association, follower.last_accepted, kept,
                   follower.predictor.seconds, None if seen is None else (seen.points.copy(), seen.times.copy()),
                   follower.perceiver.reading)

    def restore(self, follower: Any) -> None:
        follower.perceiver.frames, follower.perceiver.reading = deque(self.frames), self.network_reading
        follower.goal, follower.last_bearing, follower.last_time = self.goal, self.last_bearing, self.last_time
        follower.reading, follower.estimate = self.reading, self.estimate
        follower.last_association, follower.last_accepted = self.last_association, self.last_accepted
        follower.predictor.seconds = self.network_seconds
        if self.seen is not None:
            follower.surroundings.points, follower.surroundings.times = (a.copy() for a in self.seen)
        if self.filter is not None:
            follower.filter.pose, follower.filter.state, follower.filter.covariance = (
                None if a is None else a.copy() for a in self.filter)

    def finite(self) -> bool:
        """No NaN or infinity in any number kept (the next answers would all be NaN)."""
        numbers_kept = [self.goal, self.last_bearing, self.last_time, self.last_accepted, *(self.filter or ()),
                        *(self.seen or ())]
        if self.reading is not None:
            numbers_kept += [self.reading.visible, self.reading.turn_rate, *dataclasses.astuple(self.reading.target)]
        if self.estimate is not None:
            numbers_kept += list(dataclasses.astuple(self.estimate))
        return all(value is None or bool(np.isfinite(value).all()) for value in numbers_kept)

    def same_as(self, other: FollowerState) -> bool:
        """Equal in every number and frame (for tests of refused calls)."""
        def same(a, b) -> bool:
            if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
                return a is not None and b is not None and np.array_equal(a, b)
            if isinstance(a, tuple | list) and isinstance(b, tuple | list):
                return len(a) == len(b) and all(same(x, y) for x, y in zip(a, b, strict=True))
            return a == b
        return (same(list(self.frames), list(other.frames)) and same(self.filter, other.filter)
                and same(self.seen, other.seen)
                and (self.goal, self.last_bearing, self.last_time, self.last_accepted)
                == (other.goal, other.last_bearing, other.last_time, other.last_accepted)
                and self.reading == other.reading and self.estimate == other.estimate)
