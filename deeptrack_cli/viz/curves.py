"""Training curves and confusion matrices as PNG (matplotlib, no display needed)."""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from deeptrack_cli.files import atomic_path  # noqa: E402


def plot_curves(history: list[dict], path: Path) -> None:
    epochs = [row["epoch"] for row in history]
    fig, (ax_loss, ax_acc) = plt.subplots(1, 2, figsize=(10, 4))
    ax_loss.plot(epochs, [r["train_loss"] for r in history], "o-", label="train")
    ax_acc.plot(epochs, [r["train_accuracy"] for r in history], "o-", label="train")
    if not all(math.isnan(r["val_accuracy"]) for r in history):
        ax_loss.plot(epochs, [r["val_loss"] for r in history], "s-", label="held out")
        ax_acc.plot(epochs, [r["val_accuracy"] for r in history], "s-", label="held out")
    ax_loss.set(xlabel="epoch", ylabel="cross-entropy", title="loss")
    ax_acc.set(xlabel="epoch", ylabel="accuracy", title="accuracy", ylim=(0, 1))
    for ax in (ax_loss, ax_acc):
        ax.grid(alpha=0.3)
        ax.legend()
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110)
    plt.close(fig)


def plot_follower_curves(history: list[dict], path: Path) -> None:
    """The follower's training: the loss of all heads, then each head's held-out error."""
    epochs = [row["epoch"] for row in history]
    panels = [("loss (all heads)", [("train_loss", "train"), ("val_loss", "held out")]),
              ("pose error", [("val_distance_mae_m", "distance (m)"), ("val_bearing_mae_deg", "bearing (deg / 10)"),
                              ("val_heading_mae_deg", "heading (deg / 10)")]),
              ("velocity RMSE", [("val_v_rmse", "v (m/s)"), ("val_w_rmse", "w (rad/s)")])]
    fig, axes = plt.subplots(1, 3, figsize=(14, 4))
    for ax, (title, series) in zip(axes, panels, strict=True):
        for key, label in series:
            values = [r[key] / (10 if "deg" in key else 1) for r in history]
            if not all(math.isnan(v) for v in values):
                ax.plot(epochs, values, "o-", label=label)
        ax.set(xlabel="epoch", title=title)
        ax.grid(alpha=0.3)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=8)
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110)
    plt.close(fig)


def plot_detector_curves(history: list[dict], path: Path) -> None:
    """The detector's loss, and its held-out average precision and recall where it has held-out frames."""
    epochs = [row["epoch"] for row in history]
    fig, (ax_loss, ax_found) = plt.subplots(1, 2, figsize=(10, 4))
    ax_loss.plot(epochs, [r["train_loss"] for r in history], "o-", label="train")
    if not all(math.isnan(r["val_loss"]) for r in history):
        ax_loss.plot(epochs, [r["val_loss"] for r in history], "s-", label="held out")
        ax_found.plot(epochs, [r["val_ap50"] for r in history], "s-", label="AP at IoU 0.5")
        ax_found.plot(epochs, [r["val_recall"] for r in history], "^-", label="recall")
    ax_loss.set(xlabel="epoch", ylabel="loss (every head)", title="loss")
    ax_found.set(xlabel="epoch", title="held-out robots found", ylim=(0, 1))
    for ax in (ax_loss, ax_found):
        ax.grid(alpha=0.3)
        if ax.get_legend_handles_labels()[0]:
            ax.legend()
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=100, format="png")
    plt.close(fig)


def plot_confusion(matrix: np.ndarray, classes: np.ndarray, path: Path, title: str) -> None:
    fig, ax = plt.subplots(figsize=(6.5, 5.5))
    rows = matrix.sum(axis=1, keepdims=True)
    share = np.divide(matrix, rows, out=np.zeros(matrix.shape, float), where=rows > 0)
    ax.imshow(share, cmap="Blues", vmin=0, vmax=1)
    names = [f"{k}: [{v:.1f}, {w:+.1f}]" for k, (v, w) in enumerate(classes)]
    ax.set_xticks(range(len(names)), names, rotation=45, ha="right", fontsize=8)
    ax.set_yticks(range(len(names)), names, fontsize=8)
    for i in range(len(matrix)):
        for j in range(len(matrix)):
            if matrix[i, j]:
                ax.text(j, i, str(matrix[i, j]), ha="center", va="center", fontsize=7,
                        color="white" if share[i, j] > 0.6 else "black")
    ax.set(xlabel="predicted class", ylabel="true class", title=title)
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110)
    plt.close(fig)
