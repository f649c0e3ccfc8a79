"""Classification figures: accuracy, confusion matrix, per-class precision and recall."""

from __future__ import annotations

import numpy as np


def confusion_matrix(truth: np.ndarray, predicted: np.ndarray, classes: int) -> np.ndarray:
    """Rows: true class, columns: predicted class."""
    matrix = np.zeros((classes, classes), dtype=np.int64)
    np.add.at(matrix, (truth, predicted), 1)
    return matrix


def per_class(matrix: np.ndarray) -> list[dict]:
    rows = []
    for k in range(len(matrix)):
        tp = matrix[k, k]
        support, predicted = matrix[k].sum(), matrix[:, k].sum()
        precision = tp / predicted if predicted else float("nan")
        recall = tp / support if support else float("nan")
        f1 = 2 * precision * recall / (precision + recall) if predicted and support and tp else 0.0
        rows.append({"class": k, "support": int(support), "precision": float(precision),
                     "recall": float(recall), "f1": float(f1)})
    return rows


def accuracy(matrix: np.ndarray) -> float:
    total = matrix.sum()
    return float(np.trace(matrix) / total) if total else float("nan")
