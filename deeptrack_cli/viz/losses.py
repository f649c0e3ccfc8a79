"""A picture of how one episode in a drawn world was lost: the room, and everyone's last seconds.

Drawn from above in the room's frame: walls and obstacles, the follower's and the target's paths
over the last ``seconds`` before the loss (grey lines join them every 2 s, with the follower's
heading), every distractor's path, and where each ended. A run writes one for every lost episode
(``losses/`` in its folder), so a reader sees what a figure's losses were without running again.
"""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from deeptrack_cli.files import atomic_path  # noqa: E402

JOIN_SECONDS = 2.0  # s between the grey lines joining the follower and the target


def world_poses(follower: np.ndarray, relative: np.ndarray) -> np.ndarray:
    """(T, K, 2) the room places of robots seen at ``relative`` (T, K, 3) [forward, left, heading] from the
    follower's poses ``follower`` (T, 3) [x, y, yaw]."""
    c, s = np.cos(follower[:, 2])[:, None], np.sin(follower[:, 2])[:, None]
    x = follower[:, 0, None] + c * relative[..., 0] - s * relative[..., 1]
    y = follower[:, 1, None] + s * relative[..., 0] + c * relative[..., 1]
    return np.stack([x, y], axis=-1)


def plot_loss(path: Path, half_room: float, obstacles, times: np.ndarray, follower: np.ndarray,
              target: np.ndarray, distractors: np.ndarray | None, title: str, seconds: float = 20.0) -> None:
    """Write the picture: ``obstacles`` (x, y, radius) m; ``follower``/``target`` (T, 3) room poses at ``times``
    (T,) s; ``distractors`` (T, K, 3) relative to the follower, or None."""
    keep = times >= times[-1] - seconds
    f, t = follower[keep], target[keep]
    fig, ax = plt.subplots(figsize=(5.5, 5.5), layout="constrained")
    ax.plot([-half_room, half_room, half_room, -half_room, -half_room],
            [-half_room, -half_room, half_room, half_room, -half_room], "k-", lw=1.5)
    for ox, oy, radius in obstacles:
        ax.add_patch(plt.Circle((ox, oy), radius, color="0.65"))
    if distractors is not None and distractors.size:
        places = world_poses(follower, distractors)[keep]
        for k in range(places.shape[1]):
            ax.plot(places[:, k, 0], places[:, k, 1], color="tab:orange", lw=1,
                    label="distractors" if k == 0 else None)
            ax.plot(*places[-1, k], "o", color="tab:orange", ms=5)
    step = max(int(round(JOIN_SECONDS / max(np.median(np.diff(times)), 1e-6))), 1) if len(times) > 1 else 1
    for j in range(0, len(f), step):
        ax.plot([f[j, 0], t[j, 0]], [f[j, 1], t[j, 1]], color="0.8", lw=0.7)
        ax.arrow(f[j, 0], f[j, 1], 0.3 * math.cos(f[j, 2]), 0.3 * math.sin(f[j, 2]), head_width=0.08,
                 color="tab:blue", length_includes_head=True)
    ax.plot(f[:, 0], f[:, 1], color="tab:blue", label="follower")
    ax.plot(t[:, 0], t[:, 1], "--", color="tab:red", label="target")
    ax.plot(*f[-1, :2], "x", color="tab:blue", ms=10)
    ax.plot(*t[-1, :2], "x", color="tab:red", ms=10)
    ax.set_xlim(-half_room - 0.3, half_room + 0.3)
    ax.set_ylim(-half_room - 0.3, half_room + 0.3)
    ax.set_aspect("equal")
    ax.set_title(title, fontsize=9)
    ax.legend(fontsize=7, loc="upper right")
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=80, format="png")
    plt.close(fig)
