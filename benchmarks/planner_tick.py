"""What one tick of the planner costs: scenes drawn in the `ambiguous` world's rooms, planned one after another.

    python benchmarks/planner_tick.py                  # 500 scenes, the default planner
    python benchmarks/planner_tick.py --scenes 2000 --threads 1

Each scene is one drawn room of the tuning seed (1000: never a reported seed) with the follower on
free floor, the target 1-3 m ahead inside the field of view and two other robots near it, each
driving its own turn; the planner plans it as in the closed loop (the law's command beside its
lattice, the floor distances of the room built once and aimed at the target each tick). Prints
the mean, the median and the 99th percentile milliseconds a tick. The goal is at most 3 ms a tick
on one core (issue 41): run it with nothing else on the machine. ``planner_answers.py`` checks that a
change that makes it faster decides the same on these scenes.
"""

from __future__ import annotations

import argparse
import math
import os
import platform
import time

import numpy as np

from deeptrack_cli.configs.sim import RobotConfig, SimConfig
from deeptrack_cli.configs.track import FOLLOWER_V_RANGE, FOLLOWER_W_MAX
from deeptrack_cli.configs.world import WorldSpec
from deeptrack_cli.envs.worlds import draw_world
from deeptrack_cli.planning.config import PlannerConfig
from deeptrack_cli.planning.planner import Planner, turn_path
from deeptrack_cli.planning.scene import Drive, PlanScene
from deeptrack_cli.streams import BENCHMARK

TUNING_SEED = 1000


def scenes(count: int, planner: Planner, rooms: int) -> list[PlanScene]:
    """``count`` scenes over ``rooms`` drawn rooms of the tuning seed."""
    rng = np.random.default_rng(TUNING_SEED)
    sim, world = SimConfig(), WorldSpec(world="ambiguous")
    drawn = [draw_world(world, sim, TUNING_SEED, k, BENCHMARK, np.array([2.0, 0.0, 0.0])).room for k in range(rooms)]
    out = []
    while len(out) < count:
        room = drawn[len(out) * rooms // count]  # scenes of one room in a row, as in an episode
        pose = np.array([*rng.uniform(-room.half + 0.5, room.half - 0.5, 2), rng.uniform(-math.pi, math.pi)])
        bearing, distance = rng.uniform(-0.4, 0.4), rng.uniform(1.0, 3.0)
        target = pose[:2] + distance * np.array([math.cos(pose[2] + bearing), math.sin(pose[2] + bearing)])
        if room.clearance(*pose[:2]) < 0.3 or room.clearance(*target) < 0.3:
            continue
        heading = rng.uniform(-math.pi, math.pi)
        path = turn_path(target, heading, rng.uniform(0.0, 0.5), rng.uniform(-0.5, 0.5), planner.times, 2.0)
        others = np.stack([turn_path(target + rng.normal(0, 1.0, 2), rng.uniform(-math.pi, math.pi),
                                     rng.uniform(0.2, 0.45), 0.0, planner.times) for _ in range(2)])
        out.append(PlanScene(pose, np.array([rng.uniform(0, 0.5), rng.uniform(-0.5, 0.5)]), distance, 0.75,
                             math.radians(30), path, others, room, np.array([0.3, 0.0])))
    return out


def make_planner() -> Planner:
    """The default planner on the follower's wheels."""
    robot = RobotConfig()
    drive = Drive(FOLLOWER_V_RANGE[0], FOLLOWER_V_RANGE[1], FOLLOWER_W_MAX, robot.max_wheel_accel,
                  robot.wheel_separation / 2)
    return Planner(drive, PlannerConfig())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--scenes", type=int, default=500)
    parser.add_argument("--rooms", type=int, default=10)
    parser.add_argument("--threads", type=int, default=1, help="BLAS threads (the planner is numpy element-wise)")
    args = parser.parse_args()
    os.environ.setdefault("OMP_NUM_THREADS", str(args.threads))
    planner = make_planner()
    cases = scenes(args.scenes, planner, args.rooms)
    for case in cases[:20]:  # warm up (the rooms' floor graphs are built on first use)
        planner.plan(case)
    times = []
    for case in cases:
        start = time.perf_counter()
        planner.plan(case)
        times.append(time.perf_counter() - start)
    ms = np.array(times) * 1e3
    print(f"planner tick over {len(cases)} scenes ({len(planner.sequences)} sequences, {len(planner.times)} points "
          f"each): mean {ms.mean():.2f} ms, median {np.median(ms):.2f} ms, p99 {np.percentile(ms, 99):.2f} ms")
    print(f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, numpy {np.__version__}")


if __name__ == "__main__":
    main()
