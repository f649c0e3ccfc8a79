"""What a continuous episode keeps, tick by tick, and when its target counts as lost.

The target is lost when it has been out of view for longer than ``lost_seconds``, when the
distance leaves the band around the standoff, or when the robots touch. Nothing is put back.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from deeptrack_cli.envs.world import ServoWorld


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


@dataclass
class WorldEpisode(ServoEpisode):
    """A drawn world's episode: also the distractors' relative poses at every tick and what was hit."""

    distractors: list[np.ndarray] = field(default_factory=list)  # (K, 3) per tick, [forward, left, heading]
    # per tick, the policy's Action.aim at that frame ((forward, left) m; NaN: following nothing;
    # None: not said, and at the last tick, which no answer follows)
    aims: list[tuple[float, float] | None] = field(default_factory=list)
    collided_with: str | None = None  # 'target', 'distractor', 'obstacle', 'wall'


def tracking_reward(distance, bearing, standoff: float, distance_band: float, hfov_deg: float):
    """AD-VAT / D-VAT's active-tracking reward, max(1 - |d - d*| / d_max - |b| / b_max, -1), per tick
    (arrays or one tick): d_max is the distance band, band * d*; b_max half the field of view."""
    d_max, b_max = distance_band * standoff, math.radians(hfov_deg) / 2
    d, b = np.asarray(distance), np.asarray(bearing)
    return np.maximum(1.0 - np.abs(d - standoff) / d_max - np.abs(b) / b_max, -1.0)


def band_room(distance, standoff: float, distance_band: float):
    """m left inside the loss rule's band at ``distance`` (one or an array): band x standoff - |distance - standoff|;
    below 0 the target is lost by distance."""
    return distance_band * standoff - np.abs(np.asarray(distance) - standoff)


def band_margin(episode: ServoEpisode, distance_band: float) -> float:
    """m: the least ``band_room`` over every tick of ``episode`` (the losing one included; NaN with none). A
    success rate says whether an episode was kept; this says by how much, so two followers that keep the same
    episodes can still be told apart."""
    if not episode.distance:
        return float("nan")
    return float(np.min(band_room(episode.distance, episode.standoff, distance_band)))


def loss(episode: ServoEpisode, rules: LossRules, touching: bool, last_seen: float) -> str | None:
    """Why the target counts as lost at the newest tick, or None."""
    if touching:
        return "collision"
    if band_room(episode.distance[-1], rules.standoff, rules.distance_band) < 0:
        return "distance"
    if episode.time[-1] - last_seen > rules.lost_seconds + 1e-9:
        return "out of view"
    return None


def record_tick(episode: ServoEpisode, world: ServoWorld, t: float, rel: np.ndarray, visible: bool,
            target_command: np.ndarray) -> None:
    episode.time.append(t)
    episode.distance.append(math.hypot(rel[0], rel[1]))
    episode.bearing.append(math.atan2(rel[1], rel[0]))
    episode.visible.append(visible)
    episode.target_command.append(np.asarray(target_command))
    follower, target = world.paths()
    episode.follower_path.append(follower)
    episode.target_path.append(target)
