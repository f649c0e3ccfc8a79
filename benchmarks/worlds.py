"""Following where it is hard: every world, every policy, on rooms no training run drew.

    python benchmarks/worlds.py                              # the issue's benchmark (hours on two cores)
    python benchmarks/worlds.py --episodes 5 --seconds 30 --long-episodes 0 --worlds single,ambiguous
    python benchmarks/worlds.py --markdown                   # only print --json's tables as Markdown
    python benchmarks/worlds.py --backend ray --ray-address auto   # the episodes on a Ray cluster

Per world (`empty`, `single`, `distracted`, `ambiguous`) three `deeptrack track --mode
continuous` runs, each resumable in runs/bench-worlds/<world>/<run>:

- `short`: --episodes (30) x --seconds (120) of the pipeline follower (the robot detector of
  --detector -> the tracker -> the planner on its own map) and its ablations (no tracker, no map,
  true perception), the pair-network follower (--model) and its ablation without association, the
  expert (privileged ceiling), the visual servo and still (--policies picks some);
- `empty_model`: the same episodes of the follower trained in the empty world only (--empty-model;
  skipped when it is --model's own file, as today, when no worlds follower has shipped and
  models/follower.pt is the empty world's: the `short` follower row is then that row);
- `long`: --long-episodes (10) x --long-seconds (600) of --long-policy (the detector follower; another seed).

The episodes are seed --seed's (0; the long rows seed + 1): their rooms come from the track
room stream, which no collection, DAgger round or tuning run draws from (collections use
stream 100, tuning seeds 1000 and up). Prints a table per world and writes
benchmarks/results/worlds.json with the summaries, per-episode lost reasons and timing.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections import Counter
from pathlib import Path

from deeptrack_cli.configs.track import TrackConfig
from deeptrack_cli.configs.world import WORLDS
from deeptrack_cli.provenance import provenance
from deeptrack_cli.track.session import track

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _options import add_backend_options, machine  # noqa: E402

RESULTS = Path(__file__).resolve().parent / "results" / "worlds.json"
PIPELINE_POLICIES = ("detector-follower", "detector-follower-no-tracker", "detector-follower-no-map",
                     "detector-follower-true-perception")
SHORT_POLICIES = (*PIPELINE_POLICIES, "follower", "follower-no-association", "expert", "visual-servo", "still")
ROW_NAMES = {"follower": "follower (pair network)", "follower-no-association": "follower, no association",
             "expert": "expert (privileged)", "visual-servo": "visual servo", "still": "still",
             "detector-follower": "detector follower", "detector-follower-no-tracker": "detector follower, no tracker",
             "detector-follower-no-map": "detector follower, no map",
             "detector-follower-true-perception": "detector follower on true perception (privileged)"}


def run_world(world: str, args: argparse.Namespace) -> dict:
    """The three runs of one world; their summaries, lost reasons and timing."""
    runs = {
        "short": dict(policies=tuple(args.policies.split(",")), model=args.model, detector=args.detector,
                      episodes=args.episodes, seconds=args.seconds, seed=args.seed),
        "empty_model": dict(policies=("follower",), model=args.empty_model, episodes=args.episodes,
                            seconds=args.seconds, seed=args.seed),
        "long": dict(policies=(args.long_policy,), model=args.model, detector=args.detector,
                     episodes=args.long_episodes, seconds=args.long_seconds, seed=args.seed + 1),
    }
    empty_only = same_model(args)
    if empty_only:
        del runs["empty_model"]  # the same episodes of the same network: the short run's follower row
    figures = {}
    for name, settings in runs.items():
        if settings["episodes"] < 1:
            continue
        folder = args.out / world / name
        config = TrackConfig(mode="continuous", world=world, out=str(folder), workers=args.workers,
                             backend=args.backend, ray_address=args.ray_address, **settings)
        result = track(config, resume=folder.exists())
        lost = {policy: dict(Counter(row["lost_reason"] for row in rows if row["lost_reason"]))
                for policy, rows in result.episodes.items()}
        figures[name] = {"episodes": settings["episodes"], "seconds": settings["seconds"], "seed": settings["seed"],
                         "model": settings["model"], "summary": result.summary, "lost": lost, "timing": result.timing}
        if name == "short" and empty_only:
            figures[name]["model_trained_in"] = "empty"  # names its follower row (table_rows)
        print(f"{world} {name}: done in {result.timing.get('wall_seconds', 0):.0f} s", flush=True)
    return figures


def same_model(args: argparse.Namespace) -> bool:
    """Whether --empty-model is --model's own file (no worlds follower has shipped yet)."""
    return Path(args.model).resolve() == Path(args.empty_model).resolve()


