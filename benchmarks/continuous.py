"""The continuous loop, measured: every policy on `uniform`, `classes` and each scripted path.

    python benchmarks/continuous.py                       # 50 episodes x 60 s, all scenarios
    python benchmarks/continuous.py --episodes 5 --seconds 20 --scenarios uniform,circle

Each scenario is one `deeptrack track --mode continuous` run (160x120 camera at 10 Hz,
physics at 50 Hz, the default policies) in runs/bench-continuous/<scenario>; an interrupted
benchmark resumes there. Prints, per scenario, the table of the run (success, time tracked,
distance and bearing error while tracked, reward, collisions, frames without the target, the
real-time factor per worker) and the wall time and real-time factor on all cores (simulated
seconds per wall second: the goal is at least 30 on two cores), and writes them all to
benchmarks/results/continuous.json.
"""

from __future__ import annotations

import argparse
import json
import platform
from pathlib import Path

from deeptrack_cli.configs.collect import CollectConfig
from deeptrack_cli.configs.track import TrackConfig
from deeptrack_cli.provenance import provenance
from deeptrack_cli.track.continuous.session import format_servo_table, track_continuous

SCENARIOS = ("uniform", "classes", "circle", "figure8", "zigzag", "stop-go")
RESULTS = Path(__file__).resolve().parent / "results" / "continuous.json"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--episodes", type=int, default=50)
    parser.add_argument("--seconds", type=float, default=60.0)
    parser.add_argument("--scenarios", default=",".join(SCENARIOS))
    parser.add_argument("--out", type=Path, default=Path("runs/bench-continuous"))
    parser.add_argument("--json", type=Path, default=RESULTS)
    args = parser.parse_args()
    figures = {"machine": f"{platform.processor() or platform.machine()}, {_cores()} cores",
               "provenance": provenance(), "episodes": args.episodes, "seconds": args.seconds, "scenarios": {}}
    for scenario in args.scenarios.split(","):
        folder = args.out / scenario
        config = TrackConfig(mode="continuous", scenario=scenario, episodes=args.episodes, seconds=args.seconds,
                             out=str(folder))
        result = track_continuous(config, CollectConfig(), resume=folder.exists())
        print(f"\n== {scenario}: {args.episodes} episodes x {args.seconds:g} s ==")
        print(format_servo_table(result), flush=True)
        figures["scenarios"][scenario] = {"summary": result.summary, "timing": result.timing}
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(figures, indent=1))
    print(f"\nwrote {args.json}")


def _cores() -> int:
    import os

    return len(os.sched_getaffinity(0))


if __name__ == "__main__":
    main()
