"""Where a closed-loop tick's time goes in a world: the camera, the policy, the rest of the step.

    python benchmarks/world_tick.py                                  # the follower in `ambiguous`
    python benchmarks/world_tick.py --worlds empty,ambiguous --policy expert --episodes 2 --seconds 20

Runs each world's episodes (seed --seed) in this one process, torch on one thread (as a track
worker does), and times every tick: the frame (`Scene.capture_ids`: the render, and in a drawn
world its exposure and noise), the policy's answer (`act`), and the rest of the environment's step
(physics, the target's and the distractors' steering, the record). Prints ms a tick and the
real-time factor (simulated seconds per wall second) per world.
"""

from __future__ import annotations

import argparse
import time
from collections import defaultdict

import torch

from deeptrack_cli.configs.collect import continuous_collect_config
from deeptrack_cli.configs.track import TrackConfig
from deeptrack_cli.envs.follow import FollowEnv
from deeptrack_cli.envs.follow_spec import track_spec
from deeptrack_cli.envs.rollout import rollout
from deeptrack_cli.policies import make_policy
from deeptrack_cli.policies.base import policy_context
from deeptrack_cli.sim.scene import Scene


def timed(owner, name: str, totals: dict[str, float], key: str):
    """Wrap ``owner.name`` so that its seconds add up in ``totals[key]``; returns the original."""
    original = getattr(owner, name)

    def wrapper(*args, **kwargs):
        started = time.perf_counter()
        try:
            return original(*args, **kwargs)
        finally:
            totals[key] += time.perf_counter() - started

    setattr(owner, name, wrapper)
    return original


def run_world(world: str, args: argparse.Namespace) -> dict[str, float]:
    config = TrackConfig(mode="continuous", world=world, policies=(args.policy,), model=args.model,
                         episodes=args.episodes, seconds=args.seconds, seed=args.seed)
    spec = track_spec(config, continuous_collect_config())
    policy = make_policy(args.policy, policy_context(spec, args.model))
    env = FollowEnv(spec)
    totals: dict[str, float] = defaultdict(float)
    capture = timed(Scene, "capture_ids", totals, "frame")
    act = timed(policy, "act", totals, "policy")
    ticks, wall = 0, 0.0
    try:
        for k in range(args.episodes):
            started = time.perf_counter()
            episode = rollout(env, policy, episode=k)
            wall += time.perf_counter() - started
            ticks += len(episode.time)
    finally:
        Scene.capture_ids = capture
        policy.act = act
        env.close()
    tick = 1000 * wall / max(ticks, 1)
    frame, answer = (1000 * totals[key] / max(ticks, 1) for key in ("frame", "policy"))
    return {"ticks": ticks, "ms_per_tick": tick, "frame_ms": frame, "policy_ms": answer,
            "rest_ms": tick - frame - answer, "real_time_factor": ticks / spec.camera_hz / wall}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--worlds", default="ambiguous")
    parser.add_argument("--policy", default="follower")
    parser.add_argument("--model", default="models/follower.pt")
    parser.add_argument("--episodes", type=int, default=4)
    parser.add_argument("--seconds", type=float, default=40.0)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    torch.set_num_threads(1)
    print(f"{'world':<12}{'ticks':>7}{'ms/tick':>9}{'frame':>8}{'policy':>8}{'rest':>8}{'RTF':>7}")
    for world in args.worlds.split(","):
        row = run_world(world, args)
        print(f"{world:<12}{row['ticks']:>7}{row['ms_per_tick']:>9.2f}{row['frame_ms']:>8.2f}"
              f"{row['policy_ms']:>8.2f}{row['rest_ms']:>8.2f}{row['real_time_factor']:>7.2f}")


if __name__ == "__main__":
    main()
