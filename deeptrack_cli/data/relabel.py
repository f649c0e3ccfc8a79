"""`deeptrack relabel`: a stop-and-go dataset's labels recomputed from its stored velocities for another class table.

Only the labels, the class table and the stored collect config change; images, velocities and
poses are copied as they are (compressed chunks untouched). A uniformly sampled collection
draws its velocities whatever the table, so the result is the file `deeptrack collect` makes
with the new table (labels of a velocity within float32 rounding of a class border aside).
"""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import h5py
import numpy as np

from deeptrack_cli.configs.collect import collect_config_from_dict
from deeptrack_cli.configs.relabel import RelabelConfig
from deeptrack_cli.data.dataset import open_pairs, root_config
from deeptrack_cli.data.layout import POSITIONS_GROUP, dataset_fingerprint
from deeptrack_cli.domain.classes import load_class_file, nearest_class, shipped_tables, validate_table
from deeptrack_cli.errors import UserInputError
from deeptrack_cli.files import atomic_hdf5
from deeptrack_cli.formats import STOP_AND_GO, require_mode
from deeptrack_cli.paths import check_outputs
from deeptrack_cli.provenance import provenance

ProgressCallback = Callable[[int, int], None]  # (positions done, positions in all)
RELABEL_ATTR = "relabelled_from"  # root attribute: the source file, its fingerprint and class table


@dataclass
class RelabelResult:
    path: Path
    pairs: int
    histogram: np.ndarray  # (K,) pairs per class of the new table
    fingerprint: str  # of the relabelled file


def relabel(config: RelabelConfig, on_progress: ProgressCallback | None = None) -> RelabelResult:
    """Write ``config.out``: ``config.data`` with every label recomputed for ``config.classes``.

    Everything is checked before the first byte is written, and the file appears whole or not at all.
    """
    if not config.classes:
        raise UserInputError(f"--classes is missing; pass a shipped table ({', '.join(shipped_tables())}) "
                             "or a class file")
    if not config.out:
        raise UserInputError("--out is missing; pass the file to write, e.g. --out data/deeptrack-grid16.h5")
    data, out = Path(config.data), Path(config.out)
    classes = config.classes if Path(config.classes).is_file() else None
    check_outputs({"--out": out}, {"the dataset being relabelled": data,
                                   "--classes": classes}, config.overwrite)
    table = load_class_file(config.classes)
    _check_source(data)
    with open_pairs(data) as src:
        stored = root_config(src)
        new_config = _relabelled_config(stored, table, config, data)
        group = src[POSITIONS_GROUP]
        names = sorted(group)
        source = {"file": str(data), "fingerprint": dataset_fingerprint(src),
                  "classes": np.asarray(src.attrs["classes"]).tolist(), "classes_file": stored.get("classes_file"),
                  "relabel": config.to_dict(), "provenance": provenance()}
        histogram = np.zeros(len(table), dtype=np.int64)
        with atomic_hdf5(out) as tmp, h5py.File(tmp, "w") as dst:
            dst.attrs.update(dict(src.attrs))
            dst.attrs.update({"config": json.dumps(new_config), "classes": table, RELABEL_ATTR: json.dumps(source)})
            positions = dst.create_group(POSITIONS_GROUP)
            for done, name in enumerate(names, start=1):
                src.copy(group[name], positions, name=name)
                labels = nearest_class(table, positions[name]["velocity"][()])
                positions[name]["label"][...] = labels
                histogram += np.bincount(labels, minlength=len(table))
                if on_progress:
                    on_progress(done, len(names))
            fingerprint = dataset_fingerprint(dst)
    return RelabelResult(out, int(histogram.sum()), histogram, fingerprint)


def _check_source(data: Path) -> None:
    """A continuous dataset or one without stored velocities has no labels to recompute."""
    require_mode(data, STOP_AND_GO, "relabel", "a continuous dataset is labelled when training reads it")
    lacking = _positions_without_velocity(data)
    if lacking:
        raise UserInputError(f"{data} stores no velocities (position {lacking[0]} has no 'velocity' dataset), "
                             "so its labels cannot be recomputed; collect it again with `deeptrack collect "
                             "--classes ...`")


def _positions_without_velocity(path: Path) -> list[str]:
    """Positions whose group lacks a velocity dataset; empty when the file cannot be read (open_pairs says why)."""
    try:
        with h5py.File(path, "r") as handle:
            group = handle.get(POSITIONS_GROUP)
            if not isinstance(group, h5py.Group):
                return []
            positions = [(name, group[name]) for name in sorted(group)]
            return [name for name, position in positions
                    if isinstance(position, h5py.Group) and not isinstance(position.get("velocity"), h5py.Dataset)]
    except (OSError, ValueError):
        return []


def _relabelled_config(stored: dict, table: np.ndarray, config: RelabelConfig, data: Path) -> dict:
    """The stored collect config with the new table (all else as stored), checked against its velocity ranges."""
    collected = collect_config_from_dict(stored, source=f"{data}: config")
    if collected.sampling == "classes":
        raise UserInputError(f"{data} was collected with --sampling classes: its velocities are the "
                             f"{len(collected.classes)} classes of its own table, not a spread over the ranges; "
                             f"collect it again with --classes {config.classes}")
    validate_table(table, collected.v_range, collected.w_range, source=f"{data}: class table {config.classes}")
    return {**stored, "classes": table.tolist(), "classes_file": config.classes, "out": config.out}
