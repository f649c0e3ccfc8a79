"""The overlay the videos and ``render()`` draw on the follower's view: text on a dark band, and boxes.

The text is drawn once, white on a translucent dark band across the top of the frame (an outline
drawn under each glyph read as a blurred double print at this size). Boxes are drawn in the
enlarged frame's pixels: every robot the detector finds thin, the one the policy follows thick and
labelled, and the target's true place as a short label under it, so a video shows at a glance
whether the follower is on the right robot. A policy that tracks every robot marks each track by
its identity (a dashed box where the track is only predicted this frame), and one that plans draws
its chosen path on the floor as a line (``envs/floor_view.py`` says where the floor shows).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import cv2
import numpy as np

MIN_WIDTH = 480  # px; small camera frames are enlarged so the text stays readable
FONT = cv2.FONT_HERSHEY_SIMPLEX
TEXT_SCALE, LINE_HEIGHT, MARGIN = 0.5, 20, 8  # the overlay's lines
LABEL_SCALE = 0.42
BAND_ALPHA = 0.55  # how dark the band behind the text is
WHITE, FOLLOWED, DETECTED, TRUTH = (255, 255, 255), (255, 215, 0), (0, 200, 255), (80, 230, 80)
TRACKED, PATH = (230, 120, 255), (255, 60, 60)  # a track of another robot; the planner's chosen path
DASH = 8  # px of the enlarged frame: a dashed box's dash (and gap)
PATH_THICKNESS = 3

Box = tuple[float, float, float, float]  # (x, y, w, h) px of the camera frame


@dataclass(frozen=True)
class MarkedBox:
    """A box to draw on a frame: what a detector found, or what a policy says it follows."""

    box: Box
    label: str = ""  # drawn above the box
    followed: bool = False  # the detection the policy follows: drawn thick
    dashed: bool = False  # a place predicted, not seen this frame (a track that took no sighting): dashed, thinner
    color: tuple[int, int, int] | None = None  # RGB; None: the followed colour if followed, else the detected one


def enlarged(image: np.ndarray) -> tuple[np.ndarray, int]:
    """The frame scaled up by a whole factor to at least MIN_WIDTH px wide, and the factor."""
    scale = max(1, -(-MIN_WIDTH // image.shape[1]))
    return cv2.resize(image, None, fx=scale, fy=scale, interpolation=cv2.INTER_NEAREST), scale


def overlaps(a: Box, b: Box, share: float = 0.5) -> bool:
    """True when the boxes' intersection covers ``share`` of the smaller one (the same robot found twice)."""
    w = min(a[0] + a[2], b[0] + b[2]) - max(a[0], b[0])
    h = min(a[1] + a[3], b[1] + b[3]) - max(a[1], b[1])
    return w > 0 and h > 0 and w * h >= share * min(a[2] * a[3], b[2] * b[3])


def box_marks(detected: Sequence[Box], followed: Sequence[MarkedBox]) -> list[MarkedBox]:
    """Every detection as a thin 'robot' box, except those a followed mark already covers; the followed ones last
    (drawn on top)."""
    others = [MarkedBox(tuple(box), "robot") for box in detected
              if not any(overlaps(tuple(box), mark.box) for mark in followed)]
    return [*others, *followed]


def truth_box(mask: np.ndarray) -> Box | None:
    """The bounding box of the target's own visible pixels, or None when none are seen."""
    rows, cols = np.nonzero(mask.any(axis=1))[0], np.nonzero(mask.any(axis=0))[0]
    if not len(rows):
        return None
    return float(cols[0]), float(rows[0]), float(cols[-1] - cols[0] + 1), float(rows[-1] - rows[0] + 1)


def _label(out: np.ndarray, text: str, origin: tuple[int, int], color: tuple[int, int, int]) -> None:
    """Small text on its own dark patch, kept inside the frame."""
    (w, h), base = cv2.getTextSize(text, FONT, LABEL_SCALE, 1)
    x = int(np.clip(origin[0], 0, max(out.shape[1] - w - 2, 0)))
    y = int(np.clip(origin[1], h + 2, out.shape[0] - base - 1))
    cv2.rectangle(out, (x - 1, y - h - 2), (x + w + 1, y + base), (0, 0, 0), cv2.FILLED)
    cv2.putText(out, text, (x, y), FONT, LABEL_SCALE, color, 1, cv2.LINE_AA)


