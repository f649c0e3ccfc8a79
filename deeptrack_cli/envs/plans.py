"""What starts a continuous episode: the same for every policy.

Every episode is drawn from its own stream ``(seed, episode, use, PLAN)`` (deeptrack_cli/streams.py):
the start placement, the standoff and the target's motion do not depend on the policy, the worker
count or the order episodes run in.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from deeptrack_cli.configs.sim import SimConfig
from deeptrack_cli.configs.track import TrackConfig
from deeptrack_cli.envs.motion import (
    SCRIPTED,
    TargetMotion,
    class_draw,
    random_motion,
    scripted_motion,
    uniform_draw,
)
from deeptrack_cli.sim.world import find_room, place_relative
from deeptrack_cli.streams import BENCHMARK, PLAN, RELOCATION, Stream, stream

START_ROOM = 2.0  # m, room either robot has to drive before the first relocation


@dataclass(frozen=True)
class TargetSetting:
    """The scene-side inputs of a plan: velocity ranges, class table, a scripted file's motion."""

    v_range: tuple[float, float]
    w_range: tuple[float, float]
    classes: np.ndarray
    scripted: TargetMotion | None = None  # --scenario file


@dataclass(frozen=True)
class ServoPlan:
    index: int
    follower_start: np.ndarray
    target_start: np.ndarray
    start_relative: np.ndarray  # [forward, left, heading] of the target from the follower
    standoff: float
    motion: TargetMotion


@dataclass(frozen=True)
class EpisodeDraw:
    """What an episode's start and target motion are drawn from.

    ``stream`` keeps apart the episodes of different uses: `track` draws episode k of seed s
    from the stream (s, k) (``BENCHMARK``), a continuous collection from (s, k, 100)
    (``CONTINUOUS_COLLECTION``), so no recorded training episode is ever one that `track`
    reports, whatever the seeds.
    """

    seed: int
    scenario: str
    seconds: float
    hold_seconds: tuple[float, float]
    start_distance: tuple[float, float]
    start_bearing_deg: float
    start_heading_deg: float
    standoff: float | None = None  # None: the start distance
    stream: Stream = BENCHMARK

    @classmethod
    def of_track(cls, config: TrackConfig) -> EpisodeDraw:
        return cls(config.seed, config.scenario, config.seconds, config.hold_seconds, config.start_distance,
                   config.start_bearing_deg, config.start_heading_deg, config.standoff)


def servo_plan(draw: EpisodeDraw, sim: SimConfig, setting: TargetSetting, index: int) -> ServoPlan:
    rng = stream(draw.seed, index, draw.stream, PLAN)
    distance = float(rng.uniform(*draw.start_distance))
    bearing = math.radians(rng.uniform(-draw.start_bearing_deg, draw.start_bearing_deg))
    heading = math.radians(rng.uniform(-draw.start_heading_deg, draw.start_heading_deg))
    rel = np.array([distance * math.cos(bearing), distance * math.sin(bearing), heading])
    follower = find_room(rng, sim.arena, sim.robot, rel, START_ROOM, START_ROOM)
    return ServoPlan(index, follower, place_relative(follower, rel), rel,
                     draw.standoff or distance, target_motion(draw, setting, rng))


def target_motion(draw: EpisodeDraw, setting: TargetSetting, rng: np.random.Generator) -> TargetMotion:
    if draw.scenario == "uniform":
        return random_motion(rng, draw.seconds, draw.hold_seconds, uniform_draw(setting.v_range, setting.w_range))
    if draw.scenario == "classes":
        return random_motion(rng, draw.seconds, draw.hold_seconds, class_draw(setting.classes))
    if draw.scenario in SCRIPTED:
        return scripted_motion(draw.scenario, draw.seconds, setting.v_range, setting.w_range)
    return setting.scripted


def relocation_rng(draw: EpisodeDraw, index: int) -> np.random.Generator:
    """The episode's stream for relocations (apart from the plan's, so a plan never shifts)."""
    return stream(draw.seed, index, draw.stream, RELOCATION)
