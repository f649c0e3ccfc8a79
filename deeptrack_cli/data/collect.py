"""`deeptrack collect`: every position in worker processes, resumable, merged into one file."""

from __future__ import annotations

import json
import shutil
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import h5py
import numpy as np

from deeptrack_cli import __version__
from deeptrack_cli.backends import open_backend
from deeptrack_cli.configs.collect import CollectConfig, same_content
from deeptrack_cli.configs.sim import CameraConfig
from deeptrack_cli.data.episodes.layout import FORMAT_NAME as EPISODES_FORMAT
from deeptrack_cli.data.layout import FORMAT_NAME, FORMAT_VERSION, POSITIONS_GROUP, position_name
from deeptrack_cli.data.shards import (
    CONFIG_NAME,
    finished_positions,
    parts_folder,
    read_parts_config,
    shard_path,
    write_shard,
)
from deeptrack_cli.errors import UserInputError
from deeptrack_cli.files import atomic_hdf5, ensure_parent, write_json
from deeptrack_cli.provenance import provenance
from deeptrack_cli.workers import Backend, report, run_in_workers

ProgressCallback = Callable[[int, int], None]  # (pairs done, pairs in all)


@dataclass
class CollectResult:
    path: Path
    pairs_collected: int  # by this run (episodes in continuous mode); 0 when the file was already complete
    positions_resumed: int  # finished positions (episodes) kept from an earlier, interrupted run


def collect(config: CollectConfig, on_progress: ProgressCallback | None = None) -> CollectResult:
    """Collect the dataset ``config`` describes, continuing an interrupted run of it."""
    out = Path(config.out)
    ensure_parent(out)
    if out.exists() and _existing_matches(out, config):
        return CollectResult(out, 0, config.continuous.episodes if config.mode == "continuous" else config.positions)
    with open_backend(config.backend, config.ray_address, config.workers) as backend:
        return _collect(config, out, backend, on_progress)


def _collect(config: CollectConfig, out: Path, backend: Backend, on_progress: ProgressCallback | None
             ) -> CollectResult:
    parts = _prepare_parts(parts_folder(out), config)
    if config.mode == "continuous":
        from deeptrack_cli.data.episodes.collect import collect_episodes  # the continuous world, on demand

        recorded, resumed = collect_episodes(config, parts, out, on_progress, backend)
        return CollectResult(out, recorded, resumed)
    done = finished_positions(parts, config.positions)
    todo = [p for p in range(config.positions) if p not in done]
    total = config.pairs
    already = len(done) * config.pairs_per_position
    if on_progress:
        on_progress(already, total)
    _run_positions(config, parts, todo, already, on_progress, backend)
    merge_shards(config, parts, out)
    shutil.rmtree(parts)
    return CollectResult(out, len(todo) * config.pairs_per_position, len(done))


def _existing_matches(out: Path, config: CollectConfig) -> bool:
    """True when ``out`` already holds this collection; raise when it holds another one."""
    try:
        with h5py.File(out, "r") as handle:
            known = handle.attrs.get("format") in (FORMAT_NAME, EPISODES_FORMAT)
            stored = json.loads(handle.attrs["config"]) if known else None
    except (OSError, KeyError, ValueError):
        stored = None
    if same_content(stored, config):
        return True
    if config.overwrite:
        return False
    what = "a collection with another config" if stored is not None else "not a deeptrack dataset"
    raise UserInputError(f"{out} exists and is {what}; pass --overwrite to replace it or choose another --out")


def _prepare_parts(parts: Path, config: CollectConfig) -> Path:
    stored = read_parts_config(parts)
    if parts.exists() and not same_content(stored, config):
        if not config.overwrite:
            raise UserInputError(
                f"{parts} holds an unfinished collection with another config; "
                "run that command again to finish it, or pass --overwrite to start over"
            )
        shutil.rmtree(parts)
    parts.mkdir(exist_ok=True)
    for leftover in parts.glob("*.tmp"):
        leftover.unlink()
    write_json(parts / CONFIG_NAME, config.to_dict())
    return parts


def _worker(config: CollectConfig, position: int, parts: Path) -> int:
    write_shard(config, position, parts, on_pair=report)
    return position


def _run_positions(config: CollectConfig, parts: Path, todo: list[int], already: int,
                   on_progress: ProgressCallback | None, backend: Backend) -> None:
    done = already
    workers = min(config.resolved_workers, len(todo))

    def tick(_position: int = 0) -> None:
        nonlocal done
        done += 1
        if on_progress:
            on_progress(min(done, config.pairs), config.pairs)  # a retried job reports its pairs again

    run_in_workers(_worker, [(config, position, parts) for position in todo], workers, tick, backend, shared=parts)


def merge_shards(config: CollectConfig, parts: Path, out: Path) -> None:
    """Copy every position's shard into ``out``, atomically."""
    shards = [(shard_path(parts, position), position_name(position)) for position in range(config.positions)]
    merge_shard_files(out, root_attrs(config, config.sim.camera, FORMAT_NAME, FORMAT_VERSION,
                                      step_seconds=config.step_seconds),
                      POSITIONS_GROUP, shards, keep=("forward_m", "lateral_m"), count=("pairs", "label"))


def merge_shard_files(out: Path, attrs: dict, group_name: str, shards: list[tuple[Path, str]],
                      keep: tuple[str, ...], count: tuple[str, str]) -> None:
    """Every shard's datasets (compressed chunks as they are) as one group each of ``out``, atomically.

    ``keep``: the shard attributes each group takes over; ``count``: (attribute, dataset) the
    group records its length in.
    """
    with atomic_hdf5(out) as tmp, h5py.File(tmp, "w") as dst:
        dst.attrs.update(attrs)
        group = dst.create_group(group_name)
        for path, name in shards:
            with h5py.File(path, "r") as src:
                target = group.create_group(name)
                for dataset in src:
                    src.copy(src[dataset], target, name=dataset)
                for key in keep:
                    target.attrs[key] = src.attrs[key]
                target.attrs[count[0]] = src[count[1]].shape[0]


def camera_attrs(camera: CameraConfig) -> dict:
    """The camera's intrinsics, mount and image size, as every dataset file stores them."""
    return {
        "camera_intrinsics": np.asarray(camera.intrinsics(), dtype=np.float64),
        "camera_pose": json.dumps({
            "frame": "follower base, REP-103 (x forward, y left, z up)",
            "xyz_m": [camera.mount_x, 0.0, camera.mount_z], "rpy_rad": [0.0, 0.0, 0.0],
            "hfov_deg": camera.hfov_deg, "vfov_deg": camera.vfov_deg,
            "clip_m": [camera.near, camera.far],
        }),
        "image_size": np.array([camera.width, camera.height]),
    }


def root_attrs(config: CollectConfig, camera: CameraConfig, format_name: str, format_version: int,
               **extra) -> dict:
    """What the root of every dataset file says: format, config, seed, classes, camera, provenance."""
    return {
        "format": format_name,
        "format_version": format_version,
        "config": json.dumps(config.to_dict()),
        "seed": config.seed,
        "classes": np.asarray(config.classes, dtype=np.float64),
        **camera_attrs(camera),
        **extra,
        "package_version": __version__,
        "provenance": json.dumps(provenance()),
    }
