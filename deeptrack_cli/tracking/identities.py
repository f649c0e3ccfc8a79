"""How well a tracker keeps identities: the MOTChallenge figures (IDF1, ID switches, MOTA) by ``motmetrics``.

The truth of a frame is every robot the camera sees, each with its identity (a recording's robot
labels, data/episodes/layout.py); the hypotheses are the tracker's output after that frame (its
confirmed tracks that took a sighting), each by its track id. Truth and tracks are matched by
their distance on the floor in the follower's frame, gated at ``gate_m``. Besides the totals, the
switches of the target alone are counted (the target's truth matched to another track than
before): for a follower, being misled starts with one of those.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass

import motmetrics
import numpy as np

from deeptrack_cli.perception.record import TARGET_IDENTITY, Perception, Sighting
from deeptrack_cli.tracking.config import TargetChoice

GATE_M = 0.5  # m: a track farther than this from a robot's true place is not that robot


@dataclass(frozen=True)
class FrameIdentities:
    """One frame: the robots seen (identities and places) and the tracks (ids and places), places (N, 2) m."""

    truth_ids: np.ndarray  # (N,) int
    truth_places: np.ndarray  # (N, 2) forward, left
    track_ids: np.ndarray  # (M,) int
    track_places: np.ndarray  # (M, 2)
    truth_motions: np.ndarray | None = None  # (N, 2) each robot's own (v m/s, w rad/s), where known
    track_motions: np.ndarray | None = None  # (M, 2) each track's estimate of its robot's (speed, turn rate)
    # the identity of the sighting the tracker's target track took in this frame (None: it took none, or the
    # sighting carried no identity)
    target_took: int | None = None


@dataclass(frozen=True)
class IdentityFigures:
    frames: int
    idf1: float  # the share of truth and track detections matched with the right identity (1: perfect)
    id_switches: int  # every robot's
    target_switches: int  # the target's alone
    mota: float  # 1 - (misses + false tracks + switches) / truth detections
    misses: int
    false_tracks: int

    def per_minutes(self, seconds: float, minutes: float = 10.0) -> float:
        """The target's switches per ``minutes`` of the ``seconds`` the frames span."""
        return self.target_switches * minutes * 60.0 / seconds if seconds > 0 else float("nan")


def identity_figures(episodes: Iterable[Iterable[FrameIdentities]], gate_m: float = GATE_M) -> IdentityFigures:
    """The figures over ``episodes``, each a run of frames: identities (of the truth and of the tracks) are an
    episode's own, so each episode is accumulated apart and the figures are the overall ones."""
    if not gate_m > 0:
        raise ValueError(f"gate {gate_m} must be a positive distance in metres")
    accumulators, count, target = [], 0, 0
    for frames in episodes:
        accumulator = motmetrics.MOTAccumulator(auto_id=True)
        for frame in frames:
            distances = motmetrics.distances.norm2squared_matrix(
                np.asarray(frame.truth_places, float).reshape(-1, 2),
                np.asarray(frame.track_places, float).reshape(-1, 2), max_d2=gate_m ** 2)
            accumulator.update(np.asarray(frame.truth_ids).tolist(), np.asarray(frame.track_ids).tolist(), distances)
            count += 1
        events = accumulator.mot_events
        target += int(((events["Type"] == "SWITCH") & (events["OId"] == TARGET_IDENTITY)).sum())
        accumulators.append(accumulator)
    if not count:
        raise ValueError("no frames to score")
    names = ["idf1", "num_switches", "mota", "num_misses", "num_false_positives"]
    summary = motmetrics.metrics.create().compute_many(accumulators, metrics=names, generate_overall=True)
    value = summary.loc["OVERALL"]
    return IdentityFigures(count, float(value["idf1"]), int(value["num_switches"]), target, float(value["mota"]),
                           int(value["num_misses"]), int(value["num_false_positives"]))


def sightings_of_rows(rows: np.ndarray, source: str, columns: tuple[str, ...]) -> tuple:
    """The sightings of one frame's label rows (``columns`` names each row's fields, as the recording's do)."""
    k = {name: n for n, name in enumerate(columns)}
    return tuple(Sighting(float(row[k["forward"]]), float(row[k["left"]]), 1.0, source,
                          box=tuple(float(row[k[name]]) for name in ("box_x", "box_y", "box_width", "box_height")),
                          heading=float(row[k["heading"]]), velocity=(float(row[k["v"]]), float(row[k["w"]])),
                          identity=int(row[k["identity"]]), pixels=int(row[k["pixels"]])) for row in rows)


