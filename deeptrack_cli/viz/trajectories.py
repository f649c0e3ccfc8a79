"""Both robots' paths for a few episodes, one panel per policy."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from deeptrack_cli.files import atomic_path  # noqa: E402


def plot_trajectories(episodes: dict[str, list], path: Path) -> None:
    names = list(episodes)
    fig, axes = plt.subplots(1, len(names), figsize=(4.2 * len(names), 4.2), squeeze=False)
    colors = plt.cm.tab10.colors
    for ax, name in zip(axes[0], names, strict=True):
        for k, episode in enumerate(episodes[name]):
            if not episode.follower_path:
                continue
            f, t = np.asarray(episode.follower_path), np.asarray(episode.target_path)
            # Each episode drawn from its own start, heading up the page.
            origin, yaw = f[0, :2], f[0, 2]
            c, s = np.cos(np.pi / 2 - yaw), np.sin(np.pi / 2 - yaw)
            rot = np.array([[c, -s], [s, c]])
            fx, tx = (f[:, :2] - origin) @ rot.T, (t[:, :2] - origin) @ rot.T
            color = colors[k % len(colors)]
            ax.plot(fx[:, 0], fx[:, 1], "-", color=color, lw=1.5, label="follower" if k == 0 else None)
            ax.plot(tx[:, 0], tx[:, 1], "--", color=color, lw=1.0, label="target" if k == 0 else None)
            if episode.lost_at is not None:
                ax.plot(*tx[-1], "x", color=color, ms=8)
        ax.set(title=name, xlabel="m", ylabel="m", aspect="equal")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8, loc="lower right")
    fig.suptitle("paths from each episode's start (x marks where the target was lost)", fontsize=10)
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=100)
    plt.close(fig)
