"""The newcomer's first command, measured: `deeptrack reproduce --quick` from an empty folder.

    python benchmarks/quick_run.py                 # in a fresh temporary folder
    python benchmarks/quick_run.py --json out.json

Prints the wall time (the target: at most 5 minutes on two cores), the stages' seconds, the
cross-validation mean beside the paper's (the target: at least 0.80 on at least 4 folds) and
the peak memory of the whole process tree.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _measure import run_measured  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--json", type=Path, default=None, help="also write the figures here")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as folder:
        run = run_measured(["deeptrack", "reproduce", "--quick", "--out", str(Path(folder) / "runs" / "quick")])
        if run["returncode"] != 0:
            sys.exit(f"reproduce --quick failed with exit code {run['returncode']}")
        root = Path(folder) / "runs" / "quick"
        cv = json.loads((root / "cv" / "cv.json").read_text())
        stages = json.loads((root / "stages.json").read_text())
    figures = {
        "wall_seconds": round(run["seconds"], 1), "peak_tree_mb": round(run["peak_tree_mb"]),
        "folds": len(cv["accuracy_per_fold"]), "accuracy_per_fold": [round(a, 3) for a in cv["accuracy_per_fold"]],
        "cv_mean": round(cv["mean"], 3), "paper_mean": cv["paper"]["mean"],
        "stage_seconds": {name: entry["seconds"] for name, entry in stages.items()},
    }
    print(f"reproduce --quick: {figures['wall_seconds']:.0f} s wall, {figures['peak_tree_mb']} MB peak")
    print(f"cv mean {figures['cv_mean']:.3f} over {figures['folds']} folds {figures['accuracy_per_fold']} "
          f"(paper {figures['paper_mean']})")
    print("stages: " + ", ".join(f"{k} {v:.0f} s" for k, v in figures["stage_seconds"].items()))
    if args.json:
        args.json.write_text(json.dumps(figures, indent=2))


if __name__ == "__main__":
    main()
