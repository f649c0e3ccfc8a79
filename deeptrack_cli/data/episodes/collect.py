"""`deeptrack collect --mode continuous`: episodes in worker processes, resumable, merged into one file.

The same guarantees as the pair collection: one shard per episode, renamed when complete, so
a killed run keeps its finished episodes and resumes to the file an uninterrupted run makes;
every episode draws from its own streams, so the data does not depend on ``--workers``.
"""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path

import h5py
import numpy as np

from deeptrack_cli import __version__
from deeptrack_cli.configs.collect import CollectConfig
from deeptrack_cli.data.collect import camera_attrs
from deeptrack_cli.data.episodes.layout import EPISODE_ATTRS, EPISODES_GROUP, FORMAT_NAME, FORMAT_VERSION, episode_name
from deeptrack_cli.data.episodes.record import episode_sim, write_episode_shard
from deeptrack_cli.data.shards import finished_positions, shard_path
from deeptrack_cli.provenance import provenance
from deeptrack_cli.workers import report, run_in_workers

UNIT = "episode"


def collect_episodes(config: CollectConfig, parts: Path, out: Path, on_progress=None) -> tuple[int, int]:
    """Record the missing episodes into ``parts``, merge them into ``out``; (recorded, resumed)."""
    count = config.continuous.episodes
    done = finished_positions(parts, count, UNIT)
    todo = [k for k in range(count) if k not in done]
    progress = {"done": len(done)}

    def tick(_index: int = 0) -> None:
        progress["done"] += 1
        if on_progress:
            on_progress(progress["done"], count)

    if on_progress:
        on_progress(len(done), count)
    workers = min(config.resolved_workers, len(todo))
    if workers <= 1:
        for index in todo:
            write_episode_shard(config, index, parts)
            tick()
    else:
        run_in_workers(_worker, [(config, index, parts) for index in todo], workers, tick)
    merge_episode_shards(config, parts, out)
    shutil.rmtree(parts)
    return len(todo), len(done)


def _worker(config: CollectConfig, index: int, parts: Path) -> int:
    if config.continuous.driver_model:
        import torch

        torch.set_num_threads(1)  # one core a worker for the learned driver's network
    write_episode_shard(config, index, parts)
    report(index)
    return index


def merge_episode_shards(config: CollectConfig, parts: Path, out: Path) -> None:
    """Copy every episode's datasets (compressed chunks as they are) into ``out``, atomically."""
    tmp = out.with_name(out.name + ".tmp")
    with h5py.File(tmp, "w") as dst:
        write_episode_root_attrs(dst, config)
        group = dst.create_group(EPISODES_GROUP)
        for index in range(config.continuous.episodes):
            with h5py.File(shard_path(parts, index, UNIT), "r") as src:
                target = group.create_group(episode_name(index))
                for name in src:
                    src.copy(src[name], target, name=name)
                for key in EPISODE_ATTRS:
                    target.attrs[key] = src.attrs[key]
                target.attrs["frames"] = src["time"].shape[0]
    with open(tmp, "rb+") as handle:
        os.fsync(handle.fileno())
    os.replace(tmp, out)


def write_episode_root_attrs(handle: h5py.File, config: CollectConfig) -> None:
    camera = episode_sim(config).camera
    handle.attrs.update({
        "format": FORMAT_NAME,
        "format_version": FORMAT_VERSION,
        "config": json.dumps(config.to_dict()),
        "seed": config.seed,
        "classes": np.asarray(config.classes, dtype=np.float64),
        **camera_attrs(camera),
        "camera_hz": config.continuous.camera_hz,
        "package_version": __version__,
        "provenance": json.dumps(provenance()),
    })


