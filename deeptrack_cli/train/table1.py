"""The paper's Table 1 and rows beside it: accuracy per fold, mean and standard deviation.

`deeptrack cv` (the network) and `deeptrack baseline` (no learning) print and write their
rows in this one layout, so the two read side by side with the paper's.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

PAPER_TABLE1 = (0.783, 0.813, 0.750, 0.807, 0.778)
PAPER_MEAN = 0.786
LABEL_WIDTH = 17


def mean_and_std(values: Sequence[float]) -> tuple[float, float]:
    """The mean and the sample standard deviation (ddof 1; 0 for a single value)."""
    return float(np.mean(values)), float(np.std(values, ddof=1)) if len(values) > 1 else 0.0


def paper_std() -> float:
    return float(np.std(PAPER_TABLE1, ddof=1))


def table_header(folds: int) -> str:
    return " " * LABEL_WIDTH + "".join(f"{i + 1:>8}" for i in range(folds)) + "    mean     std"


def table_row(label: str, per_fold: Sequence[float]) -> str:
    """One row: a value per fold, then their mean and standard deviation."""
    mean, std = mean_and_std(per_fold)
    return f"{label:<{LABEL_WIDTH}}" + "".join(f"{a:>8.3f}" for a in per_fold) + f"{mean:>8.3f}{std:>8.3f}"


def paper_row(folds: int) -> str:
    """The paper's row; its per-fold values only beside 5 folds, its mean always."""
    per_fold = "".join(f"{a:>8.3f}" for a in PAPER_TABLE1) if folds == len(PAPER_TABLE1) else " " * 8 * folds
    return f"{'paper (5 folds)':<{LABEL_WIDTH}}{per_fold}{PAPER_MEAN:>8.3f}{paper_std():>8.3f}"


def table1_text(accuracies: Sequence[float], label: str = "this run") -> str:
    """Accuracy per fold beside the paper's, with a title and a header."""
    k = len(accuracies)
    return "\n".join(["Table 1: accuracy on the held-out fold", table_header(k), table_row(label, accuracies),
                      paper_row(k)])


def csv_header(folds: int) -> list[str]:
    return ["row", *[f"fold_{i + 1}" for i in range(folds)], "mean", "std"]


def csv_row(label: str, per_fold: Sequence[float]) -> list[str]:
    mean, std = mean_and_std(per_fold)
    return [label, *[f"{a:.4f}" for a in per_fold], f"{mean:.4f}", f"{std:.4f}"]


def paper_csv_row(folds: int) -> list:
    return ["paper", *(PAPER_TABLE1 if folds == len(PAPER_TABLE1) else [""] * folds), PAPER_MEAN,
            f"{paper_std():.4f}"]
