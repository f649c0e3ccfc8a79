"""Run folders, for every stage: explicit, never overwritten, resumable; config and provenance beside results."""

from __future__ import annotations

from pathlib import Path

from deeptrack_cli.errors import UserInputError
from deeptrack_cli.files import write_csv, write_json
from deeptrack_cli.provenance import provenance

CONFIG_FILE = "config.json"
RESULTS_FILE = "results.csv"
WEIGHTS = "weights"


def open_run_folder(out: str | Path, resume: bool) -> Path:
    """The run folder, created with its parents; an existing one only when resuming."""
    out = Path(out)
    if out.exists() and not resume:
        raise UserInputError(f"run folder {out} exists; pass --resume to continue it or choose another --out")
    if out.exists() and not out.is_dir():
        raise UserInputError(f"{out} is a file, not a run folder; choose another --out")
    out.mkdir(parents=True, exist_ok=True)
    return out


def write_config(folder: Path, sections: dict) -> None:
    """config.json: the resolved configs, the seed, package versions and git commit."""
    write_json(folder / CONFIG_FILE, {**sections, "provenance": provenance()})


def write_results(folder: Path, rows: list[dict]) -> None:
    if rows:
        write_csv(folder / RESULTS_FILE, rows)
