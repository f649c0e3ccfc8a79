"""The follower's heads against the truth: distance, bearing, heading, v and w, one panel each."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from deeptrack_cli.files import atomic_path  # noqa: E402


def plot_follower_scatter(pose: np.ndarray, pose_hat: np.ndarray, velocity: np.ndarray, velocity_hat: np.ndarray,
                          path: Path, points: int = 3000) -> None:
    rng = np.random.default_rng(0)
    pick = rng.choice(len(pose), size=min(points, len(pose)), replace=False) if len(pose) else np.zeros(0, int)
    panels = [("distance (m)", pose[:, 0], pose_hat[:, 0]),
              ("bearing (deg)", np.degrees(pose[:, 1]), np.degrees(pose_hat[:, 1])),
              ("relative heading (deg)", np.degrees(pose[:, 2]), np.degrees(pose_hat[:, 2])),
              ("target v (m/s)", velocity[:, 0], velocity_hat[:, 0]),
              ("target w (rad/s)", velocity[:, 1], velocity_hat[:, 1])]
    fig, axes = plt.subplots(1, 5, figsize=(18, 3.8))
    for ax, (title, truth, answer) in zip(axes, panels, strict=True):
        ax.plot(truth[pick], answer[pick], ".", ms=2, alpha=0.4)
        if len(truth):
            lo, hi = float(min(truth.min(), answer.min())), float(max(truth.max(), answer.max()))
            ax.plot([lo, hi], [lo, hi], "k-", lw=0.8)
        ax.set(title=title, xlabel="true", ylabel="answered")
        ax.grid(alpha=0.3)
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=100)
    plt.close(fig)