def _dashed_rectangle(out: np.ndarray, corner: tuple[int, int], opposite: tuple[int, int],
                      color: tuple[int, int, int], thickness: int) -> None:
    """A rectangle of dashes ``DASH`` px long with gaps as long, drawn on ``out`` in place."""
    (x0, y0), (x1, y1) = corner, opposite
    for (ax, ay), (bx, by) in (((x0, y0), (x1, y0)), ((x1, y0), (x1, y1)), ((x1, y1), (x0, y1)), ((x0, y1), (x0, y0))):
        length = max(abs(bx - ax), abs(by - ay))
        for start in range(0, length, 2 * DASH):
            end = min(start + DASH, length)
            cv2.line(out, (ax + (bx - ax) * start // length, ay + (by - ay) * start // length),
                     (ax + (bx - ax) * end // length, ay + (by - ay) * end // length), color, max(thickness, 1))


def draw_path(out: np.ndarray, scale: int, path: np.ndarray | None) -> None:
    """The planner's chosen path on the floor, (N, 2) px of the camera frame (``floor_view.floor_pixels``), as a
    line through its points on the enlarged frame ``out`` (in place); a NaN row (a point the frame does not show)
    breaks the line there."""
    if path is None or not len(path):
        return
    shown = np.isfinite(path).all(axis=1)
    breaks = np.flatnonzero(np.diff(shown.astype(np.int8)))  # where a run of shown points begins or ends
    for run in np.split(np.arange(len(path)), breaks + 1):
        if shown[run[0]] and len(run) > 1:
            points = np.rint(path[run] * scale).astype(np.int32)
            cv2.polylines(out, [points.reshape(-1, 1, 2)], False, PATH, PATH_THICKNESS, cv2.LINE_AA)


def draw_boxes(out: np.ndarray, scale: int, marks: Sequence[MarkedBox], truth: Box | None = None) -> None:
    """Draw ``marks`` (and the target's true place) on the enlarged frame ``out`` in place."""
    for mark in marks:
        x, y, w, h = (int(round(v * scale)) for v in mark.box)
        color, thickness = (FOLLOWED, 3) if mark.followed else (DETECTED, 2)
        color = mark.color or color
        if mark.dashed:
            _dashed_rectangle(out, (x, y), (x + w, y + h), color, thickness - 1)
        else:
            cv2.rectangle(out, (x, y), (x + w, y + h), color, thickness)
        if mark.label:
            _label(out, mark.label, (x, y - 4), color)
    if truth is not None:
        x, y, w, h = (int(round(v * scale)) for v in truth)
        _label(out, "target", (x, y + h + 14), TRUTH)


def draw_text(out: np.ndarray, lines: Sequence[str]) -> None:
    """The lines, white, once each, on a translucent dark band across the top of ``out`` (in place)."""
    lines = [line for line in lines if line]
    if not lines:
        return
    bottom = min(MARGIN + LINE_HEIGHT * len(lines), out.shape[0])
    band = out[:bottom]
    band[...] = (band.astype(np.float32) * (1 - BAND_ALPHA)).astype(np.uint8)
    for k, text in enumerate(lines):
        cv2.putText(out, text, (MARGIN, LINE_HEIGHT * (k + 1)), FONT, TEXT_SCALE, WHITE, 1, cv2.LINE_AA)


def draw_overlay(image: np.ndarray, lines: Sequence[str], marks: Sequence[MarkedBox] = (),
                 truth: Box | None = None, path: np.ndarray | None = None) -> np.ndarray:
    """An RGB copy of ``image`` enlarged, with the planner's ``path`` on the floor and ``marks`` (both in px of
    the camera frame), the target's true place and the lines drawn."""
    out, scale = enlarged(image)
    draw_path(out, scale, path)
    draw_boxes(out, scale, marks, truth)
    draw_text(out, lines)
    return out
