"""Train stable-baselines3 PPO on `deeptrack/Follow-v0`: the proof that the follow world is a real environment.

    pip install -e '.[rl]'
    python examples/ppo_follow.py --timesteps 20000 --out runs/ppo

The agent sees what the learned follower sees (the camera image, its own last command and the
frame time) and is paid the active-tracking reward; the truth stays in ``info``. The defaults
are small (80x60 images, 20 s episodes) so that a laptop gets through a few thousand steps in
minutes; this is a starting point for RL research, not a result.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import gymnasium as gym

import deeptrack_cli  # noqa: F401  (registers deeptrack/Follow-v0)


def main(argv: list[str] | None = None) -> Path:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--timesteps", type=int, default=20_000, help="environment steps to train for")
    parser.add_argument("--out", default="runs/ppo", help="folder for the policy and its training log")
    parser.add_argument("--image-size", default="80x60", help="WIDTHxHEIGHT of the follower's camera")
    parser.add_argument("--seconds", type=float, default=20.0, help="length of an episode, s")
    parser.add_argument("--n-steps", type=int, default=256, help="steps per PPO update")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    try:
        from stable_baselines3 import PPO
        from stable_baselines3.common.monitor import Monitor
    except ImportError as error:
        raise SystemExit("error: stable-baselines3 is not installed; run pip install -e '.[rl]'") from error

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    env = Monitor(gym.make("deeptrack/Follow-v0", image_size=args.image_size, seconds=args.seconds, seed=args.seed),
                  str(out / "monitor"))
    model = PPO("MultiInputPolicy", env, n_steps=args.n_steps, batch_size=min(64, args.n_steps), n_epochs=4,
                seed=args.seed, verbose=0, device="cpu")
    model.learn(total_timesteps=args.timesteps)
    model.save(out / "ppo_follow")
    returns = [float(r) for r in env.get_episode_rewards()]
    summary = {"timesteps": args.timesteps, "episodes": len(returns), "returns": returns,
               "image_size": args.image_size, "seconds": args.seconds, "seed": args.seed}
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    env.close()
    print(f"trained {args.timesteps} steps over {len(returns)} episodes; wrote {out}/ppo_follow.zip, summary.json")
    return out


if __name__ == "__main__":
    main()
