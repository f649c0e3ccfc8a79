"""One HDF5 shard per position (or episode), written under a temporary name and renamed when complete.

An HDF5 file whose writer dies without a flush may not open at all, so a collection never
writes its final file in place: a shard either exists whole under its final name or not at
all, and a killed run keeps every finished position. The pair and the continuous collection
both keep their shards here and merge them into one file with the same root attributes.
"""

from __future__ import annotations

import json
from pathlib import Path

import h5py
import numpy as np

from deeptrack_cli.configs.collect import CollectConfig
from deeptrack_cli.configs.sim import CameraConfig
from deeptrack_cli.files import atomic_hdf5
from deeptrack_cli.provenance import provenance
from deeptrack_cli.version import __version__

PARTS_SUFFIX = ".parts"
CONFIG_NAME = "config.json"


def parts_folder(out: str | Path) -> Path:
    return Path(str(out) + PARTS_SUFFIX)


def shard_path(parts: Path, index: int, unit: str = "position") -> Path:
    """The shard of position ``index`` (stop-and-go collection) or of episode ``index`` (unit 'episode')."""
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
