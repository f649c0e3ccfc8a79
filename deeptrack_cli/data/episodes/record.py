"""One recorded episode: the perturbed expert follows in the continuous environment, every frame kept.

The driver is a policy run by ``envs.rollout``; the recorder is its step hook, which keeps
each frame as it is rendered to the follower, and the truth the environment recorded (in a
drawn world with distractors, their relative poses too).
"""

from __future__ import annotations

import os
from pathlib import Path

import h5py
import numpy as np

from deeptrack_cli.configs.collect import CollectConfig
from deeptrack_cli.data.episodes.layout import (
    DISTRACTORS,
    FRAMES,
    FREE_RANGE_TRUTH,
    ROBOT_COUNTS,
    ROBOT_LABELS,
    append_row,
    create_episode_datasets,
)
from deeptrack_cli.data.robot_labels import label_row, write_labels
from deeptrack_cli.data.shards import shard_path
from deeptrack_cli.envs.follow import FollowEnv
from deeptrack_cli.envs.follow_spec import recording_spec
from deeptrack_cli.envs.rollout import rollout
from deeptrack_cli.envs.worlds import World
from deeptrack_cli.files import temporary_beside
from deeptrack_cli.policies.base import PolicyContext, policy_context
from deeptrack_cli.policies.drivers import LearnedDriver, PerturbedExpert
from deeptrack_cli.sim.pose import relative
from deeptrack_cli.sim.silhouette import Silhouettes, share_of
from deeptrack_cli.streams import CONTINUOUS_COLLECTION, DRIVER, stream


def make_driver(config: CollectConfig, index: int, context: PolicyContext):
    """The perturbed expert, or with ``driver_model`` the learned follower on all but a share of episodes."""
    settings = config.continuous
    rng = stream(config.seed, index, CONTINUOUS_COLLECTION, DRIVER)
    if settings.driver_model and rng.random() >= settings.expert_share:
        return LearnedDriver(context, settings.driver_model)
    return PerturbedExpert(context, settings, rng)


def write_episode_shard(config: CollectConfig, index: int, parts: Path, world: World | None = None,
                        on_frame=None) -> Path:
    """Record episode ``index`` into its shard (a fresh scene: it depends on nothing else), in its ``world``
    (the collection's, drawn once; drawn here when not given)."""
    spec = recording_spec(config)
    plan = spec.plan(index)
    driver = make_driver(config, index, policy_context(spec, standoff=plan.standoff))
    final = shard_path(parts, index, "episode")
    tmp = temporary_beside(final)  # a job's own: a retried job may still run beside its first run
    camera = spec.sim.camera
    with h5py.File(tmp, "w") as handle:
        create_episode_datasets(handle, camera.height, camera.width, config.compression, config.compression_level)

        scans: list[np.ndarray] = []
        labels: list[list[tuple]] = []
        silhouettes = Silhouettes(spec.sim)

        def keep(world: FollowEnv, _action) -> None:
            append_row(handle[FRAMES], world.image)
            floor = world.perception.free_floor  # the frame's true scan, as the environment perceived it
            if floor is not None:
                scans.append(floor.ranges)
            labels.append([label_row(robot, share_of(world.world.scene, world.ids, robot, silhouettes))
                           for robot in world.perception.robots])
            if on_frame is not None:
                on_frame(index)

        env = FollowEnv(spec)
        try:
            world = world or spec.world_of(index)
            episode = rollout(env, driver, episode=index, on_step=keep, options={"world": world})
        finally:
            env.close()
            silhouettes.close()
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
        others = getattr(episode, "distractors", [])
        if others and len(others[0]):  # a drawn world's other robots, for training that tells them apart
            handle.create_dataset(DISTRACTORS, data=np.asarray(others, dtype=np.float32))
        if scans:  # a drawn world's true free range of every frame, the labels of the free-range head
            handle.create_dataset(FREE_RANGE_TRUTH, data=np.asarray(scans, dtype=np.float32))
        write_labels(handle, ROBOT_LABELS, ROBOT_COUNTS, labels)
        handle.attrs.update({"episode": index, "scenario": spec.draw_of(index).scenario, "standoff_m": plan.standoff,
                             "end_reason": episode.lost_reason or "end", "driver": driver.name,
                             "delay_ticks": getattr(driver, "delay_ticks", 0),
                             "complete": True})
    os.replace(tmp, final)
    return final
