"""Run folders: explicit, never overwritten, resumable; config and provenance beside results."""

from __future__ import annotations

import csv
import json
from pathlib import Path

from deeptrack_cli.errors import UserInputError
from deeptrack_cli.provenance import provenance

CONFIG_FILE = "config.json"
RESULTS_FILE = "results.csv"
WEIGHTS = "weights"


def open_run_folder(out: str | Path, resume: bool) -> Path:
    """The run folder, created; an existing one only when resuming."""
    out = Path(out)
    if out.exists() and not resume:
        raise UserInputError(f"run folder {out} exists; pass --resume to continue it or choose another --out")
    if not out.parent.exists():
        raise UserInputError(f"folder {out.parent} does not exist; create it or choose another --out")
    out.mkdir(exist_ok=True)
    return out


def write_config(folder: Path, sections: dict) -> None:
    """config.json: the resolved configs, the seed, package versions and git commit."""
    payload = {**sections, "provenance": provenance()}
    (folder / CONFIG_FILE).write_text(json.dumps(payload, indent=2, default=str))


def write_results(folder: Path, rows: list[dict]) -> None:
    if not rows:
        return
    path = folder / RESULTS_FILE
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    tmp.replace(path)
