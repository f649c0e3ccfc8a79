"""Collection benchmark: wall time, pairs/s, peak memory, file size, visibility, histogram.

    python benchmarks/collect.py                          # the paper dataset, all cores
    python benchmarks/collect.py --pairs 400 --workers 1  # throughput of one worker
    python benchmarks/collect.py --backend ray            # the positions as Ray tasks

Runs `deeptrack collect` as a user would (a fresh file each time) and prints its figures.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _measure import run_measured  # noqa: E402
from _options import add_backend_options  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--positions", type=int, default=20)
    parser.add_argument("--pairs", type=int, default=8000)
    parser.add_argument("--image-size", default="640x480")
    parser.add_argument("--step-seconds", type=float, default=None)
    parser.add_argument("--out", default="data/benchmark.h5")
    parser.add_argument("--json", type=Path, default=None, help="also write the figures here")
    add_backend_options(parser)
    args = parser.parse_args()

    out = Path(args.out)
    out.unlink(missing_ok=True)
    command = ["deeptrack", "collect", "--positions", str(args.positions), "--pairs", str(args.pairs),
               "--workers", str(args.workers), "--image-size", args.image_size, "--out", str(out),
               "--backend", args.backend, "--ray-address", args.ray_address]
    if args.step_seconds is not None:
        command += ["--step-seconds", str(args.step_seconds)]
    run = run_measured(command)
    if run["returncode"] != 0:
        sys.exit(f"collect failed with exit code {run['returncode']}")
    from deeptrack_cli.data.dataset import open_pairs, summarize

    with open_pairs(out) as handle:
        summary = summarize(handle)
    figures = {
        "pairs": args.pairs, "positions": args.positions, "workers": args.workers, "backend": args.backend,
        "image_size": args.image_size,
        "step_seconds": summary.config["step_seconds"], "wall_seconds": round(run["seconds"], 1),
        "pairs_per_second": round(args.pairs / run["seconds"], 2),
        "peak_memory_all_processes_mb": round(run["peak_tree_mb"]),
        "peak_memory_one_process_mb": round(run["peak_process_mb"]),
        "file_mb": round(out.stat().st_size / 2**20, 1),
        "visible_fraction": round(summary.visible_fraction, 4),
        "class_histogram": summary.histogram.tolist(),
    }
    width = max(len(k) for k in figures)
    for key, value in figures.items():
        print(f"{key:<{width}}  {value}")
    if args.json:
        args.json.write_text(json.dumps(figures, indent=2))


if __name__ == "__main__":
    main()
