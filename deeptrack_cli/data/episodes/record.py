"""One recorded episode: the perturbed expert follows in the continuous world, every frame kept."""

from __future__ import annotations

import os
from pathlib import Path

import h5py
import numpy as np

from deeptrack_cli.configs.collect import CollectConfig
from deeptrack_cli.configs.track import FOLLOWER_V_RANGE, FOLLOWER_W_MAX
from deeptrack_cli.data.episodes.driver import LearnedDriver, PerturbedExpert
from deeptrack_cli.data.episodes.layout import FRAMES, append_row, create_episode_datasets
from deeptrack_cli.data.shards import shard_path
from deeptrack_cli.sim.pose import relative
from deeptrack_cli.sim.scene import Scene
from deeptrack_cli.track.continuous.episodes import EpisodeDraw, TargetSetting, relocation_rng, servo_plan
from deeptrack_cli.track.continuous.loop import LossRules, run_servo_episode
from deeptrack_cli.track.continuous.policies.base import FollowerLimits, ServoContext
from deeptrack_cli.track.continuous.world import ServoWorld

COLLECT_STREAM = (100,)  # recorded episodes never coincide with `track`'s (seed, episode) streams
DRIVER_STREAM = 2
ROOM_REACH = 0.3


def episode_draw(config: CollectConfig, index: int) -> EpisodeDraw:
    s = config.continuous
    return EpisodeDraw(config.seed, s.scenarios[index % len(s.scenarios)], s.seconds, s.hold_seconds,
                       s.start_distance, s.start_bearing_deg, s.start_heading_deg, stream=COLLECT_STREAM)


def make_driver(config: CollectConfig, index: int, context: ServoContext):
    """The perturbed expert, or with ``driver_model`` the learned follower on all but a share of episodes."""
    settings = config.continuous
    rng = np.random.default_rng([config.seed, index, *COLLECT_STREAM, DRIVER_STREAM])
    if settings.driver_model and rng.random() >= settings.expert_share:
        return LearnedDriver(context, settings.driver_model)
    return PerturbedExpert(context, settings, rng)


def write_episode_shard(config: CollectConfig, index: int, parts: Path, on_frame=None) -> Path:
    """Record episode ``index`` into its shard (a fresh scene: it depends on nothing else)."""
    settings, sim = config.continuous, config.world_sim
    draw = episode_draw(config, index)
    setting = TargetSetting(tuple(config.v_range), tuple(config.w_range), np.asarray(config.classes))
    plan = servo_plan(draw, sim, setting, index)
    context = ServoContext(camera=sim.camera, camera_hz=settings.camera_hz, standoff=plan.standoff,
                           limits=FollowerLimits(*FOLLOWER_V_RANGE, FOLLOWER_W_MAX),
                           classes=np.asarray(config.classes), step_seconds=1.0 / settings.camera_hz)
    driver = make_driver(config, index, context)
    final = shard_path(parts, index, "episode")
    tmp = final.with_name(final.name + ".tmp")
    camera = sim.camera
    with h5py.File(tmp, "w") as handle:
        create_episode_datasets(handle, camera.height, camera.width, config.compression, config.compression_level)

        def keep(frame, _action, _command, _episode) -> None:
            append_row(handle[FRAMES], frame.image)
            if on_frame is not None:
                on_frame(index)

        with Scene(sim) as scene:
            world = ServoWorld(scene, settings.camera_hz, relocation_rng(draw, index), ROOM_REACH)
            rules = LossRules(plan.standoff, settings.distance_band, settings.lost_seconds)
            episode = run_servo_episode(world, driver, plan.motion, settings.seconds, rules, plan.follower_start,
                                        plan.target_start, on_frame=keep)
        follower, target = np.asarray(episode.follower_path), np.asarray(episode.target_path)
        columns = {
            "time": np.asarray(episode.time),
            "target_relative": np.array([relative(f, t) for f, t in zip(follower, target, strict=True)]),
            "target_velocity": np.asarray(episode.target_command), "follower_command": np.asarray(
                episode.follower_command), "follower_pose": follower, "target_pose": target,
            "visible": np.asarray(episode.visible),
        }
        for name, values in columns.items():
            handle[name].resize(len(values), axis=0)
            handle[name][...] = values
        handle.attrs.update({"episode": index, "scenario": draw.scenario, "standoff_m": plan.standoff,
                             "end_reason": episode.lost_reason or "end", "driver": driver.name,
                             "delay_ticks": getattr(driver, "delay_ticks", 0),
                             "complete": True})
    os.replace(tmp, final)
    return final
