"""How well a perceiver finds robots: average precision, recall, false positives and place errors.

The truth of a frame is the simulator's sightings (every robot with its own pixels in view, its
box, identity and pixel count: perception/truth.py); a source's sightings are matched to them by
box overlap, the PASCAL VOC way: detections strongest first, each taking the unmatched true
robot it overlaps most with IoU at least ``IOU_MATCH``. A robot showing fewer than
``LEAST_PIXELS`` pixels (at 160x120) is one no perceiver is held to find: a detection on it is
neither right nor wrong, and it is not counted among the robots to find. Average precision is
the area under the precision-recall curve of every detection (all points interpolated); recall,
false positives and errors are those of the detections at or above the operating score.
"""

from __future__ import annotations

import math
from collections import defaultdict
from collections.abc import Iterable
from dataclasses import dataclass, field

import numpy as np

from deeptrack_cli.perception.record import TARGET_IDENTITY, Sighting

IOU_MATCH = 0.5
LEAST_PIXELS = 200  # px at 160x120: a robot showing fewer is not one a perceiver is held to find
DISTANCE_BINS = (0.0, 1.5, 2.5, 3.5, math.inf)  # m, the bins the errors are split by
RIGHT, WRONG, IGNORED = 1, 0, -1


def pixels_at(pixels: float, width: int, height: int) -> int:
    """A pixel count given at 160x120, for frames of ``width`` x ``height`` (the same share of the frame)."""
    return max(1, round(pixels * width * height / (160 * 120)))


