"""The pipeline follower's own compute per frame on one core: the detector, then the tracker and the planner.

    python benchmarks/pipeline_follower.py                       # ambiguous, 3 x 60 s, seed 1000, one thread
    python benchmarks/pipeline_follower.py --world single --episodes 5

Drives the simulator's follower through the API (`Follower.load(models/detector.pt)`: frames in,
(v, w) out) in a drawn world and times each `act` (resize, detector, tracker, planner on its own
scan map), and apart the perceiving and the tracking with planning. The simulator's own time is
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
    env = gym.make("deeptrack/Follow-v0", world=args.world, image_size="160x120", seconds=args.seconds,
                   seed=args.seed)
    whole, perceive, plan, lost = [], [], [], 0
    for episode in range(args.episodes):
        observation, _ = env.reset(options={"episode": episode})
        task = env.unwrapped.task
        follower = Follower.load(args.model, standoff=task["standoff"])
        follower.reset(TargetChoice(box=task["target_box"]) if task["target_box"] else None)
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
    print(f"{len(whole)} frames, {args.episodes} episodes of {args.world} (seed {args.seed}), {lost} lost, "
          f"{args.threads} thread(s)")
    print(json.dumps({"world": args.world, "seed": args.seed, "frames": len(whole), "threads": args.threads,
                      **figures}))


if __name__ == "__main__":
    main()
