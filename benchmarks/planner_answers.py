"""The planner's answer to every scene of benchmarks/planner_tick.py: to check a speed-up decides the same.

    python benchmarks/planner_answers.py --save before.npz     # before the change
    python benchmarks/planner_answers.py --compare before.npz  # after: the same command on every scene?

The scenes are planned one after another by one planner (as the benchmark does, so the last tick's
choice is carried); each scene's command, sequence, path and cost are recorded.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))

from planner_tick import make_planner, scenes  # noqa: E402


def answers(count: int, rooms: int) -> dict[str, np.ndarray]:
    planner = make_planner()
    plans = [planner.plan(case) for case in scenes(count, planner, rooms)]
    return {"command": np.array([p.command for p in plans]), "sequence": np.array([p.sequence for p in plans]),
            "path": np.array([p.path for p in plans]), "cost": np.array([p.cost for p in plans]),
            "collides": np.array([p.collides for p in plans])}


def compare(now: dict[str, np.ndarray], before: dict[str, np.ndarray]) -> bool:
    same = True
    for key, value in before.items():
        equal = np.array_equal(now[key], value)
        worst = 0.0 if equal or value.dtype == bool else float(np.abs(now[key] - value).max())
        print(f"{key}: {'bit for bit' if equal else f'differs (at most {worst:.3g})'}")
        same &= key == "cost" or equal
    changed = int((np.abs(now["command"] - before["command"]).max(axis=1) > 0).sum())
    print(f"scenes whose command changed: {changed} of {len(before['command'])}")
    return bool(same)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--scenes", type=int, default=500)
    parser.add_argument("--rooms", type=int, default=10)
    parser.add_argument("--save", type=Path)
    parser.add_argument("--compare", type=Path)
    args = parser.parse_args()
    now = answers(args.scenes, args.rooms)
    if args.save:
        np.savez(args.save, **now)
    if args.compare:
        sys.exit(0 if compare(now, dict(np.load(args.compare))) else 1)


if __name__ == "__main__":
    main()