def own_velocities(times: np.ndarray, poses: np.ndarray) -> np.ndarray:
    """(T, 2) the follower's (v, w) over the interval before each frame, from its poses [x, y, yaw] (T, 3)
    (the first frame's is zero): what its odometry would have told the tracker."""
    dt = np.diff(times)
    step = np.diff(poses[:, :2], axis=0)
    turn = np.diff(np.unwrap(poses[:, 2]))
    heading = poses[:-1, 2] + turn / 2
    forward = step[:, 0] * np.cos(heading) + step[:, 1] * np.sin(heading)
    velocities = np.stack([forward / dt, turn / dt], axis=1)
    return np.concatenate([np.zeros((1, 2)), velocities])


def replay(tracker, times: np.ndarray, poses: np.ndarray, frames: list[tuple],
           truth: list[tuple] | None = None, target: TargetChoice | None = None) -> list[FrameIdentities]:
    """Run ``tracker`` (reset first) over an episode's frames: ``frames[t]`` the sightings of frame t, ``poses``
    (T, 3) the follower's, ``times`` (T,) s. Each frame's truth is ``truth[t]``'s sightings with identities
    (by default the frame's own: the truth perceiver's); its hypotheses the tracker's output after it: the
    confirmed tracks that took a sighting in that frame (as ByteTrack reports; a track coasting through an
    occlusion is a prediction, not a detection). ``target``: which robot of the first frame the tracker's
    target track starts on (by default the one nearest the image centre)."""
    tracker.reset(target)
    out = []
    velocities = own_velocities(np.asarray(times, float), np.asarray(poses, float))
    previous = float(times[0])
    for t, (time, velocity, sightings) in enumerate(zip(times, velocities, frames, strict=True)):
        tracker.step(Perception(float(time), tuple(sightings)), (float(velocity[0]), float(velocity[1])),
                     float(time) - previous)
        previous = float(time)
        seen = [s for s in (sightings if truth is None else truth[t]) if s.identity is not None]
        tracks = [track for track in tracker.tracks if track.matched]  # coasting tracks are predictions, not output
        out.append(FrameIdentities(np.array([s.identity for s in seen], int),
                                   np.array([[s.forward, s.left] for s in seen]).reshape(-1, 2),
                                   np.array([t.id for t in tracks], int),
                                   np.array([t.position() for t in tracks]).reshape(-1, 2),
                                   np.array([s.velocity or (math.nan, math.nan) for s in seen], float).reshape(-1, 2),
                                   np.array([[t.speed(), t.turn_rate] for t in tracks], float).reshape(-1, 2),
                                   _target_took(tracker)))
    return out


def _target_took(tracker) -> int | None:
    target = tracker.target
    return target.last_identity if target is not None and target.matched else None


def motion_errors(episodes: Iterable[Iterable[FrameIdentities]], gate_m: float = GATE_M) -> dict[str, float]:
    """How well the tracks know their robots' own motion: RMSE of speed (m/s) and turn rate (rad/s) of each
    robot against the track nearest it within ``gate_m`` (a robot with no track so near is left out)."""
    errors = []
    for frames in episodes:
        for frame in frames:
            if frame.truth_motions is None or not len(frame.track_places) or not len(frame.truth_places):
                continue
            gaps = np.hypot(*(frame.truth_places[:, None, :] - frame.track_places[None, :, :]).transpose(2, 0, 1))
            nearest = gaps.argmin(axis=1)
            near = gaps[np.arange(len(nearest)), nearest] <= gate_m
            errors.append(frame.track_motions[nearest[near]] - frame.truth_motions[near])
    values = np.concatenate(errors) if errors else np.zeros((0, 2))
    values = values[np.isfinite(values).all(axis=1)]
    if not len(values):
        return {"pairs": 0, "speed_rmse": math.nan, "turn_rmse": math.nan}
    return {"pairs": len(values), "speed_rmse": float(np.sqrt((values[:, 0] ** 2).mean())),
            "turn_rmse": float(np.sqrt((values[:, 1] ** 2).mean()))}
