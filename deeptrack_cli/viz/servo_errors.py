"""Distance and bearing error over time, one line per policy (mean over the episodes still tracked)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from deeptrack_cli.files import atomic_path  # noqa: E402


def mean_while_tracked(episodes: list, values: str, seconds: float, bins: int) -> np.ndarray:
    """Per time bin, the mean |value| over episodes not yet lost (NaN where none is)."""
    sums, counts = np.zeros(bins), np.zeros(bins)
    for episode in episodes:
        t = np.asarray(episode.time)
        v = np.asarray(getattr(episode, values), dtype=float)
        if values == "distance":
            v = v - episode.standoff
        end = len(t) - 1 if episode.lost_reason else len(t)
        index = np.minimum((t[:end] / seconds * bins).astype(int), bins - 1)
        np.add.at(sums, index, np.abs(v[:end]))
        np.add.at(counts, index, 1)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(counts > 0, sums / np.maximum(counts, 1), np.nan)


def plot_errors(episodes: dict[str, list], seconds: float, path: Path, bins: int = 120) -> None:
    fig, axes = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    t = (np.arange(bins) + 0.5) * seconds / bins
    for name, items in episodes.items():
        axes[0].plot(t, mean_while_tracked(items, "distance", seconds, bins), label=name)
        axes[1].plot(t, np.degrees(mean_while_tracked(items, "bearing", seconds, bins)), label=name)
    axes[0].set(ylabel="|d - d*| (m)", title="mean over the episodes still tracked")
    axes[1].set(ylabel="|bearing| (deg)", xlabel="time (s)")
    for ax in axes:
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=100)
    plt.close(fig)