def box_iou(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(N, M) intersection over union of boxes (x, y, width, height) px."""
    a, b = np.asarray(a, float).reshape(-1, 4), np.asarray(b, float).reshape(-1, 4)
    left = np.maximum(a[:, None, 0], b[None, :, 0])
    top = np.maximum(a[:, None, 1], b[None, :, 1])
    right = np.minimum(a[:, None, 0] + a[:, None, 2], b[None, :, 0] + b[None, :, 2])
    bottom = np.minimum(a[:, None, 1] + a[:, None, 3], b[None, :, 1] + b[None, :, 3])
    inter = np.clip(right - left, 0, None) * np.clip(bottom - top, 0, None)
    union = a[:, None, 2] * a[:, None, 3] + b[None, :, 2] * b[None, :, 3] - inter
    return np.where(union > 0, inter / np.maximum(union, 1e-12), 0.0)


@dataclass(frozen=True)
class FrameMatch:
    """One frame's detections against its truth."""

    scores: np.ndarray  # (D,) each detection's score
    outcomes: np.ndarray  # (D,) RIGHT, WRONG or IGNORED
    truth_of: np.ndarray  # (D,) the true robot each detection took, -1 for none
    to_find: int  # true robots of at least LEAST_PIXELS


def match_frame(detections: tuple[Sighting, ...], truth: tuple[Sighting, ...], least_pixels: int = LEAST_PIXELS,
                iou_match: float = IOU_MATCH) -> FrameMatch:
    """Match one frame's detections (each with a box) to its true robots, strongest detection first."""
    scores = np.array([d.score for d in detections], float)
    order = np.argsort(-scores, kind="stable")
    overlap = box_iou(np.array([d.box for d in detections], float), np.array([t.box for t in truth], float))
    taken = np.zeros(len(truth), bool)
    outcomes = np.full(len(detections), WRONG)
    truth_of = np.full(len(detections), -1)
    for d in order:
        if not len(truth):
            break
        candidates = np.where(taken, -1.0, overlap[d])
        best = int(np.argmax(candidates))
        if candidates[best] < iou_match:
            continue
        taken[best] = True
        truth_of[d] = best
        outcomes[d] = RIGHT if (truth[best].pixels or 0) >= least_pixels else IGNORED
    to_find = sum(1 for t in truth if (t.pixels or 0) >= least_pixels)
    return FrameMatch(scores, outcomes, truth_of, to_find)


def average_precision(scores: np.ndarray, outcomes: np.ndarray, positives: int) -> float:
    """The area under the precision-recall curve (every point interpolated), ignored detections left out."""
    if positives == 0:
        return math.nan
    kept = outcomes != IGNORED
    order = np.argsort(-scores[kept], kind="stable")
    right = (outcomes[kept][order] == RIGHT).astype(float)
    if not len(right):
        return 0.0
    true_positives = np.cumsum(right)
    recall = true_positives / positives
    precision = true_positives / np.arange(1, len(right) + 1)
    precision = np.maximum.accumulate(precision[::-1])[::-1]  # the best precision at any higher recall
    steps = np.diff(np.concatenate([[0.0], recall]))
    return float((steps * precision).sum())


def wrapped(angle: np.ndarray) -> np.ndarray:
    return (np.asarray(angle) + math.pi) % (2 * math.pi) - math.pi


def distance_bin(distance: float) -> str:
    for low, high in zip(DISTANCE_BINS[:-1], DISTANCE_BINS[1:], strict=True):
        if low <= distance < high:
            return f"{low:g}-{high:g} m" if math.isfinite(high) else f"{low:g} m and farther"
    return "farther"


def within_distance_goal(error: np.ndarray, distance: np.ndarray) -> np.ndarray:
    """The issue's goal for a distance reading: off by at most 0.10 m + 3 % of the distance."""
    return np.abs(error) <= 0.10 + 0.03 * np.asarray(distance)


@dataclass
class DetectionFigures:
    """A source's figures over many frames (see the module's docstring)."""

    frames: int
    to_find: int
    average_precision: float
    recall: float
    false_per_frame: float
    errors: dict[str, dict[str, float]] = field(default_factory=dict)  # group -> figure -> value
    by_world: dict[str, dict[str, float]] = field(default_factory=dict)  # world -> recall, false a frame, AP

    def as_dict(self) -> dict:
        return {"frames": self.frames, "robots_to_find": self.to_find, "ap50": self.average_precision,
                "recall": self.recall, "false_per_frame": self.false_per_frame, "errors": self.errors,
                "by_world": self.by_world}


@dataclass
class _Tally:
    scores: list = field(default_factory=list)
    outcomes: list = field(default_factory=list)
    frames: int = 0
    to_find: int = 0
    found: int = 0
    false: int = 0

    def figures(self) -> dict[str, float]:
        scores = np.concatenate(self.scores) if self.scores else np.zeros(0)
        outcomes = np.concatenate(self.outcomes) if self.outcomes else np.zeros(0, int)
        return {"frames": self.frames, "robots_to_find": self.to_find,
                "ap50": average_precision(scores, outcomes, self.to_find),
                "recall": self.found / self.to_find if self.to_find else math.nan,
                "false_per_frame": self.false / self.frames if self.frames else math.nan}


def detection_figures(frames: Iterable[tuple[tuple[Sighting, ...], tuple[Sighting, ...], str]],
                      operating_score: float, least_pixels: int = LEAST_PIXELS) -> DetectionFigures:
    """The figures of ``frames``, each (detections, truth, world); detections below ``operating_score`` count
    only towards the average precision."""
    overall, worlds = _Tally(), defaultdict(_Tally)
    errors: dict[str, list] = defaultdict(list)
    for detections, truth, world in frames:
        match = match_frame(detections, truth, least_pixels)
        kept = match.scores >= operating_score
        for tally in (overall, worlds[world]):
            tally.scores.append(match.scores)
            tally.outcomes.append(match.outcomes)
            tally.frames += 1
            tally.to_find += match.to_find
            tally.found += int(((match.outcomes == RIGHT) & kept).sum())
            tally.false += int(((match.outcomes == WRONG) & kept).sum())
        for d in np.flatnonzero((match.outcomes == RIGHT) & kept):
            _add_errors(errors, detections[d], truth[match.truth_of[d]], world)
    summary = overall.figures()
    return DetectionFigures(summary["frames"], summary["robots_to_find"], summary["ap50"], summary["recall"],
                            summary["false_per_frame"], {group: _error_figures(rows) for group, rows in
                                                         sorted(errors.items())},
                            {world: tally.figures() for world, tally in sorted(worlds.items())})


def _add_errors(errors: dict[str, list], detection: Sighting, truth: Sighting, world: str) -> None:
    heading = (math.nan if detection.heading is None or truth.heading is None
               else float(wrapped(detection.heading - truth.heading)))
    motion = ((math.nan, math.nan) if detection.velocity is None or truth.velocity is None
              else (detection.velocity[0] - truth.velocity[0], detection.velocity[1] - truth.velocity[1]))
    row = (detection.distance - truth.distance, float(wrapped(detection.bearing - truth.bearing)), heading,
           truth.distance, *motion)
    role = "target" if truth.identity == TARGET_IDENTITY else "distractor"
    for group in ("all", role, distance_bin(truth.distance), f"world {world}"):
        errors[group].append(row)


def _error_figures(rows: list[tuple]) -> dict[str, float]:
    values = np.asarray(rows, float)
    distance_error, bearing_error, heading_error, distance, v_error, w_error = values.T
    known, moving = np.isfinite(heading_error), np.isfinite(v_error)
    return {"matched": len(values), "distance_mae_m": float(np.abs(distance_error).mean()),
            "distance_within_goal": float(within_distance_goal(distance_error, distance).mean()),
            "bearing_mae_deg": float(np.degrees(np.abs(bearing_error)).mean()),
            "heading_mae_deg": float(np.degrees(np.abs(heading_error[known])).mean()) if known.any() else math.nan,
            "v_rmse": float(np.sqrt((v_error[moving] ** 2).mean())) if moving.any() else math.nan,
            "w_rmse": float(np.sqrt((w_error[moving] ** 2).mean())) if moving.any() else math.nan}


def scan_errors(predicted: np.ndarray, truth: np.ndarray) -> dict[str, list[float] | float]:
    """The free-floor scan's mean absolute error per bearing bin (m) over frames whose truth is known."""
    known = np.isfinite(truth).all(axis=1)
    if not known.any():
        return {"frames": 0, "mae_m": math.nan, "mae_per_bin_m": []}
    error = np.abs(predicted[known] - truth[known])
    return {"frames": int(known.sum()), "mae_m": float(error.mean()), "mae_per_bin_m": error.mean(axis=0).tolist()}
