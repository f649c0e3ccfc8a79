"""One continuous episode: observe, judge, act, let both robots move one camera period.

At every camera tick the follower's frame is captured and pushed to the ring buffer, the
target's relative pose is recorded and the loss rules are applied; then the policy answers
and both robots are commanded and run for one period. The target is lost when it has been
out of view for longer than ``lost_seconds``, when the distance leaves the band around the
standoff, or when the robots touch. Nothing is put back.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from deeptrack_cli.track.continuous.frames import Frame, FrameBuffer
from deeptrack_cli.track.continuous.motion import TargetMotion
from deeptrack_cli.track.continuous.policies.base import ServoAction, ServoObservation, ServoPolicy, Truth
from deeptrack_cli.track.continuous.world import ServoWorld

FrameCallback = Callable[[Frame, ServoAction | None, np.ndarray, "ServoEpisode"], None]


@dataclass(frozen=True)
class LossRules:
    standoff: float  # m
    distance_band: float  # lost when |d - standoff| > band * standoff
    lost_seconds: float  # lost when out of view for longer than this


@dataclass
class ServoEpisode:
    """One row per camera tick until the end or the loss; paths in the unrolled world frame."""

    standoff: float
    time: list[float] = field(default_factory=list)
    distance: list[float] = field(default_factory=list)
    bearing: list[float] = field(default_factory=list)  # rad, positive left
    visible: list[bool] = field(default_factory=list)
    target_command: list[np.ndarray] = field(default_factory=list)
    follower_command: list[np.ndarray] = field(default_factory=list)  # answered at the tick (zeros at the end)
    follower_path: list[np.ndarray] = field(default_factory=list)
    target_path: list[np.ndarray] = field(default_factory=list)
    lost_reason: str | None = None  # 'out of view', 'distance', 'collision', or None
    lost_time: float | None = None  # s
    relocations: int = 0

    @property
    def lost_at(self) -> int | None:
        """The tick at which the target was lost (None when kept to the end)."""
        return None if self.lost_reason is None else len(self.time) - 1


def loss(episode: ServoEpisode, rules: LossRules, touching: bool, last_seen: float) -> str | None:
    """Why the target counts as lost at the newest tick, or None."""
    if touching:
        return "collision"
    if abs(episode.distance[-1] - rules.standoff) > rules.distance_band * rules.standoff:
        return "distance"
    if episode.time[-1] - last_seen > rules.lost_seconds + 1e-9:
        return "out of view"
    return None


def run_servo_episode(world: ServoWorld, policy: ServoPolicy, motion: TargetMotion, seconds: float,
                      rules: LossRules, follower_start: np.ndarray, target_start: np.ndarray,
                      on_frame: FrameCallback | None = None) -> ServoEpisode:
    """Run one episode of ``seconds`` (simulated) from the given start poses."""
    world.start(follower_start, target_start)
    buffer = FrameBuffer(policy.frames_back + 1)
    episode = ServoEpisode(standoff=rules.standoff)
    policy.reset()
    own = np.zeros(2)
    ticks = int(round(seconds * world.camera_hz))
    t0, last_seen = world.time, 0.0
    for tick in range(ticks + 1):
        t = world.time - t0
        image, mask = world.capture()
        frame = Frame(t, image)
        buffer.push(frame)
        rel = world.relative()
        target_command = motion.at(t)
        _record(episode, world, t, rel, bool(mask.any()), target_command)
        if mask.any():
            last_seen = t
        episode.lost_reason = loss(episode, rules, world.touching(), last_seen)
        if episode.lost_reason or tick == ticks:
            episode.follower_command.append(np.zeros(2))
            if on_frame:
                on_frame(frame, None, target_command, episode)
            break
        truth = Truth(math.hypot(rel[0], rel[1]), math.atan2(rel[1], rel[0]), float(rel[2]),
                      target_command) if policy.privileged else None
        action = policy.act(ServoObservation(t, buffer, own.copy(), truth))
        own = np.asarray(action.velocity, dtype=np.float64)
        episode.follower_command.append(own)
        if on_frame:
            on_frame(frame, action, target_command, episode)
        world.tick(own, target_command)
    episode.lost_time = episode.time[-1] if episode.lost_reason else None
    episode.relocations = world.relocations
    return episode


def _record(episode: ServoEpisode, world: ServoWorld, t: float, rel: np.ndarray, visible: bool,
            target_command: np.ndarray) -> None:
    episode.time.append(t)
    episode.distance.append(math.hypot(rel[0], rel[1]))
    episode.bearing.append(math.atan2(rel[1], rel[0]))
    episode.visible.append(visible)
    episode.target_command.append(np.asarray(target_command))
    follower, target = world.paths()
    episode.follower_path.append(follower)
    episode.target_path.append(target)
