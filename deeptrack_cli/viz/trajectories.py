"""Both robots' paths for a few episodes, one panel per policy.

Panels wrap after ``COLUMNS`` so five policies do not squeeze into one row, each panel keeps
equal metres on both axes by widening its limits (not by shrinking the box), and the figure's
layout engine makes room for the title, wrapped to the figure's width, instead of cutting it.
"""

from __future__ import annotations

import math
import textwrap
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from deeptrack_cli.files import atomic_path  # noqa: E402

COLUMNS = 3  # panels per row
PANEL_INCHES = 4.0
TITLE = "paths from each episode's start, heading up the page (x: where the target was lost)"
TITLE_CHARACTERS_PER_INCH = 12  # of the 10 pt title: it is wrapped to the figure's width, not cut at its edges


def plot_trajectories(episodes: dict[str, list], path: Path) -> None:
    names = list(episodes)
    columns = min(len(names), COLUMNS)
    rows = math.ceil(len(names) / columns)
    fig, axes = plt.subplots(rows, columns, figsize=(PANEL_INCHES * columns, PANEL_INCHES * rows + 0.4),
                             squeeze=False, layout="constrained")
    colors = plt.cm.tab10.colors
    for ax, name in zip(axes.flat, names, strict=False):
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
        ax.set_title(name, fontsize=10)
        ax.set_xlabel("m")
        ax.set_ylabel("m")
        ax.set_aspect("equal", adjustable="datalim")
        ax.grid(alpha=0.3)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=8, loc="best")
    for ax in axes.flat[len(names):]:
        ax.set_visible(False)
    fig.suptitle(textwrap.fill(TITLE, int(PANEL_INCHES * columns * TITLE_CHARACTERS_PER_INCH)), fontsize=10)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=100)
    plt.close(fig)
