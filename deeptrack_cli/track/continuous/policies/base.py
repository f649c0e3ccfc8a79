"""What a continuous policy sees and answers, once per camera period.

A policy sees the frames so far (``frames.back(k)``: k periods ago) and the velocity it
commanded last (the odometry a real robot has). ``truth`` — the target's relative pose and
velocity from the simulator — is filled in only for a policy marked ``privileged``: the
experts, which are ceilings, never vision baselines. A new policy is a new file in this
folder with ``@register``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from deeptrack_cli.configs.sim import CameraConfig
from deeptrack_cli.track.continuous.frames import FrameBuffer
from deeptrack_cli.track.registry import Registry


@dataclass(frozen=True)
class FollowerLimits:
    """What the follower may be commanded."""

    v_min: float  # m/s (negative: it may back off)
    v_max: float  # m/s
    w_max: float  # rad/s, either way

    def clip(self, v: float, w: float) -> np.ndarray:
        return np.array([min(max(v, self.v_min), self.v_max), min(max(w, -self.w_max), self.w_max)])


@dataclass(frozen=True)
class ServoContext:
    """Fixed for an episode: camera, rates, the standoff asked for, limits and the class table."""

    camera: CameraConfig
    camera_hz: int
    standoff: float  # m, the distance to keep (a set-point every follower is given)
    limits: FollowerLimits
    classes: np.ndarray  # (K, 2) the dataset's velocity classes
    step_seconds: float  # s, the dataset's step: how far apart its two frames were
    model_path: str | None = None


@dataclass(frozen=True)
class Truth:
    """The simulator's ground truth, for privileged policies only."""

    distance: float  # m, base centre to base centre
    bearing: float  # rad, of the target in the follower's frame, positive to the left
    heading: float  # rad, the target's heading relative to the follower's
    target_velocity: np.ndarray  # (2,) the target's commanded [v, w]


@dataclass(frozen=True)
class ServoObservation:
    time: float  # s since the episode started
    frames: FrameBuffer
    own_velocity: np.ndarray  # (2,) the follower's last commanded [v, w]
    truth: Truth | None = None


@dataclass(frozen=True)
class ServoAction:
    velocity: np.ndarray  # (2,) [v, w] for the follower
    detection: tuple[float, float, float, float] | None = None  # (x, y, w, h) px of what it saw, for video
    note: str = ""  # what it read (a class, an estimate), printed on the video


class ServoPolicy:
    """Base class: ``reset`` at each episode start, ``act`` once per camera period."""

    name = "policy"
    privileged = False  # reads the simulator's ground truth
    frames_back = 0  # the oldest frame (in periods) it asks for
    network_seconds = 0.0

    @classmethod
    def check_setup(cls, model_path: str | None, classes: np.ndarray) -> None:
        """Raise a UserInputError when the run cannot make this policy (before any work is done)."""

    def __init__(self, context: ServoContext):
        self.context = context

    def reset(self) -> None:
        """Forget the previous episode."""

    def act(self, observation: ServoObservation) -> ServoAction:
        raise NotImplementedError


REGISTRY = Registry("continuous policy")
register = REGISTRY.register
