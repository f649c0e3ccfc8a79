"""What one step of the many-robot tracker costs: a constructed scene of robots on arcs round a moving follower.

    python benchmarks/tracker_tick.py                      # 3 robots, 5000 steps, sightings with velocity
    python benchmarks/tracker_tick.py --robots 5 --positions-only --miss 0.1

The tracker runs inside the follower's camera-rate loop, beside the network, so its step must cost
little next to a frame (well under a millisecond). The scene's perception records are built first
(seeded), so only ``Tracker.step`` is timed; prints the mean, the median and the 99th percentile
microseconds a step, and how many tracks the tracker ended with (one per robot when it kept them all).
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

from deeptrack_cli.domain.motion import drive_arc
from deeptrack_cli.perception.record import TRUTH, Perception, Sighting
from deeptrack_cli.tracking import Tracker, TrackerConfig

OWN_VELOCITY = (0.3, 0.1)  # m/s, rad/s: the follower drives a wide arc


def scene(robots: int, steps: int, dt: float, positions_only: bool, miss: float, seed: int) -> list[Perception]:
    """Each frame's record: ``robots`` robots on their own arcs ahead of the follower, each missed with ``miss``."""
    rng = np.random.default_rng(seed)
    follower = np.zeros(3)
    poses = [np.array([2.5 + 0.4 * i, 1.2 * (i - (robots - 1) / 2), rng.uniform(-math.pi, math.pi)])
             for i in range(robots)]
    motions = [(0.3 + 0.05 * i, 0.2 * (-1) ** i) for i in range(robots)]
    frames = []
    for k in range(steps):
        follower = drive_arc(follower, *OWN_VELOCITY, dt)
        poses = [drive_arc(pose, v, w, dt) for pose, (v, w) in zip(poses, motions, strict=True)]
        sightings = []
        for identity, (pose, (v, w)) in enumerate(zip(poses, motions, strict=True)):
            if rng.random() < miss:
                continue
            c, s = math.cos(follower[2]), math.sin(follower[2])
            dx, dy = pose[:2] - follower[:2]
            motion = {} if positions_only else {"heading": pose[2] - follower[2], "velocity": (v, w)}
            sightings.append(Sighting(c * dx + s * dy, -s * dx + c * dy, 0.9, TRUTH, identity=identity, **motion))
        frames.append(Perception(k * dt, tuple(sightings)))
    return frames


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--robots", type=int, default=3)
    parser.add_argument("--steps", type=int, default=5000)
    parser.add_argument("--dt", type=float, default=0.1, help="s between frames")
    parser.add_argument("--positions-only", action="store_true", help="sightings without heading and velocity")
    parser.add_argument("--miss", type=float, default=0.0, help="chance that a robot is not seen in a frame")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    frames = scene(args.robots, args.steps, args.dt, args.positions_only, args.miss, args.seed)
    tracker = Tracker(TrackerConfig())
    times = np.empty(len(frames))
    for k, perception in enumerate(frames):
        started = time.perf_counter()
        tracker.step(perception, OWN_VELOCITY, args.dt)
        times[k] = time.perf_counter() - started
    print(f"{args.robots} robots, {args.steps} steps: {1e6 * times.mean():.0f} us a step on average, "
          f"{1e6 * np.median(times):.0f} us median, {1e6 * np.percentile(times, 99):.0f} us at the 99th percentile; "
          f"{len(tracker.tracks)} tracks at the end")


if __name__ == "__main__":
    main()