def table_rows(world_figures: dict) -> list[tuple[str, dict, dict, str]]:
    """(row name, summary, lost reasons, run) for every row of a world's table."""
    rows = []
    short = world_figures.get("short")
    if short:
        names = dict(ROW_NAMES)
        if short.get("model_trained_in") == "empty":
            names["follower"] = "follower, trained in empty only"
        for policy in short["summary"]:
            rows.append((names.get(policy, policy), short["summary"][policy], short["lost"].get(policy, {}),
                         "short"))
    if "empty_model" in world_figures:
        run = world_figures["empty_model"]
        rows.insert(1, ("follower, trained in empty only", run["summary"]["follower"], run["lost"].get("follower", {}),
                        "empty_model"))
    if "long" in world_figures:
        run = world_figures["long"]
        policy = next(iter(run["summary"]))
        rows.append((f"{ROW_NAMES.get(policy, policy)}, {run['seconds']:g} s episodes", run["summary"][policy],
                     run["lost"].get(policy, {}), "long"))
    return rows


def markdown_tables(figures: dict) -> str:
    out = []
    for world, world_figures in figures["worlds"].items():
        short = world_figures.get("short", {})
        out += [f"### `{world}`", "",
                f"{short.get('episodes', '?')} episodes x {short.get('seconds', '?'):g} s, seed {short.get('seed')}"
                if short else "", "",
                "| policy | success | tracking rate | mislead | collisions | distance err m | bearing err deg "
                "| lost | RTF per worker |", "|---|---|---|---|---|---|---|---|---|"]
        for name, s, lost, _ in table_rows(world_figures):
            reasons = ", ".join(f"{count} {reason}" for reason, count in sorted(lost.items())) or "-"
            out.append(f"| {name} | {s['success']['mean']:.2f} | {s['tracking_rate']['mean']:.2f} "
                       f"| {s['mislead']['mean']:.2f} | {s['collision']['mean']:.2f} "
                       f"| {s['distance_error_m']['mean']:.3f} | {s['bearing_error_deg']['mean']:.1f} "
                       f"| {reasons} | {s['real_time_factor']['mean']:.1f} |")
        out.append("")
    return "\n".join(out)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--worlds", default=",".join(WORLDS))
    parser.add_argument("--episodes", type=int, default=30)
    parser.add_argument("--seconds", type=float, default=120.0)
    parser.add_argument("--long-episodes", type=int, default=10)
    parser.add_argument("--long-seconds", type=float, default=600.0)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--model", default="models/follower.pt", help="the follower trained in every world")
    parser.add_argument("--empty-model", default="",
                        help="the follower trained in the empty world only (default models/follower-empty.pt, "
                             "or --model itself while no worlds follower has shipped)")
    parser.add_argument("--detector", default="models/detector.pt", help="the robot detector of the pipeline rows")
    parser.add_argument("--policies", default=",".join(SHORT_POLICIES), help="the short rows' policies")
    parser.add_argument("--long-policy", default="detector-follower", help="the long rows' policy")
    parser.add_argument("--out", type=Path, default=Path("runs/bench-worlds"))
    parser.add_argument("--json", type=Path, default=RESULTS)
    parser.add_argument("--markdown", action="store_true", help="only print the tables of --json as Markdown")
    add_backend_options(parser)
    args = parser.parse_args()
    if args.markdown:
        print(markdown_tables(json.loads(args.json.read_text())))
        return
    if not args.empty_model:
        kept = Path("models/follower-empty.pt")
        args.empty_model = str(kept) if kept.is_file() else args.model
    for flag, path in (("--model", args.model), ("--empty-model", args.empty_model), ("--detector", args.detector)):
        if not Path(path).is_file():
            sys.exit(f"{flag} {path} does not exist; the follower trained in the empty world only is today's "
                     "models/follower.pt, kept as models/follower-empty.pt when the worlds follower ships")
    figures = {"machine": machine(),
               "provenance": provenance(), "worlds": {}}
    for world in args.worlds.split(","):
        figures["worlds"][world] = run_world(world, args)
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(figures, indent=1))  # each world as it finishes
    print(markdown_tables(figures))
    print(f"wrote {args.json}")


if __name__ == "__main__":
    main()
