"""The network follower's own compute per frame on one core: the pair network, then the tracker and the planner.

    python benchmarks/network_follower_tick.py                        # circle, 3 x 60 s, seed 1000, one thread
    python benchmarks/network_follower_tick.py --scenario uniform --world single

Runs ``network-follower`` (models/follower.pt through the pipeline) in the simulator and times each of its
``act`` calls (the frame kept, the pair network, the OpenCV detector, the tracker, the planner), and apart the
perceiving and the tracking with planning. The simulator's own time is not counted. Prints the median, 95th
percentile and mean per frame. The issue's goal: at most 10 ms a tick on one core at 160x120.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import torch

from deeptrack_cli.configs.track import TrackConfig
from deeptrack_cli.envs.rollout import episode_steps
from deeptrack_cli.policies import make_policy
from deeptrack_cli.track.modes import track_mode
from deeptrack_cli.track.scene import scene_config

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _measure import frame_figures  # noqa: E402
from _options import add_frame_timing_options  # noqa: E402


def timed(owner, name: str, into: list[float]) -> None:
    """Replaces ``owner.name`` by a wrapper that appends each call's seconds to ``into``."""
    inner = getattr(owner, name)

    def wrapper(*args, **kwargs):
        started = time.perf_counter()
        try:
            return inner(*args, **kwargs)
        finally:
            into.append(time.perf_counter() - started)
    setattr(owner, name, wrapper)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    add_frame_timing_options(parser, "models/follower.pt", "empty")
    parser.add_argument("--scenario", default="circle")
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    config = TrackConfig(mode="continuous", scenario=args.scenario, world=args.world, policies=["network-follower"],
                         model=args.model, episodes=args.episodes, seconds=args.seconds, seed=args.seed, workers=1)
    mode = track_mode(config, scene_config(None, config.model, config.mode))
    policy = make_policy("network-follower", mode.context())
    whole, perceive, plan = [], [], []
    timed(policy, "act", whole)
    timed(policy.perceiver, "perceive", perceive)
    timed(policy.pipeline, "step", plan)
    env = mode.environment(None)
    for episode in range(args.episodes):
        for _ in episode_steps(env, policy, episode=episode):
            pass
    figures = frame_figures({"act": whole, "perceive": perceive, "track_and_plan": plan})
    print(f"{len(whole)} frames, {args.episodes} episodes of {args.scenario} in {args.world} (seed {args.seed}), "
          f"{args.threads} thread(s)")
    print(json.dumps({"scenario": args.scenario, "world": args.world, "seed": args.seed, "frames": len(whole),
                      "threads": args.threads, **figures}))


if __name__ == "__main__":
    main()
