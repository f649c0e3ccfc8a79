"""The field's figures for following among look-alikes and obstacles (EVT-Bench; Zhong et al. 2021).

- **tracking rate**: the share of the episode's planned ticks at which the target's own pixels
  are in view and its distance is inside the band, |d - d*| <= band * d* (ticks after a loss
  count as not tracked).
- **collided with**: what the follower touched ('target', 'distractor', 'obstacle', 'wall'),
  or '' (in a drawn world any contact ends the episode as lost, 'collision').
- **mislead**: the follower ended up following a distractor. At every tick the followed robot
  is found from the truth in one of two ways:
  - a policy that says where it aims (``Action.aim``: the expert, the learned followers, the
    visual servo) follows the robot, target or distractor, nearest the point it aims at, if that
    robot is within AIM_RADIUS_M of it; at a tick it follows nothing (searching) it follows none;
  - for any other policy, each robot is scored by how well it sits where the follower keeps its
    target, fit = |d - d*| / (band * d*) + |b| / (hfov / 2) (0: exactly at the standoff, straight
    ahead), counting only robots in front with fit < 2; the followed robot has the lowest fit.
  An episode is mislead when a distractor, not the target, is the followed robot for longer than
  ``lost_seconds`` without a break; ``mislead_time_s`` is when that run began. The aim is what
  the policy steers for, so a follower going round an obstacle while a distractor happens to
  stand straight ahead is not counted as following that distractor.
"""

from __future__ import annotations

import math

import numpy as np

from deeptrack_cli.envs.episode import ServoEpisode, WorldEpisode

FIELD_METRICS = ("tracking_rate", "mislead")
MAX_FIT = 2.0
AIM_RADIUS_M = 1.0  # a robot farther than this from where the policy aims is not the one it follows


def fit(distance: np.ndarray, bearing: np.ndarray, standoff: float, band: float, hfov_deg: float) -> np.ndarray:
    """How well robots at (distance, bearing) sit where the follower keeps its target (lower is better)."""
    score = np.abs(distance - standoff) / (band * standoff) + np.abs(bearing) / (math.radians(hfov_deg) / 2)
    return np.where(np.abs(bearing) < math.radians(hfov_deg) / 2, score, np.inf)


def followed_distractor(episode: ServoEpisode, band: float, hfov_deg: float) -> np.ndarray:
    """Per tick: True when a distractor, not the target, is the robot the follower is following."""
    if not isinstance(episode, WorldEpisode) or not episode.distractors or episode.distractors[0].size == 0:
        return np.zeros(len(episode.time), dtype=bool)
    others = np.stack(episode.distractors)  # (T, K, 3)
    aims = aims_of(episode)
    if aims is not None:
        return aimed_at_distractor(episode, others, aims)
    target = fit(np.asarray(episode.distance), np.asarray(episode.bearing), episode.standoff, band, hfov_deg)
    d = np.hypot(others[..., 0], others[..., 1])
    b = np.arctan2(others[..., 1], others[..., 0])
    best_other = fit(d, b, episode.standoff, band, hfov_deg).min(axis=1)
    return (best_other < MAX_FIT) & (best_other < target)


def aims_of(episode: WorldEpisode) -> np.ndarray | None:
    """(T, 2) where the policy aimed at each tick (NaN where it followed nothing or said nothing at
    that tick), or None when it never said (a policy without aims: the fit rule applies)."""
    if all(aim is None for aim in episode.aims):
        return None
    aims = np.full((len(episode.time), 2), np.nan)  # ticks past the last answer (an episode stopped early) say nothing
    for k, aim in enumerate(episode.aims[:len(aims)]):
        if aim is not None:
            aims[k] = aim
    return aims


def aimed_at_distractor(episode: WorldEpisode, others: np.ndarray, aims: np.ndarray) -> np.ndarray:
    """Per tick: True when the robot nearest the policy's aim (within AIM_RADIUS_M) is a distractor."""
    d, b = np.asarray(episode.distance), np.asarray(episode.bearing)
    to_target = np.hypot(aims[:, 0] - d * np.cos(b), aims[:, 1] - d * np.sin(b))
    to_others = np.hypot(others[..., 0] - aims[:, None, 0], others[..., 1] - aims[:, None, 1]).min(axis=1)
    with np.errstate(invalid="ignore"):  # NaN aims compare False: no robot is followed there
        return (to_others <= AIM_RADIUS_M) & (to_others < to_target)


def field_metrics(episode: ServoEpisode, band: float, hfov_deg: float, lost_seconds: float, period: float,
                  planned_ticks: int) -> dict:
    d, visible = np.asarray(episode.distance), np.asarray(episode.visible, dtype=bool)
    inside = np.abs(d - episode.standoff) <= band * episode.standoff
    tracked = visible & inside
    if episode.lost_reason:
        tracked[-1] = False  # the losing tick is not tracked
    misled = followed_distractor(episode, band, hfov_deg)
    start = _first_long_run(misled, lost_seconds, period)
    return {
        "tracking_rate": float(tracked.sum() / max(planned_ticks, 1)),
        "mislead": float(start is not None),
        "mislead_time_s": float("nan") if start is None else float(episode.time[start]),
        "collided_with": getattr(episode, "collided_with", None) or
        ("target" if episode.lost_reason == "collision" else ""),
    }


def _first_long_run(flags: np.ndarray, seconds: float, period: float) -> int | None:
    """The first index of a run of True longer than ``seconds`` (ticks ``period`` apart), or None."""
    run = 0
    for k, flag in enumerate(flags):
        run = run + 1 if flag else 0
        if (run - 1) * period > seconds + 1e-9:
            return k - run + 1
    return None
