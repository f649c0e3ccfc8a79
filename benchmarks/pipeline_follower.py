"""The follower's own compute per frame on one core through the API: the perceiver, then the tracker and the planner.

    python benchmarks/pipeline_follower.py                       # the detector, ambiguous, 3 x 60 s, seed 1000
    python benchmarks/pipeline_follower.py --model models/follower.pt --world empty --scenario circle

Drives the simulator's follower through the API (`Follower.load(<checkpoint>)`: frames in, (v, w)
out) in a world and times each `act` (the detector or the pair network, the tracker, the planner on
its own scan map), and apart the perceiving and the tracking with planning. The simulator's own time is
not counted. Prints the median, 95th percentile and mean per frame. The issue's goal: at most
10 ms a tick on one core at 160x120.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import gymnasium as gym
import numpy as np
import torch

import deeptrack_cli  # noqa: F401  (registers the environment)
from deeptrack_cli import Follower
from deeptrack_cli.tracking.config import TargetChoice

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _measure import frame_figures  # noqa: E402
from _options import add_frame_timing_options  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    add_frame_timing_options(parser, "models/detector.pt", "ambiguous")
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    env = gym.make("deeptrack/Follow-v0", world=args.world, scenario=args.scenario, image_size="160x120",
                   seconds=args.seconds, seed=args.seed)
    whole, perceive, plan, lost = [], [], [], 0
    for episode in range(args.episodes):
        observation, _ = env.reset(options={"episode": episode})
        task = env.unwrapped.task
        follower = Follower.load(args.model, standoff=task["standoff"])
        box = task["target_box"] if follower.size is not None else None  # a pair network reads its target alone
        follower.reset(TargetChoice(box=box) if box else None)
        done = False
        while not done:
            started = time.perf_counter()
            command = follower.act(observation["image"], float(observation["time"][0]), observation["own_velocity"])
            whole.append(time.perf_counter() - started)
            perceive.append(follower.last_seconds[0])
            plan.append(follower.last_seconds[1])
            observation, _, terminated, truncated, _ = env.step(np.array(command))
            done = terminated or truncated
        lost += env.unwrapped.episode.lost_reason is not None
    env.close()
    figures = frame_figures({"act": whole, "perceive": perceive, "track_and_plan": plan})
    print(f"{args.model}: {len(whole)} frames, {args.episodes} episodes of {args.scenario} in {args.world} "
          f"(seed {args.seed}), {lost} lost, {args.threads} thread(s)")
    print(json.dumps({"model": args.model, "world": args.world, "scenario": args.scenario, "seed": args.seed,
                      "frames": len(whole), "threads": args.threads, **figures}))


if __name__ == "__main__":
    main()
