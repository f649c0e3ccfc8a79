"""The continuous loop, measured: every policy on `uniform`, `classes` and each scripted path.

    python benchmarks/continuous.py                       # 50 episodes x 60 s, all scenarios
    python benchmarks/continuous.py --episodes 5 --seconds 20 --scenarios uniform,circle
    python benchmarks/continuous.py --backend ray --ray-address auto  # the episodes on a Ray cluster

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
import sys
from pathlib import Path

from deeptrack_cli.configs.track import TrackConfig
from deeptrack_cli.provenance import provenance
from deeptrack_cli.track.session import format_table, track

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _options import add_backend_options, machine  # noqa: E402

SCENARIOS = ("uniform", "classes", "circle", "figure8", "zigzag", "stop-go")
RESULTS = Path(__file__).resolve().parent / "results" / "continuous.json"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--episodes", type=int, default=50)
    parser.add_argument("--seconds", type=float, default=60.0)
    parser.add_argument("--scenarios", default=",".join(SCENARIOS))
    parser.add_argument("--out", type=Path, default=Path("runs/bench-continuous"))
    parser.add_argument("--json", type=Path, default=RESULTS)
    parser.add_argument("--policies", default="", help="comma-separated policies (default: track's)")
    parser.add_argument("--model", default=None, help="checkpoint for the follower and model policies")
    parser.add_argument("--markdown", action="store_true", help="only print the tables of --json as Markdown")
    add_backend_options(parser)
    args = parser.parse_args()
    if args.markdown:
        print(markdown_tables(json.loads(args.json.read_text())))
        return
    figures = {"machine": machine(),
               "provenance": provenance(), "episodes": args.episodes, "seconds": args.seconds, "scenarios": {}}
    for scenario in args.scenarios.split(","):
        folder = args.out / scenario
        chosen = {"policies": tuple(args.policies.split(","))} if args.policies else {}
        config = TrackConfig(mode="continuous", scenario=scenario, episodes=args.episodes, seconds=args.seconds,
                             out=str(folder), model=args.model, workers=args.workers, backend=args.backend,
                             ray_address=args.ray_address, **chosen)
        result = track(config, resume=folder.exists())  # the scene of --model's data, or the default
        print(f"\n== {scenario}: {args.episodes} episodes x {args.seconds:g} s ==")
        print(format_table(result), flush=True)
        figures["scenarios"][scenario] = {"summary": result.summary, "timing": result.timing}
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(figures, indent=1))
    print(f"\nwrote {args.json}")


def markdown_tables(figures: dict) -> str:
    """One Markdown table per scenario, as the README shows them."""
    lines = []
    for scenario, entry in figures["scenarios"].items():
        timing = entry["timing"]
        rtf = timing.get("real_time_factor_all_cores")
        lines += [f"Scenario `{scenario}` ({figures['episodes']} episodes x {figures['seconds']:g} s; wall "
                  f"{timing['wall_seconds']:.0f} s" + (f", real-time factor {rtf:.1f} on all cores)" if rtf else ")"),
                  "", "| policy | success | time tracked (s) | distance error (m) | bearing error (deg) | reward "
                  "| collisions | frames unseen | RTF per worker |", "|---|---|---|---|---|---|---|---|---|"]
        for name, s in entry["summary"].items():
            lines.append(
                f"| {name} | {s['success']['mean']:.2f} | {s['time_tracked_s']['mean']:.1f} ± "
                f"{s['time_tracked_s']['std']:.1f} | {s['distance_error_m']['mean']:.3f} ± "
                f"{s['distance_error_m']['std']:.3f} | {s['bearing_error_deg']['mean']:.1f} ± "
                f"{s['bearing_error_deg']['std']:.1f} | {s['reward']['mean']:.0f} ± {s['reward']['std']:.0f} | "
                f"{s['collision']['mean']:.2f} | {s['invisible_frames']['mean']:.1f} | "
                f"{s['real_time_factor']['mean']:.1f} |")
        lines.append("")
    return "\n".join(lines)


if __name__ == "__main__":
    main()
