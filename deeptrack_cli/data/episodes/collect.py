"""`deeptrack collect --mode continuous`: episodes in worker processes, resumable, merged into one file.

The same guarantees as the stop-and-go collection: one shard per episode, renamed when complete, so
a killed run keeps its finished episodes and resumes to the file an uninterrupted run makes;
every episode draws from its own streams, so the data does not depend on ``--workers`` or ``--backend``.
"""

from __future__ import annotations

import shutil
from pathlib import Path

from deeptrack_cli.configs.collect import CollectConfig
from deeptrack_cli.data.episodes.layout import EPISODE_ATTRS, EPISODES_GROUP, FORMAT_NAME, FORMAT_VERSION, episode_name
from deeptrack_cli.data.episodes.record import write_episode_shard
from deeptrack_cli.data.shards import finished_positions, merge_shard_files, root_attrs, shard_path
from deeptrack_cli.envs.worlds import World
from deeptrack_cli.follower import Follower
from deeptrack_cli.workers import Backend, in_worker, report, run_in_workers

UNIT = "episode"


def collect_episodes(config: CollectConfig, worlds: list[World], parts: Path, out: Path, on_progress=None,
                     backend: Backend | None = None) -> tuple[int, int]:
    """Record the missing episodes, each in its world of ``worlds``, into ``parts``, merge them into ``out``;
    (recorded, resumed)."""
    if config.continuous.driver_model:  # a bad checkpoint is one line now, not a fault in a worker
        Follower.load(config.continuous.driver_model)
    count = config.continuous.episodes
    done = finished_positions(parts, count, UNIT)
    todo = [k for k in range(count) if k not in done]
    progress = {"done": len(done)}

    def tick(_index: int = 0) -> None:
        progress["done"] += 1
        if on_progress:
            on_progress(min(progress["done"], count), count)  # a retried job reports again

    if on_progress:
        on_progress(len(done), count)
    workers = min(config.resolved_workers, len(todo))
    jobs = [(config, index, worlds[index], parts) for index in todo]
    run_in_workers(_worker, jobs, workers, tick, backend, shared=parts)
    merge_episode_shards(config, parts, out)
    shutil.rmtree(parts)
    return len(todo), len(done)


def _worker(config: CollectConfig, index: int, world: World, parts: Path) -> int:
    if config.continuous.driver_model and in_worker():
        import torch

        torch.set_num_threads(1)  # one core a worker for the learned driver's network
    write_episode_shard(config, index, parts, world)
    report(index)
    return index


def merge_episode_shards(config: CollectConfig, parts: Path, out: Path) -> None:
    """Copy every episode's shard into ``out``, atomically."""
    shards = [(shard_path(parts, k, UNIT), episode_name(k)) for k in range(config.continuous.episodes)]
    attrs = root_attrs(config, config.world_sim.camera, FORMAT_NAME, FORMAT_VERSION,
                       camera_hz=config.continuous.camera_hz)
    merge_shard_files(out, attrs, EPISODES_GROUP, shards, keep=EPISODE_ATTRS, count=("frames", "time"))


