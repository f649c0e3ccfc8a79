"""The overlay the videos and ``render()`` draw on the follower's view: one outlined text style."""

from __future__ import annotations

import cv2
import numpy as np

MIN_WIDTH = 480  # px; small camera frames are enlarged so the text stays readable


def enlarged(image: np.ndarray) -> tuple[np.ndarray, int]:
    """The frame scaled up by a whole factor to at least MIN_WIDTH px wide, and the factor."""
    scale = max(1, -(-MIN_WIDTH // image.shape[1]))
    return cv2.resize(image, None, fx=scale, fy=scale, interpolation=cv2.INTER_NEAREST), scale


def draw_overlay(image: np.ndarray, lines: list[str], box: tuple[float, float, float, float] | None = None
                 ) -> np.ndarray:
    """An RGB copy of ``image`` enlarged, with ``box`` (x, y, w, h px of the camera frame) and the lines drawn."""
    out, scale = enlarged(image)
    if box is not None:
        x, y, w, h = (int(v * scale) for v in box)
        cv2.rectangle(out, (x, y), (x + w, y + h), (255, 255, 0), 2)
    for k, text in enumerate(line for line in lines if line):
        origin = (8, 20 + 20 * k)
        cv2.putText(out, text, origin, cv2.FONT_HERSHEY_SIMPLEX, 0.5, (0, 0, 0), 3, cv2.LINE_AA)
        cv2.putText(out, text, origin, cv2.FONT_HERSHEY_SIMPLEX, 0.5, (255, 255, 255), 1, cv2.LINE_AA)
    return out
