"""The four worlds as the follower sees them: one camera frame of each, for docs/worlds.md.

    python benchmarks/world_gallery.py                 # docs/worlds/{empty,single,distracted,ambiguous}.png
    python benchmarks/world_gallery.py --size 480x360 --out /tmp/gallery

Each picture is a frame of `deeptrack/Follow-v0` in that world (the expert following, so the
target is in view), on the tuning seed 1000 that no reported figure uses. In the worlds with
distractors the first frame of the first episodes at which a distractor stands in view, nearer
than 4 m and not hiding the target, is taken, so the picture shows what the world is about.
The frames are the camera's own (exposure and sensor noise included), saved as PNG.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import gymnasium as gym
import numpy as np

import deeptrack_cli  # noqa: F401  (registers the environments)
from deeptrack_cli.configs.world import WORLDS
from deeptrack_cli.policies import make_policy
from deeptrack_cli.policies.base import policy_context
from deeptrack_cli.viz.gallery import save_rgb

SEED = 1000  # the tuning seed: never a reported figure's
EPISODES = 6  # episodes searched for a frame with a distractor in view
SECONDS = 20.0  # of each episode searched
NEAR = 4.0  # m, a distractor nearer than this counts as in the picture


def distractor_in_view(info: dict, hfov_deg: float) -> bool:
    """A distractor in the field of view and near, while the target's own pixels are seen."""
    for forward, left, _ in info["distractors_relative"]:
        bearing = math.atan2(left, forward)
        if forward > 0.5 and math.hypot(forward, left) < NEAR and abs(bearing) < math.radians(hfov_deg) / 2 - 0.05:
            return info["visible"]
    return False


def world_frame(world: str, size: str) -> np.ndarray:
    """The frame that shows ``world``: the first one, or in a world with distractors the first with one in view."""
    env = gym.make("deeptrack/Follow-v0", world=world, image_size=size, seconds=SECONDS, seed=SEED)
    spec = env.unwrapped.follow_spec
    wanted = WORLDS[world].distractors > 0
    policy = make_policy("expert", policy_context(spec, None))
    first = None
    try:
        for episode in range(EPISODES):
            observation, info = env.reset(seed=SEED, options={"episode": episode})
            policy.context = policy.context.replace(**env.unwrapped.task)
            policy.reset()
            done = False
            while not done:
                first = observation["image"] if first is None else first
                if not wanted or distractor_in_view(info, spec.sim.camera.hfov_deg):
                    return observation["image"]
                observation, _reward, terminated, truncated, info = env.step(policy.act(observation, info).velocity)
                done = terminated or truncated
    finally:
        env.close()
    return first


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--size", default="320x240", help="the camera's WIDTHxHEIGHT")
    parser.add_argument("--out", type=Path, default=Path(__file__).resolve().parents[1] / "docs" / "worlds")
    args = parser.parse_args()
    for world in WORLDS:
        path = args.out / f"{world}.png"
        save_rgb(path, world_frame(world, args.size))
        print(f"wrote {path} ({path.stat().st_size // 1024} KB)")


if __name__ == "__main__":
    main()
