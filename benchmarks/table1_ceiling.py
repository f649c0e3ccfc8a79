"""What bounds Table 1: the labels, the precision a reader needs, and where a network errs.

    python benchmarks/table1_ceiling.py --data data/deeptrack.h5
    python benchmarks/table1_ceiling.py --data data/deeptrack.h5 \
        --model runs/base_f1/weights/last.pt --positions 02,04,06,19

Prints, for a pair dataset:

- **the labels' own ceiling**: the class nearest the velocity that the stored poses of the target
  before and after the step imply (a unicycle at constant v and w over the step), against the
  stored label. Near 1 means every label is what the motion shows: no label noise bounds Table 1.
- **the precision it takes**: the accuracy of a reader whose v and w err by Gaussian noise of the
  given spreads (the commanded velocities plus noise, nearest class), so "reads v and w to about
  0.01" can be turned into an accuracy.
- with ``--model``: the checkpoint's mirror-averaged accuracy on ``--positions`` by the target's
  distance in I2, the RMSE of its answered v and w there, and which of v and w its wrong classes
  get wrong.
"""

from __future__ import annotations

import argparse

import h5py
import numpy as np

PRECISIONS = ((0.005, 0.005), (0.008, 0.01), (0.01, 0.01), (0.012, 0.021), (0.018, 0.023), (0.095, 0.058))
RANGES = ((0.0, 1.5), (1.5, 2.5), (2.5, 3.5), (3.5, 4.5), (4.5, 99.0))


def nearest(velocity: np.ndarray, classes: np.ndarray) -> np.ndarray:
    return np.argmin(((velocity[:, None, :] - classes[None]) ** 2).sum(-1), axis=1)


def implied_velocity(before: np.ndarray, after: np.ndarray, seconds: float) -> np.ndarray:
    """(N, 2) the [v, w] of a unicycle that drives from ``before`` to ``after`` (x, y, yaw) in ``seconds``."""
    turn = np.angle(np.exp(1j * (after[:, 2] - before[:, 2])))
    step = after[:, :2] - before[:, :2]
    chord = np.hypot(step[:, 0], step[:, 1])
    half = np.abs(turn) / 2
    arc = np.where(half > 1e-6, chord * half / np.maximum(np.sin(half), 1e-12), chord)
    forward = np.cos(np.arctan2(step[:, 1], step[:, 0]) - (before[:, 2] + turn / 2))
    return np.stack([np.sign(forward) * arc / seconds, turn / seconds], axis=1)


def read(handle: h5py.File, positions: list[str]) -> dict[str, np.ndarray]:
    group = handle["positions"]
    keys = ("follower_pose", "target_pose_before", "target_pose_after", "velocity", "label")
    return {key: np.concatenate([group[name][key][()] for name in positions]) for key in keys}


def labels_ceiling(data: dict, classes: np.ndarray, seconds: float) -> float:
    implied = implied_velocity(data["target_pose_before"], data["target_pose_after"], seconds)
    return float((nearest(implied, classes) == data["label"]).mean())


def reader_accuracy(data: dict, classes: np.ndarray, spread: tuple[float, float], seed: int = 0) -> float:
    noise = np.random.default_rng(seed).normal(size=data["velocity"].shape) * np.asarray(spread)
    return float((nearest(data["velocity"] + noise, classes) == data["label"]).mean())


def model_by_range(model: str, path: str, positions: list[str], data: dict, classes: np.ndarray) -> None:
    from deeptrack_cli.train.evaluate import evaluate_pairs
    from deeptrack_cli.train.kinds.pairs import PAIR_KIND

    result = evaluate_pairs(PAIR_KIND, model, path, tuple(positions), test_mirror=True)
    distance = np.hypot(*(data["target_pose_after"][:, :2] - data["follower_pose"][:, :2]).T)
    wrong = result.predicted != result.truth
    error = result.answered - result.commanded
    print(f"\n{model} on {','.join(positions)}: mirror-averaged accuracy {result.accuracy:.3f}")
    print("target's distance in I2 m | pairs | accuracy | v RMSE m/s | w RMSE rad/s")
    for low, high in RANGES:
        rows = (distance >= low) & (distance < high)
        if rows.any():
            rmse = np.sqrt((error[rows] ** 2).mean(axis=0))
            print(f"{low:.1f}-{high:.1f} | {rows.sum()} | {1 - wrong[rows].mean():.3f} | {rmse[0]:.4f} | {rmse[1]:.4f}")
    truth, answer = classes[result.truth[wrong]], classes[result.predicted[wrong]]
    v_off, w_off = truth[:, 0] != answer[:, 0], truth[:, 1] != answer[:, 1]
    print(f"wrong classes: v only {np.mean(v_off & ~w_off):.2f}, w only {np.mean(~v_off & w_off):.2f}, "
          f"both {np.mean(v_off & w_off):.2f} (of {int(wrong.sum())})")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", default="data/deeptrack.h5")
    parser.add_argument("--model", default=None, help="a pair checkpoint to break down by range")
    parser.add_argument("--positions", default="", help="comma-separated; all when left out")
    args = parser.parse_args()
    with h5py.File(args.data, "r") as handle:
        positions = [p for p in args.positions.split(",") if p] or sorted(handle["positions"])
        classes = np.asarray(handle.attrs["classes"], dtype=np.float64)
        seconds = float(handle.attrs["step_seconds"])
        data = read(handle, positions)
    print(f"{args.data}: {len(data['label'])} pairs at {len(positions)} positions, step {seconds:g} s")
    print(f"the labels' own ceiling (the class of the velocity the stored poses imply): "
          f"{labels_ceiling(data, classes, seconds):.4f}")
    print("a reader whose v and w err by Gaussian spreads | accuracy")
    for spread in PRECISIONS:
        print(f"{spread[0]:.3f} m/s, {spread[1]:.3f} rad/s | {reader_accuracy(data, classes, spread):.3f}")
    if args.model:
        model_by_range(args.model, args.data, positions, data, classes)


if __name__ == "__main__":
    main()
