"""Ray against local processes, and torchrun against one process, on this machine.

    python benchmarks/backends.py                          # everything, about 15 minutes on two cores
    python benchmarks/backends.py --only collect,episodes  # some of it

Each comparison runs the same command three ways, 2 workers each: --backend local, --backend
ray (the command starts a local Ray instance of 2 CPUs) and --backend ray --ray-address of a
one-node cluster of 2 CPUs started beforehand (`ray start --head`, as a cluster runs):

- collect: `deeptrack collect` of 800 pairs at 640x480 (20 positions);
- episodes: `deeptrack collect --mode continuous` of 20 episodes (30 s, its default; 160x120);
- track: `deeptrack track --mode continuous`, 20 episodes of visual-servo x 60 s (its default);

each command run --repeats times (3) on every backend in turn, local, ray, cluster, local, ...,
with the median wall time of each and whether the three made the same bytes (every dataset
and attribute but the provenance and the run-only config fields; track.json's figures but the
wall-clock ones). And train: fold 1 of a 4-fold split of the quick dataset (`reproduce
--quick`'s collection), the quick preset, one process (2 threads) against `torchrun
--nproc-per-node 2` (gloo, 1 thread a rank) at the same global batch of 32: the held-out
accuracy and pairs/s of each.

Every command runs as a user would run it (`python -m deeptrack_cli`, this checkout first on
the path). Writes benchmarks/results/backends.json.
"""

from __future__ import annotations

import argparse
import contextlib
import csv
import hashlib
import json
import os
import platform
import shutil
import socket
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Iterator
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
HEAD_PORT = 6390  # of the one-node cluster the `ray_cluster` runs join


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


BACKENDS = {"local": ["--backend", "local"], "ray": ["--backend", "ray"],
            "ray_cluster": ["--backend", "ray", "--ray-address", f"127.0.0.1:{HEAD_PORT}"]}


REPEATS = [1]  # runs of each command on each backend, interleaved (--repeats); the median is reported


def run_backends(command: list, out: Callable[[str], Path]) -> dict:
    """``command`` on every backend, REPEATS times in turn (local, ray, cluster, local, ...), each
    run writing to ``out(name)`` afresh; every backend's runs and their median seconds."""
    runs: dict[str, list[dict]] = {name: [] for name in BACKENDS}
    for _ in range(REPEATS[0]):
        for name, flags in BACKENDS.items():
            target = out(name)
            if target.is_dir():
                shutil.rmtree(target)
            target.unlink(missing_ok=True)
            runs[name].append(run([*DEEPTRACK, *command, *flags, "--out", target]))
    return {name: {"seconds": float(np.median([r["seconds"] for r in results])),
                   "all_seconds": [round(r["seconds"], 1) for r in results]} for name, results in runs.items()}


def compare_collect(folder: Path) -> dict:
    common = ["collect", "--positions", "20", "--pairs", "800", "--image-size", "640x480", "--workers", "2"]
    runs = run_backends(common, lambda name: folder / f"{name}.h5")
    digests = {dataset_digest(folder / f"{name}.h5") for name in BACKENDS}
    return _timed(runs, len(digests) == 1, "pairs", 800, folder / "local.h5")


def compare_episodes(folder: Path) -> dict:
    common = ["collect", "--mode", "continuous", "--episodes", "20", "--workers", "2"]
    runs = run_backends(common, lambda name: folder / f"episodes_{name}.h5")
    digests = {dataset_digest(folder / f"episodes_{name}.h5") for name in BACKENDS}
    return _timed(runs, len(digests) == 1, "episodes", 20, folder / "episodes_local.h5")


def compare_track(folder: Path) -> dict:
    common = ["track", "--mode", "continuous", "--policies", "visual-servo", "--episodes", "20", "--workers", "2"]
    runs = run_backends(common, lambda name: folder / f"track_{name}")
    figures = {track_figures(folder / f"track_{name}") for name in BACKENDS}
    return _timed(runs, len(figures) == 1, "episodes", 20)


def _timed(runs: dict, same: bool, unit: str, count: int, file: Path | None = None) -> dict:
    local = runs["local"]["seconds"]
    figures = {"same_result": same, unit: count, "local_seconds": round(local, 1)}
    for name in ("ray", "ray_cluster"):
        figures[f"{name}_seconds"] = round(runs[name]["seconds"], 1)
        figures[f"{name}_overhead_percent"] = round(100 * (runs[name]["seconds"] - local) / local, 1)
    figures["all_seconds"] = {name: runs[name]["all_seconds"] for name in runs}
    figures[f"local_{unit}_per_second"] = round(count / local, 2)
    if file is not None:
        figures["file_mb"] = round(file.stat().st_size / 2**20, 1)
    return figures


@contextlib.contextmanager
def ray_head() -> Iterator[None]:
    """A one-node Ray cluster of 2 CPUs (`ray start --head`) that the `ray_cluster` runs join."""
    ray = Path(sys.executable).with_name("ray")
    head = subprocess.Popen([str(ray), "start", "--head", "--block", "--port", str(HEAD_PORT), "--num-cpus", "2",
                             "--include-dashboard", "false"], env={**os.environ, **ENV},
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        for _ in range(120):  # until the head's port answers
            with contextlib.suppress(OSError), socket.create_connection(("127.0.0.1", HEAD_PORT), timeout=1):
                break
            time.sleep(0.5)
        time.sleep(3)  # the raylet registers after the port opens
        yield
    finally:
        head.terminate()
        head.wait(60)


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
        run_folder = folder / ("one" if name == "one_process" else "two")
        world = json.loads((run_folder / "config.json").read_text()).get("distributed", {}).get("world_size", 1)
        figures[name] = {"held_out_accuracy": round(float(rows[-1]["val_accuracy"]), 4),
                         "final_train_loss": round(float(rows[-1]["train_loss"]), 4), "world_size": world,
                         "pairs_per_second": round(float(np.median(rates)), 1), "epochs": len(rows),
                         "wall_seconds": round(result["seconds"], 1)}
    figures["accuracy_gap_points"] = round(100 * abs(figures["torchrun_2"]["held_out_accuracy"]
                                                     - figures["one_process"]["held_out_accuracy"]), 2)
    return figures


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--only", default="collect,episodes,track,train",
                        help="comma-separated: collect, episodes, track, train")
    parser.add_argument("--json", type=Path, default=RESULTS)
    parser.add_argument("--repeats", type=int, default=3, help="runs of each Ray/local comparison; the median counts")
    args = parser.parse_args()
    REPEATS[0] = args.repeats
    from deeptrack_cli.provenance import provenance

    figures = {"machine": f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores",
               "load_average_at_start": [round(v, 2) for v in os.getloadavg()], "provenance": provenance()}
    parts = {"collect": compare_collect, "episodes": compare_episodes, "track": compare_track,
             "train": compare_training}
    with tempfile.TemporaryDirectory() as folder, ray_head():
        for name in args.only.split(","):
            figures[name] = parts[name](Path(folder))
            print(name, json.dumps(figures[name]), flush=True)
    figures["load_average_at_end"] = [round(v, 2) for v in os.getloadavg()]
    args.json.parent.mkdir(parents=True, exist_ok=True)
    args.json.write_text(json.dumps(figures, indent=1))
    print(f"wrote {args.json}")


if __name__ == "__main__":
    main()
