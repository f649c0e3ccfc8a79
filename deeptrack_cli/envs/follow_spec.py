"""Everything one continuous world needs, resolved and checked once: from `track`'s options or a collection's.

A spec is plain data (it travels to worker processes); ``plan(k)`` draws episode k's start
and target motion from its own stream, so an episode is the same whatever runs it.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from operator import attrgetter
from typing import ClassVar

import numpy as np

from deeptrack_cli.configs.collect import CollectConfig, parse_image_size, with_image_size
from deeptrack_cli.configs.sim import SimConfig
from deeptrack_cli.configs.track import FOLLOWER_V_RANGE, FOLLOWER_W_MAX, TrackConfig
from deeptrack_cli.configs.world import WorldSpec
from deeptrack_cli.envs.limits import FollowerLimits
from deeptrack_cli.envs.motion import load_motion_file
from deeptrack_cli.envs.plans import EpisodeDraw, ServoPlan, TargetSetting, servo_plan
from deeptrack_cli.envs.world import ROOM_REACH, camera_substeps
from deeptrack_cli.envs.worlds import World, build_world
from deeptrack_cli.errors import UserInputError
from deeptrack_cli.formats import CONTINUOUS
from deeptrack_cli.sim.obstacles import check_world_obstacles
from deeptrack_cli.streams import CONTINUOUS_COLLECTION


@dataclass(frozen=True)
class FollowSpec:
    sim: SimConfig
    camera_hz: int
    setting: TargetSetting
    draw: EpisodeDraw
    distance_band: float  # lost when |d - standoff| > band * standoff
    lost_seconds: float  # lost when out of view for longer than this
    limits: FollowerLimits
    step_seconds: float  # s, the dataset's step (how far apart the paper network's frames were)
    scenarios: tuple[str, ...] = ()  # a collection's: episode k's target does scenarios[k % n]
    room_reach: float = ROOM_REACH
    world: WorldSpec = WorldSpec()  # the empty room, or a room drawn per episode with objects

    # what a policy's context reads beside the fields above, as envs/stop_and_go.py's PairSpec gives it
    mode: ClassVar[str] = CONTINUOUS
    camera = property(attrgetter("sim.camera"))
    classes = property(attrgetter("setting.classes"))
    v_range = property(attrgetter("setting.v_range"))
    w_range = property(attrgetter("setting.w_range"))

    def draw_of(self, index: int, seed: int | None = None) -> EpisodeDraw:
        """Episode ``index``'s draw, of the spec's seed; ``seed`` only for a gymnasium ``reset(seed=s)``
        that names another (deeptrack's own runs never do: their seed is the spec's)."""
        draw = self.draw if seed is None else dataclasses.replace(self.draw, seed=seed)
        if self.scenarios:
            draw = dataclasses.replace(draw, scenario=self.scenarios[index % len(self.scenarios)])
        return draw

    def plan(self, index: int) -> ServoPlan:
        return servo_plan(self.draw_of(index), self.sim, self.setting, index)

    def world_of(self, index: int, plan: ServoPlan | None = None, draw: EpisodeDraw | None = None) -> World:
        """Episode ``index``'s world (its ``plan`` and ``draw`` when already made)."""
        draw = draw or self.draw_of(index)
        plan = plan or servo_plan(draw, self.sim, self.setting, index)
        return build_world(self.world, self.sim, draw.seed, index, draw.stream, plan.start_relative,
                           (plan.follower_start, plan.target_start))


def track_spec(config: TrackConfig, collect: CollectConfig) -> FollowSpec:
    """`track --mode continuous`'s world: the scene (with --image-size/--physics-hz), ranges and a scripted file.

    The scene is the one its episodes were recorded in (a continuous dataset's or a follower
    checkpoint's, physics rate included), or the continuous default (track.scene.scene_config).
    """
    sim = collect.world_sim
    if config.image_size:
        sim = with_image_size(sim, *parse_image_size(config.image_size))
    if config.physics_hz:
        sim = dataclasses.replace(sim, physics_hz=config.physics_hz)
    camera_substeps(sim.physics_hz, config.camera_hz)
    v_range = config.v_range or collect.v_range
    w_range = config.w_range or collect.w_range
    if v_range[1] > sim.robot.max_linear_speed:
        raise UserInputError(f"--v-range {v_range} exceeds the robot's top speed {sim.robot.max_linear_speed} m/s")
    scripted = load_motion_file(config.scenario_file, v_range, w_range) if config.scenario == "file" else None
    setting = TargetSetting(tuple(v_range), tuple(w_range), np.asarray(collect.classes), scripted)
    limits = FollowerLimits(config.follower_v_range[0], config.follower_v_range[1], config.follower_w_max)
    check_world_obstacles(sim.arena, config.world)
    return FollowSpec(sim, config.camera_hz, setting, EpisodeDraw.of_track(config), config.distance_band,
                      config.lost_seconds, limits, collect.step_seconds, world=config.world)


def recording_spec(config: CollectConfig) -> FollowSpec:
    """`collect --mode continuous`'s world: its own stream, a scenario per episode, the follower's full limits,
    in the collection's world (a drawn one's rooms from the collection's stream too)."""
    s = config.continuous
    draw = EpisodeDraw(config.seed, s.scenarios[0], s.seconds, s.hold_seconds, s.start_distance,
                       s.start_bearing_deg, s.start_heading_deg, stream=CONTINUOUS_COLLECTION)
    setting = TargetSetting(tuple(config.v_range), tuple(config.w_range), np.asarray(config.classes))
    check_world_obstacles(config.sim.arena, config.world)
    return FollowSpec(config.world_sim, s.camera_hz, setting, draw, s.distance_band, s.lost_seconds,
                      FollowerLimits(*FOLLOWER_V_RANGE, FOLLOWER_W_MAX), 1.0 / s.camera_hz,
                      scenarios=tuple(s.scenarios), world=config.world)
