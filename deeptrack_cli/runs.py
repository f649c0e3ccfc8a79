"""Run folders, for every stage: explicit, never overwritten, resumable; config and provenance beside results."""

from __future__ import annotations

import json
from pathlib import Path

from deeptrack_cli.errors import UserInputError
from deeptrack_cli.files import write_csv, write_json
from deeptrack_cli.paths import check_outputs
from deeptrack_cli.provenance import provenance

CONFIG_FILE = "config.json"
RESULTS_FILE = "results.csv"
WEIGHTS = "weights"


def open_run_folder(out: str | Path, resume: bool) -> Path:
    """The run folder, created with its parents; an existing one only when resuming."""
    out = Path(out)
    check_run_folder(out, resume)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise UserInputError(f"--out {out}: cannot make the run folder ({err.strerror or err}); "
                             "choose another --out") from None
    return out


def check_run_folder(out: str | Path, resume: bool) -> None:
    """Refuse an existing run folder unless resuming, and a file where the folder or a parent would be.

    Nothing is created here: every rank of a torchrun training checks before rank 0 makes it.
    """
    check_outputs({}, folders={"--out": out})  # an empty name, a file on the way, a folder not writable
    out = Path(out)
    if out.exists() and not resume:
        raise UserInputError(f"run folder {out} exists; pass --resume to continue it or choose another --out")
    if out.exists() and not out.is_dir():
        raise UserInputError(f"{out} is a file, not a run folder; choose another --out")
    above = next((p for p in out.parents if p.exists()), Path("."))
    if not above.is_dir():
        raise UserInputError(f"--out {out}: {above} is a file, not a folder; choose another --out")


def write_config(folder: Path, sections: dict) -> None:
    """config.json: the resolved configs, the seed, package versions and git commit."""
    write_json(folder / CONFIG_FILE, {**sections, "provenance": provenance()})


def write_results(folder: Path, rows: list[dict]) -> None:
    if rows:
        write_csv(folder / RESULTS_FILE, rows)


def changed_settings(before: dict, now: dict, run_only: tuple[str, ...] = ()) -> list[str]:
    """The settings (dotted where nested) in which a stored config and the current one differ.

    Both are compared in their JSON form, so a tuple equals the list it was stored as;
    ``run_only`` names the settings that change how a run goes, not what it finds.
    """
    before, now = (_flat(json.loads(json.dumps(config, default=str))) for config in (before, now))
    return sorted(key for key in before.keys() | now.keys() if key not in run_only and before.get(key) != now.get(key))


def _flat(section: dict, prefix: str = "") -> dict:
    flat = {}
    for key, value in section.items():
        if isinstance(value, dict):
            flat.update(_flat(value, f"{prefix}{key}."))
        else:
            flat[f"{prefix}{key}"] = value
    return flat
