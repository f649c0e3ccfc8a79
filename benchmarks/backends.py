"""Ray against local processes, and torchrun against one process, on this machine.

    python benchmarks/backends.py                        # all three, about 15 minutes on two cores
    python benchmarks/backends.py --only collect,track   # some of them

- collect: `deeptrack collect` of 800 pairs at 640x480 (20 positions), 2 workers, with
  --backend local and --backend ray (a local Ray instance of 2 CPUs, started by the command):
  the wall time of each command, and whether the files hold the same bytes (every dataset and
  attribute but the provenance and the run-only config fields).
- track: `deeptrack track --mode continuous` of 20 episodes (visual-servo, 60 s each) on both
  backends: the wall time of each and whether every figure of track.json but the wall-clock
  ones is the same.
- train: fold 1 of a 4-fold split of the quick dataset (`reproduce --quick`'s collection),
  the quick preset, one process (2 threads) against `torchrun --nproc-per-node 2` (gloo, 1
  thread a rank) at the same global batch of 32: held-out accuracy and pairs/s of each.

Every command runs as a user would run it (`python -m deeptrack_cli`, this checkout first on
the path). Writes benchmarks/results/backends.json.
"""

from __future__ import annotations

import argparse
import csv
import hashlib
import json
import os
import platform
import sys
import tempfile
from pathlib import Path

import h5py
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _measure import run_measured  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
RESULTS = ROOT / "benchmarks" / "results" / "backends.json"
ENV = {"PYTHONPATH": os.pathsep.join(filter(None, [str(ROOT), os.environ.get("PYTHONPATH")]))}
DEEPTRACK = [sys.executable, "-m", "deeptrack_cli"]
TRACK_WALL_CLOCK = ("real_time_factor",)  # per-episode figures that are wall time, not simulation


def run(command: list[str]) -> dict:
    result = run_measured([str(part) for part in command], env=ENV)
    if result["returncode"] != 0:
        sys.exit(f"failed with exit code {result['returncode']}: {result['command']}")
    return result


def dataset_digest(path: Path) -> str:
    """Every dataset's bytes and every attribute but the provenance and the run-only config fields."""
    from deeptrack_cli.configs.collect import content_fields

    digest = hashlib.sha256()
    with h5py.File(path, "r") as handle:
        for key in sorted(handle.attrs):
            value = handle.attrs[key]
            if key == "config":
                value = json.dumps(content_fields(json.loads(value)), sort_keys=True)
            if key != "provenance":
                digest.update(f"@{key}".encode() + np.asarray(value).tobytes())
        names: list[str] = []
        handle.visit(names.append)
        for name in sorted(names):
            item = handle[name]
            for key in sorted(item.attrs):
                digest.update(f"{name}@{key}".encode() + np.asarray(item.attrs[key]).tobytes())
            if isinstance(item, h5py.Dataset):
                digest.update(name.encode() + np.ascontiguousarray(item[()]).tobytes())
    return digest.hexdigest()


def track_figures(folder: Path) -> str:
    """track.json's summary and episodes without the wall-clock figures, as canonical JSON."""
    payload = json.loads((folder / "track.json").read_text())
    episodes = {name: [{k: v for k, v in row.items() if k not in TRACK_WALL_CLOCK} for row in rows]
                for name, rows in payload["episodes"].items()}
    summary = {name: {k: v for k, v in metrics.items() if k not in TRACK_WALL_CLOCK}
               for name, metrics in payload["summary"].items()}
    return json.dumps({"episodes": episodes, "summary": summary}, sort_keys=True)


def compare_collect(folder: Path) -> dict:
    common = ["collect", "--positions", "20", "--pairs", "800", "--image-size", "640x480", "--workers", "2"]
    runs = {backend: run([*DEEPTRACK, *common, "--backend", backend, "--out", folder / f"{backend}.h5"])
            for backend in ("local", "ray")}
    same = dataset_digest(folder / "local.h5") == dataset_digest(folder / "ray.h5")
    return _timed(runs, same, "pairs", 800)


def compare_track(folder: Path) -> dict:
    common = ["track", "--mode", "continuous", "--policies", "visual-servo", "--episodes", "20", "--seconds", "60",
              "--workers", "2"]
    runs = {backend: run([*DEEPTRACK, *common, "--backend", backend, "--out", folder / f"track_{backend}"])
            for backend in ("local", "ray")}
    same = track_figures(folder / "track_local") == track_figures(folder / "track_ray")
    return _timed(runs, same, "episodes", 20)


def _timed(runs: dict, same: bool, unit: str, count: int) -> dict:
    local, on_ray = runs["local"]["seconds"], runs["ray"]["seconds"]
    return {"same_result": same, f"{unit}": count, "local_seconds": round(local, 1), "ray_seconds": round(on_ray, 1),
            "ray_overhead_percent": round(100 * (on_ray - local) / local, 1)}


def compare_training(folder: Path) -> dict:
    import dataclasses

    from deeptrack_cli.configs.reproduce import quick_config
    from deeptrack_cli.data.collect import collect

    data = folder / "quick.h5"
    collect(dataclasses.replace(quick_config().collect, out=str(data), workers=2))
    split = folder / "split.json"
    run([*DEEPTRACK, "split", "--data", data, "--folds", "4", "--seed", "0", "--out", split])
    common = ["train", "--data", data, "--split", split, "--fold", "1", "--preset", "quick", "--batch-size", "32"]
    one = run([*DEEPTRACK, *common, "--out", folder / "one"])
    two = run([sys.executable, "-m", "torch.distributed.run", "--standalone", "--nproc-per-node", "2",
               "-m", "deeptrack_cli", *common, "--out", folder / "two"])
    figures = {}
    for name, result in (("one_process", one), ("torchrun_2", two)):
        rows = list(csv.DictReader((folder / ("one" if name == "one_process" else "two") / "results.csv").open()))
        rates = [float(row["pairs_per_second"]) for row in rows]
        figures[name] = {"held_out_accuracy": round(float(rows[-1]["val_accuracy"]), 4),
                         "pairs_per_second": round(float(np.median(rates)), 1), "epochs": len(rows),
                         "wall_seconds": round(result["seconds"], 1)}
    figures["accuracy_gap_points"] = round(100 * abs(figures["torchrun_2"]["held_out_accuracy"]
                                                     - figures["one_process"]["held_out_accuracy"]), 2)
    return figures


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--only", default="collect,track,train", help="comma-separated: collect, track, train")
    parser.add_argument("--json", type=Path, default=RESULTS)
    args = parser.parse_args()
    from deeptrack_cli.provenance import provenance

    figures = {"machine": f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores",
               "load_average_at_start": [round(v, 2) for v in os.getloadavg()], "provenance": provenance()}
    parts = {"collect": compare_collect, "track": compare_track, "train": compare_training}
    with tempfile.TemporaryDirectory() as folder:
        for name in args.only.split(","):
            figures[name] = parts[name](Path(folder))
            print(name, json.dumps(figures[name]), flush=True)
    figures["load_average_at_end"] = [round(v, 2) for v in os.getloadavg()]
    args.json.parent.mkdir(parents=True, exist_ok=True)
    args.json.write_text(json.dumps(figures, indent=1))
    print(f"wrote {args.json}")


if __name__ == "__main__":
    main()
