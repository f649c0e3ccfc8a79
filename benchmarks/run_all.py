"""Every benchmark in one command, one table at the end.

    python benchmarks/run_all.py                 # a few minutes on two cores
    python benchmarks/run_all.py --pairs 8000    # the whole paper dataset (about 12 minutes more)

Collection pairs/s with 1 worker and with all cores, training pairs/s for the cpu and paper
presets in fp32 and bf16, inference ms per pair at batch 1, and the peak memory of every stage
of a reproduce run folder when one is given (--run runs/paper).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent


def run_json(script: str, *args: str) -> object:
    with tempfile.TemporaryDirectory() as folder:
        out = Path(folder) / "figures.json"
        subprocess.run([sys.executable, str(HERE / script), *args, "--json", str(out)], check=True,
                       stdout=subprocess.DEVNULL)
        return json.loads(out.read_text())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--pairs", type=int, default=400, help="pairs of the all-cores collection run")
    parser.add_argument("--run", type=Path, default=None, help="a reproduce run folder for the stage memory")
    args = parser.parse_args()
    rows: list[tuple[str, str]] = []
    with tempfile.TemporaryDirectory() as folder:
        one = run_json("collect.py", "--pairs", "200", "--workers", "1", "--out", f"{folder}/one.h5")
        rows.append(("collect 640x480, 1 worker", f"{one['pairs_per_second']} pairs/s"))
        many = run_json("collect.py", "--pairs", str(args.pairs), "--out", f"{folder}/all.h5")
        rows.append((f"collect 640x480, {os.cpu_count()} workers", f"{many['pairs_per_second']} pairs/s, "
                     f"peak {many['peak_memory_all_processes_mb']} MB"))
    for row in run_json("train_throughput.py"):
        rows.append((f"train {row['preset']} {row['precision']}", f"{row['train_pairs_per_second']} pairs/s"))
        rows.append((f"infer {row['preset']} {row['precision']} batch 1", f"{row['inference_ms_per_pair']} ms/pair"))
    if args.run:
        stages = json.loads((args.run / "stages.json").read_text())
        for name, entry in stages.items():
            rows.append((f"stage {name}", f"{entry['seconds']:.0f} s, peak {entry['peak_memory_mb']:.0f} MB"))
    width = max(len(name) for name, _ in rows)
    print(f"{'benchmark':<{width}}  figure")
    for name, figure in rows:
        print(f"{name:<{width}}  {figure}")


if __name__ == "__main__":
    main()
