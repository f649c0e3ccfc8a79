"""An hour of following: one continuous episode of 3600 simulated seconds with the learned follower.

    python benchmarks/soak.py                        # models/follower.pt, uniform, 3600 s
    python benchmarks/soak.py --seconds 600 --scenario circle

The episode is the first of `deeptrack track --mode continuous --policy follower --seed 0`
(160x120 at 10 Hz, physics at 50 Hz), made 3600 s long, run in this one process through the
follow environment and its rollout, as `track` runs it. Every
simulated minute it records the resident memory of the process, the wall time of a tick
(render, physics, the follower and the loop's bookkeeping; mean and 95th percentile over the
minute) and how the follower kept the target (mean distance error, frames with the target in
view). The loop keeps a row per tick for its metrics (poses, commands); its size is reported
beside the memory, so what grows beyond it shows.

Judged at the end: memory growth after the first minute under 50 MB, the last minute's mean
tick time within 20 % of the second minute's, the target kept for the whole hour. Writes
benchmarks/results/soak.json; exits 1 when a judgement fails.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import platform
import sys
import time
from pathlib import Path

import numpy as np
import psutil
import torch

from deeptrack_cli.configs.track import TrackConfig
from deeptrack_cli.envs.follow import FollowEnv
from deeptrack_cli.envs.follow_spec import track_spec
from deeptrack_cli.envs.rollout import rollout
from deeptrack_cli.policies import make_policy
from deeptrack_cli.policies.base import policy_context
from deeptrack_cli.provenance import provenance
from deeptrack_cli.track.scene import scene_config

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results" / "soak.json"
GROWTH_LIMIT_MB = 50.0
DRIFT_LIMIT = 0.20


class MinuteLog:
    """Called at every tick; closes a row each simulated minute."""

    def __init__(self, camera_hz: int, follower):
        self.ticks_per_minute = 60 * camera_hz
        self.follower = follower
        self.process = psutil.Process()
        self.rows: list[dict] = []
        self.tick_seconds: list[float] = []
        self.last = time.perf_counter()
        self.network_before = 0.0

    def __call__(self, world: FollowEnv, _action) -> None:
        """A step hook of ``envs.rollout``: once a frame, after the follower answered it."""
        now = time.perf_counter()
        self.tick_seconds.append(now - self.last)
        self.last = now
        if len(world.episode.time) % self.ticks_per_minute == 0:
            self.rows.append(self._row(world.episode))

    def _row(self, episode) -> dict:
        ticks = np.asarray(self.tick_seconds[1:] if not self.rows else self.tick_seconds)  # the first: the start
        window = slice(-self.ticks_per_minute, None)
        distance = np.asarray(episode.distance[window])
        network = self.follower.network_seconds - self.network_before
        self.network_before = self.follower.network_seconds
        self.tick_seconds = []
        return {"minute": len(self.rows) + 1, "simulated_s": round(episode.time[-1], 1),
                "rss_mb": round(self.process.memory_info().rss / 2**20, 1),
                "record_mb": round(record_mb(episode), 1),
                "tick_ms_mean": round(1000 * float(ticks.mean()), 3),
                "tick_ms_p95": round(1000 * float(np.percentile(ticks, 95)), 3),
                "network_ms_mean": round(1000 * network / len(ticks), 3),
                "distance_error_m": round(float(np.abs(distance - episode.standoff).mean()), 4),
                "visible_share": round(float(np.mean(episode.visible[window])), 4)}


def record_mb(episode) -> float:
    """What the loop's per-tick rows hold (Python objects and arrays), in MB."""
    total = 0
    for name in ("time", "distance", "bearing", "visible", "target_command", "follower_command", "follower_path",
                 "target_path"):
        values = getattr(episode, name)
        total += sys.getsizeof(values) + sum(sys.getsizeof(v) for v in values)
    return total / 2**20


def run(model: str, seconds: float, scenario: str, seed: int) -> dict:
    torch.set_num_threads(1)  # one core, as a track worker runs
    config = TrackConfig(mode="continuous", policies=("follower",), model=model, episodes=1, seconds=seconds,
                         scenario=scenario, seed=seed, workers=1, out="unused")
    spec = track_spec(config, scene_config(config.data, config.model, config.mode))
    policy = make_policy("follower", policy_context(spec, model))
    log = MinuteLog(config.camera_hz, policy.follower)
    env = FollowEnv(spec)
    started = time.perf_counter()
    try:
        episode = rollout(env, policy, episode=0, on_step=log)
    finally:
        env.close()
    wall = time.perf_counter() - started
    return {"rows": log.rows, "wall_s": round(wall, 1), "simulated_s": round(episode.time[-1], 1),
            "lost_reason": episode.lost_reason, "standoff_m": round(episode.standoff, 3),
            "relocations": episode.relocations, "config": dataclasses.asdict(config)}


def judge(result: dict) -> dict[str, bool]:
    rows = result["rows"]
    after_first = [row["rss_mb"] for row in rows[1:]] or [rows[0]["rss_mb"]]
    growth = max(after_first) - rows[0]["rss_mb"]
    second, last = rows[min(1, len(rows) - 1)]["tick_ms_mean"], rows[-1]["tick_ms_mean"]
    result["figures"] = {"rss_growth_after_first_minute_mb": round(growth, 1),
                         "record_growth_mb": round(rows[-1]["record_mb"] - rows[0]["record_mb"], 1),
                         "tick_ms_second_minute": second, "tick_ms_last_minute": last,
                         "tick_drift": round(last / second - 1, 3)}
    return {"memory flat": growth < GROWTH_LIMIT_MB, "tick time steady": abs(last / second - 1) <= DRIFT_LIMIT,
            "target kept": result["lost_reason"] is None}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--model", default=str(ROOT / "models" / "follower.pt"))
    parser.add_argument("--seconds", type=float, default=3600.0)
    parser.add_argument("--scenario", default="uniform")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--json", type=Path, default=RESULTS)
    args = parser.parse_args()
    result = run(args.model, args.seconds, args.scenario, args.seed)
    checks = judge(result)
    result.update(checks=checks, machine=f"{platform.processor() or platform.machine()}, {psutil.cpu_count()} cores",
                  provenance=provenance())
    print("minute  rss MB  record MB  tick ms (p95)   network ms  distance err m  visible")
    for row in result["rows"]:
        print(f"{row['minute']:>6}  {row['rss_mb']:>6.1f}  {row['record_mb']:>9.1f}  {row['tick_ms_mean']:>6.2f} "
              f"({row['tick_ms_p95']:>5.2f})  {row['network_ms_mean']:>10.2f}  {row['distance_error_m']:>14.3f}  "
              f"{row['visible_share']:>7.3f}")
    print(json.dumps(result["figures"]), f"wall {result['wall_s']} s for {result['simulated_s']} s simulated",
          f"lost: {result['lost_reason']}")
    for name, ok in checks.items():
        print(f"{'ok  ' if ok else 'FAIL'} {name}")
    args.json.parent.mkdir(parents=True, exist_ok=True)
    args.json.write_text(json.dumps(result, indent=1) + "\n")
    print(f"wrote {args.json}")
    sys.exit(0 if all(checks.values()) else 1)


if __name__ == "__main__":
    main()
