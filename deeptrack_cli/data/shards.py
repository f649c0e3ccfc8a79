"""One HDF5 shard per position, written under a temporary name and renamed when complete.

An HDF5 file whose writer dies without a flush may not open at all, so a collection never
writes its final file in place: a shard either exists whole under its final name or not at
all, and a killed run keeps every finished position.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import h5py

from deeptrack_cli.configs.collect import CollectConfig
from deeptrack_cli.data.layout import TABLE_DATASETS, create_pair_datasets
from deeptrack_cli.data.protocol import collect_pairs
from deeptrack_cli.files import temporary_beside

PARTS_SUFFIX = ".parts"
CONFIG_NAME = "config.json"


def parts_folder(out: str | Path) -> Path:
    return Path(str(out) + PARTS_SUFFIX)


def shard_path(parts: Path, index: int, unit: str = "position") -> Path:
    """The shard of position ``index`` (pair collection) or of episode ``index`` (unit 'episode')."""
    return parts / (f"position_{index:02d}.h5" if unit == "position" else f"{unit}_{index:04d}.h5")


def read_parts_config(parts: Path) -> dict | None:
    path = parts / CONFIG_NAME
    if not path.is_file():
        return None
    try:
        return json.loads(path.read_text())
    except ValueError:
        return None


def finished_positions(parts: Path, count: int, unit: str = "position") -> set[int]:
    """Positions (or episodes) whose shard is complete (it exists under its final name and opens)."""
    done = set()
    for position in range(count):
        path = shard_path(parts, position, unit)
        if path.is_file():
            try:
                with h5py.File(path, "r") as handle:
                    if handle.attrs.get("complete", False):
                        done.add(position)
            except OSError:
                path.unlink()
    return done


def write_shard(config: CollectConfig, position: int, parts: Path, on_pair=None) -> Path:
    """Collect one position into its shard; returns the shard's final path."""
    forward, lateral = config.placements()[position]
    final = shard_path(parts, position)
    tmp = temporary_beside(final)  # a job's own: a retried job may still run beside its first run
    camera = config.sim.camera
    count = config.pairs_per_position
    with h5py.File(tmp, "w") as handle:
        create_pair_datasets(handle, count, camera.height, camera.width,
                             config.compression, config.compression_level)
        handle.attrs.update({"position": position, "forward_m": forward, "lateral_m": lateral})
        for i, record in enumerate(collect_pairs(config, position)):
            handle["image1"][i] = record.image1
            handle["image2"][i] = record.image2
            for name in TABLE_DATASETS:
                handle[name][i] = getattr(record, name)
            if on_pair is not None:
                on_pair(position)
        handle.attrs["complete"] = True
    os.replace(tmp, final)
    return final
