"""`deeptrack collect`: every position in worker processes, resumable, merged into one file."""

from __future__ import annotations

import json
import os
import shutil
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import h5py

from deeptrack_cli.backends import open_backend
from deeptrack_cli.configs.collect import CONTINUOUS_IMAGE_SIZE, CollectConfig, continuous_collect_config, same_content
from deeptrack_cli.data.dataset import open_pairs
from deeptrack_cli.data.episodes.collect import collect_episodes
from deeptrack_cli.data.episodes.layout import FORMAT_NAME as EPISODES_FORMAT
from deeptrack_cli.data.episodes.reader import open_episodes
from deeptrack_cli.data.layout import (
    FORMAT_NAME,
    FORMAT_VERSION,
    PAIR_LABELS,
    POSITIONS_GROUP,
    TABLE_DATASETS,
    create_pair_datasets,
    position_name,
)
from deeptrack_cli.data.protocol import collect_pairs
from deeptrack_cli.data.robot_labels import write_labels
from deeptrack_cli.data.shards import (
    CONFIG_NAME,
    finished_positions,
    merge_shard_files,
    parts_folder,
    read_parts_config,
    root_attrs,
    shard_path,
)
from deeptrack_cli.envs.follow_spec import recording_spec
from deeptrack_cli.envs.pair_world import pair_world
from deeptrack_cli.envs.worlds import World
from deeptrack_cli.errors import UserInputError
from deeptrack_cli.files import ensure_parent, remove_stale_temporaries, temporary_beside, write_json
from deeptrack_cli.formats import CONTINUOUS, STOP_AND_GO, file_kind_name, mode_name
from deeptrack_cli.paths import check_outputs
from deeptrack_cli.sim.obstacles import check_obstacle_count
from deeptrack_cli.workers import Backend, report, run_in_workers

ProgressCallback = Callable[[int, int], None]  # (pairs done, pairs in all)


@dataclass
class CollectResult:
    path: Path
    pairs_collected: int  # units (pairs, or episodes in continuous mode) by this run; 0: the file was complete
    positions_resumed: int  # finished groups (positions, or episodes) kept from an earlier, interrupted run
    recording: Recording

    def describe(self, config: CollectConfig) -> str:
        """The line `collect` ends with."""
        if self.pairs_collected == 0:
            return f"{self.path} is already complete for this config; nothing to do"
        kept = f" (kept {self.positions_resumed} finished {self.recording.group})" if self.positions_resumed else ""
        return f"wrote {self.path}: {self.recording.amount(config)}{kept}"


@dataclass(frozen=True)
class Recording:
    """What a collection of one mode records, and how: the one place `collect` asks the mode."""

    unit: str  # what the progress counts: 'pairs' or 'episodes'
    group: str  # what a shard holds: 'positions' or 'episodes'
    camera_size: tuple[int, int] | None  # the camera a collection of this mode gets unless its scene is given
    groups: Callable[[CollectConfig], int]
    worlds: Callable[[CollectConfig], list[World]]  # every group's world, in order
    record: Callable[..., tuple[int, int]]  # (config, worlds, parts, out, on_progress, backend) -> (units, kept)
    amount: Callable[[CollectConfig], str]  # what the file holds, in words
    open: Callable[[str | Path], h5py.File]  # its file's reader, which checks the file and names what is wrong
    default_scene: Callable[[], CollectConfig]  # the scene a run of this mode builds when no file gives one


def recording(mode: str) -> Recording:
    """The recording of ``mode`` ('stop-and-go' or 'continuous', an old spelling read as today's)."""
    return RECORDINGS[mode_name(mode)]


def open_dataset(path: str | Path) -> h5py.File:
    """The dataset at ``path`` opened by the reader of the mode it was recorded in."""
    return RECORDINGS[file_kind_name(path)].open(path)


def collect(config: CollectConfig, on_progress: ProgressCallback | None = None) -> CollectResult:
    """Collect the dataset ``config`` describes, continuing an interrupted run of it.

    The output is checked before anything is drawn or written; a collection that fails before it
    finished a single shard leaves no parts folder behind to block the corrected command.
    """
    classes_file = config.classes_file if config.classes_file and Path(config.classes_file).is_file() else None
    check_outputs({"--out": config.out}, {"--classes": classes_file})
    worlds = draw_worlds(config)
    out = Path(config.out)
    ensure_parent(out)
    remove_stale_temporaries(out)  # a run killed while it merged left its half-written file
    if out.exists() and _existing_matches(out, config):
        _remove_finished_parts(out, config)  # a run killed after its merge, before it removed its shards
        kind = recording(config.mode)
        return CollectResult(out, 0, kind.groups(config), kind)
    with open_backend(config.backend, config.ray_address, config.workers) as backend:
        try:
            return _collect(config, worlds, out, backend, on_progress)
        except Exception:
            parts = parts_folder(out)
            if parts.is_dir() and not _holds_finished_work(parts):
                shutil.rmtree(parts, ignore_errors=True)
            raise


def _collect(config: CollectConfig, worlds: list[World], out: Path, backend: Backend,
             on_progress: ProgressCallback | None) -> CollectResult:
    parts = _prepare_parts(parts_folder(out), config)
    kind = recording(config.mode)
    recorded, resumed = kind.record(config, worlds, parts, out, on_progress, backend)
    return CollectResult(out, recorded, resumed, kind)


