"""How the continuous visual-servo gains were chosen, on episodes no reported figure uses.

    python benchmarks/tune_visual_servo.py                    # the whole grid, one process
    python benchmarks/tune_visual_servo.py --part 0 --parts 2 # half of it (run two at once)

Every (K_Z, K_X) pair of the grid runs seeds 1000-1009 (10 episodes x 30 s) on `uniform` and
`zigzag`, one worker; it prints success, distance and bearing error and the reward per step.
The shipped gains are the pair with the highest mean reward per step.
"""

from __future__ import annotations

import argparse
import itertools
import tempfile
from pathlib import Path

from deeptrack_cli.configs.track import TrackConfig
from deeptrack_cli.policies import visual_servo
from deeptrack_cli.track.session import track

GRID_K_Z = (0.8, 1.2, 1.6)
GRID_K_X = (1.5, 2.5)
SCENARIOS = ("uniform", "zigzag")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--part", type=int, default=0)
    parser.add_argument("--parts", type=int, default=1)
    args = parser.parse_args()
    grid = list(itertools.product(GRID_K_Z, GRID_K_X))[args.part::args.parts]
    with tempfile.TemporaryDirectory() as folder:
        for k_z, k_x in grid:
            visual_servo.K_Z, visual_servo.K_X = k_z, k_x
            for scenario in SCENARIOS:
                config = TrackConfig(mode="continuous", policies=("visual-servo",), scenario=scenario, seed=1000,
                                     episodes=10, seconds=30, workers=1,
                                     out=str(Path(folder) / f"{k_z}_{k_x}_{scenario}"))
                s = track(config).summary["visual-servo"]
                print(f"K_Z {k_z:<4} K_X {k_x:<4} {scenario:<8} success {s['success']['mean']:.2f} "
                      f"dist {s['distance_error_m']['mean']:.3f} m bearing {s['bearing_error_deg']['mean']:.1f} deg "
                      f"reward/step {s['reward_per_step']['mean']:.3f}", flush=True)


if __name__ == "__main__":
    main()
