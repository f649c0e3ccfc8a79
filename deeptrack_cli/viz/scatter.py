"""Answers against the truth, one panel per quantity: the follower's heads, or a velocity answer."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from deeptrack_cli.files import atomic_path  # noqa: E402
from deeptrack_cli.streams import FIGURE_SAMPLE, stream  # noqa: E402

Panel = tuple[str, np.ndarray, np.ndarray]  # title, truth, answer


def plot_scatter(panels: list[Panel], path: Path, points: int = 3000, truth_label: str = "true") -> None:
    """A sample of ``points`` answers against the truth per panel, with the diagonal."""
    count = len(panels[0][1])
    rng = stream(FIGURE_SAMPLE)
    pick = rng.choice(count, size=min(points, count), replace=False) if count else np.zeros(0, int)
    fig, axes = plt.subplots(1, len(panels), figsize=(3.6 * len(panels), 3.8), squeeze=False)
    for ax, (title, truth, answer) in zip(axes[0], panels, strict=True):
        ax.plot(truth[pick], answer[pick], ".", ms=2, alpha=0.4)
        if len(truth):
            lo, hi = float(min(truth.min(), answer.min())), float(max(truth.max(), answer.max()))
            ax.plot([lo, hi], [lo, hi], "k-", lw=0.8)
        ax.set(title=title, xlabel=truth_label, ylabel="answered")
        ax.grid(alpha=0.3)
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=100)
    plt.close(fig)


def plot_follower_scatter(pose: np.ndarray, pose_hat: np.ndarray, velocity: np.ndarray, velocity_hat: np.ndarray,
                          path: Path) -> None:
    plot_scatter([("distance (m)", pose[:, 0], pose_hat[:, 0]),
                  ("bearing (deg)", np.degrees(pose[:, 1]), np.degrees(pose_hat[:, 1])),
                  ("relative heading (deg)", np.degrees(pose[:, 2]), np.degrees(pose_hat[:, 2])),
                  ("target v (m/s)", velocity[:, 0], velocity_hat[:, 0]),
                  ("target w (rad/s)", velocity[:, 1], velocity_hat[:, 1])], path)


def plot_velocity_scatter(commanded: np.ndarray, answered: np.ndarray, path: Path) -> None:
    """The answered [v, w] (a class's velocity, or the velocity head's) against the commanded one."""
    plot_scatter([("v (m/s)", commanded[:, 0], answered[:, 0]), ("w (rad/s)", commanded[:, 1], answered[:, 1])],
                 path, truth_label="commanded")