def collect_pair_positions(config: CollectConfig, worlds: list[World], parts: Path, out: Path,
                           on_progress: ProgressCallback | None, backend: Backend) -> tuple[int, int]:
    """Record the missing positions into ``parts``, merge them into ``out``; (pairs recorded, positions kept)."""
    done = finished_positions(parts, config.positions)
    todo = [p for p in range(config.positions) if p not in done]
    already = len(done) * config.pairs_per_position
    if on_progress:
        on_progress(already, config.pairs)
    _run_positions(config, worlds, parts, todo, already, on_progress, backend)
    merge_shards(config, parts, out)
    shutil.rmtree(parts)
    return len(todo) * config.pairs_per_position, len(done)


def draw_worlds(config: CollectConfig) -> list[World]:
    """Every position's or episode's world, drawn once, before anything is written: too many objects for the
    room, or a room without a start for the pair, is a one-line error now, not in a worker later. The workers
    are handed these, so no room is drawn twice."""
    check_obstacle_count(config.sim.arena, config.world.kind.obstacles)
    kind = recording(config.mode)
    return kind.worlds(config)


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


def _remove_finished_parts(out: Path, config: CollectConfig) -> None:
    """The shards of this collection once its merged file is complete: the file holds all they hold."""
    parts = parts_folder(out)
    if parts.is_dir() and same_content(read_parts_config(parts), config):
        shutil.rmtree(parts, ignore_errors=True)


def _holds_finished_work(parts: Path) -> bool:
    """Whether ``parts`` holds a finished shard (of a position or an episode): work a restart would lose."""
    for path in parts.glob("*.h5"):
        try:
            with h5py.File(path, "r") as handle:
                if handle.attrs.get("complete", False):
                    return True
        except OSError:
            continue
    return False


def _prepare_parts(parts: Path, config: CollectConfig) -> Path:
    stored = read_parts_config(parts)
    if parts.exists() and not same_content(stored, config):
        if not config.overwrite and _holds_finished_work(parts):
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


def _worker(config: CollectConfig, position: int, world: World, parts: Path) -> int:
    write_shard(config, position, parts, on_pair=report, world=world)
    return position


def _run_positions(config: CollectConfig, worlds: list[World], parts: Path, todo: list[int], already: int,
                   on_progress: ProgressCallback | None, backend: Backend) -> None:
    done = already
    workers = min(config.resolved_workers, len(todo))

    def tick(_position: int = 0) -> None:
        nonlocal done
        done += 1
        if on_progress:
            on_progress(min(done, config.pairs), config.pairs)  # a retried job reports its pairs again

    jobs = [(config, position, worlds[position], parts) for position in todo]
    run_in_workers(_worker, jobs, workers, tick, backend, shared=parts)


def merge_shards(config: CollectConfig, parts: Path, out: Path) -> None:
    """Copy every position's shard into ``out``, atomically."""
    shards = [(shard_path(parts, position), position_name(position)) for position in range(config.positions)]
    merge_shard_files(out, root_attrs(config, config.sim.camera, FORMAT_NAME, FORMAT_VERSION,
                                      step_seconds=config.step_seconds),
                      POSITIONS_GROUP, shards, keep=("forward_m", "lateral_m"), count=("pairs", "label"))


def write_shard(config: CollectConfig, position: int, parts: Path, on_pair=None, world: World | None = None) -> Path:
    """Collect one position, in its ``world`` (the collection's, drawn once; drawn here when not given), into its
    shard; returns the shard's final path."""
    forward, lateral = config.placements()[position]
    final = shard_path(parts, position)
    tmp = temporary_beside(final)  # a job's own: a retried job may still run beside its first run
    camera = config.sim.camera
    count = config.pairs_per_position
    with h5py.File(tmp, "w") as handle:
        create_pair_datasets(handle, count, camera.height, camera.width,
                             config.compression, config.compression_level)
        handle.attrs.update({"position": position, "forward_m": forward, "lateral_m": lateral})
        robots: tuple[list, list] = ([], [])  # each frame's label rows, pair after pair
        for i, record in enumerate(collect_pairs(config, position, world)):
            handle["image1"][i] = record.image1
            handle["image2"][i] = record.image2
            for name in TABLE_DATASETS:
                handle[name][i] = getattr(record, name)
            robots[0].append(record.robot_labels1)
            robots[1].append(record.robot_labels2)
            if on_pair is not None:
                on_pair(position)
        for (labels, counts), frames in zip(PAIR_LABELS, robots, strict=True):
            write_labels(handle, labels, counts, frames)
        handle.attrs["complete"] = True
    os.replace(tmp, final)
    return final



def _episode_worlds(config: CollectConfig) -> list[World]:
    """Every episode's world of a continuous collection, from its recording spec (made once)."""
    spec = recording_spec(config)
    return [spec.world_of(k) for k in range(config.continuous.episodes)]


RECORDINGS = {
    STOP_AND_GO: Recording("pairs", "positions", None, lambda config: config.positions,
                           lambda config: [pair_world(config, k, config.seed) for k in range(config.positions)],
                           collect_pair_positions,
                           lambda config: f"{config.pairs} pairs at {config.positions} positions",
                           open_pairs, CollectConfig),
    CONTINUOUS: Recording("episodes", "episodes", CONTINUOUS_IMAGE_SIZE, lambda config: config.continuous.episodes,
                          _episode_worlds, collect_episodes,
                          lambda config: f"{config.continuous.episodes} episodes",
                          open_episodes, continuous_collect_config),
}
