"""`deeptrack evaluate` of a robot detector: found robots, place errors, the free floor, identities.

On every frame of one or more recordings (their robot labels the truth): average precision at
IoU 0.5, recall of the robots showing at least 200 pixels and false positives a frame, at the
detector's operating score; distance, bearing and heading errors of the matched detections by
target and distractor, distance bin and world; the free-floor scan's error per bearing; and the
identities the many-robot tracker keeps on the detector's output over whole episodes (IDF1, ID
switches, the target's, MOTA). Beside it, on the same frames: the OpenCV detector (found robots,
errors, identities), the truth perceiver through the same tracker (the ceiling of the
identities), and, where given, today's single-target network (its reading of the target).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from deeptrack_cli.configs.sim import CameraConfig
from deeptrack_cli.data.robot_labels import ROBOT_COLUMNS
from deeptrack_cli.errors import UserInputError
from deeptrack_cli.files import write_json
from deeptrack_cli.model.detector import SCORE_THRESHOLD, answer, decode, free_floor_ranges
from deeptrack_cli.model.detector_checkpoint import load_detector
from deeptrack_cli.model.runtime import pick_runtime
from deeptrack_cli.perception.record import TARGET_IDENTITY, TRUTH, Sighting
from deeptrack_cli.perception.scores import LEAST_PIXELS, detection_figures, match_frame, pixels_at, scan_errors
from deeptrack_cli.tracking.config import DETECTOR_TRACKER, TargetChoice, TrackerConfig
from deeptrack_cli.tracking.identities import (
    identity_figures,
    motion_errors,
    replay,
    sightings_of_rows,
)
from deeptrack_cli.tracking.tracker import Tracker
from deeptrack_cli.train.detector import EVALUATION_CHUNK
from deeptrack_cli.train.detector_data import (
    DetectionFrames,
    batch_images,
    check_frame_size,
    check_recordings,
    data_files,
    load_frames,
    recording_camera,
)
from deeptrack_cli.vision.detection import every_robot

AP_SCORE = 0.05  # detections this weak still count towards the average precision's curve


@dataclass
class DetectorEvaluation:
    frames: int
    seconds: float  # of recorded time
    sources: dict[str, dict] = field(default_factory=dict)  # source -> its figures
    free_floor: dict = field(default_factory=dict)
    recordings: list[dict] = field(default_factory=list)

    def to_dict(self) -> dict:
        return {"frames": self.frames, "seconds": self.seconds, "sources": self.sources,
                "free_floor": self.free_floor, "recordings": self.recordings}


def detector_sightings(model, data: DetectionFrames, on_progress: Callable | None = None) -> tuple[list, np.ndarray]:
    """Every frame's detections (down to AP_SCORE) and free-floor scan."""
    runtime = pick_runtime()
    model = model.to(runtime.device)
    found, floors = [], []
    for start in range(0, len(data), EVALUATION_CHUNK):
        chunk = np.arange(start, min(start + EVALUATION_CHUNK, len(data)))
        outputs = answer(model, batch_images(data, chunk, np.zeros(len(chunk), bool), model.config.frames), runtime)
        found += decode(outputs, model.config, threshold=AP_SCORE)
        floors.append(free_floor_ranges(outputs, model.config))
        if on_progress:
            on_progress(int(chunk[-1]) + 1, len(data))
    return found, np.concatenate(floors)


def opencv_sightings(data: DetectionFrames, camera: CameraConfig) -> list[tuple[Sighting, ...]]:
    """Every frame's robots as the OpenCV detector finds them (it gives no score: each is 1)."""
    return [every_robot(frame, camera, score=1.0) for frame in data.frames]


def truth_sightings(data: DetectionFrames) -> list[tuple[Sighting, ...]]:
    return [sightings_of_rows(data.robots(n), TRUTH, ROBOT_COLUMNS) for n in range(len(data))]


def identities(data: DetectionFrames, found: list[tuple], truth: list[tuple], config: TrackerConfig) -> dict:
    """The tracker (of ``config``) on ``found`` over whole episodes."""
    replays = []
    for episode in range(len(data.episodes)):
        frames = np.flatnonzero(data.episode == episode)
        if not len(frames):
            continue
        replays.append(replay(Tracker(config), data.time[frames], data.follower_pose[frames],
                              [found[n] for n in frames], [truth[n] for n in frames]))
    figures = identity_figures(replays)
    seconds = recorded_seconds(data)
    return {**figures.__dict__, "target_switches_per_10_min": figures.per_minutes(seconds),
            "track_motion": motion_errors(replays)}


def with_identities(found: tuple[Sighting, ...], truth: tuple[Sighting, ...]) -> tuple[Sighting, ...]:
    """The detections, each given the identity of the true robot it matches (IoU 0.5; none where it matches none),
    so the tracker's target track says whose detections it took."""
    match = match_frame(found, truth, least_pixels=0)
    return tuple(dataclasses.replace(d, identity=None if k < 0 else truth[k].identity)
                 for d, k in zip(found, match.truth_of, strict=True))


def target_track_misled(data: DetectionFrames, found: list[tuple], truth: list[tuple], config: TrackerConfig) -> dict:
    """The follower's own count of being misled: the target's track (started on the robot whose box the episode's
    first labelled frame shows for the target) taking a distractor's detection; frames and episodes where it did."""
    frames_misled, episodes_misled, frames = 0, 0, 0
    for episode in range(len(data.episodes)):
        indices = np.flatnonzero(data.episode == episode)
        first = next((n for n in indices if any(t.identity == TARGET_IDENTITY for t in truth[n])), None)
        if first is None:
            continue
        box = next(t.box for t in truth[first] if t.identity == TARGET_IDENTITY)
        replayed = replay(Tracker(config), data.time[indices], data.follower_pose[indices],
                          [with_identities(found[n], truth[n]) for n in indices], [truth[n] for n in indices],
                          TargetChoice(box=box))
        misled = sum(frame.target_took not in (None, TARGET_IDENTITY) for frame in replayed)
        frames += len(indices)
        frames_misled += misled
        episodes_misled += int(misled > 0)
    return {"frames": frames, "frames_misled": frames_misled, "episodes": len(data.episodes),
            "episodes_misled": episodes_misled}


def recorded_seconds(data: DetectionFrames) -> float:
    return float(sum(np.ptp(data.time[data.episode == e]) for e in range(len(data.episodes))
                     if (data.episode == e).any()))


def target_errors(found: list[tuple], truth: list[tuple], least: int) -> dict[str, float]:
    """Where a source puts the target (its strongest sighting): distance and bearing errors in the frames where
    the target shows at least ``least`` pixels."""
    errors = []
    for detections, robots in zip(found, truth, strict=True):
        target = next((r for r in robots if r.identity == TARGET_IDENTITY), None)
        if target is None or not detections or (target.pixels or 0) < least:
            continue
        best = max(detections, key=lambda d: d.score)
        errors.append((best.distance - target.distance, math.atan2(math.sin(best.bearing - target.bearing),
                                                                    math.cos(best.bearing - target.bearing))))
    if not errors:
        return {"frames": 0, "distance_mae_m": math.nan, "bearing_mae_deg": math.nan}
    values = np.abs(np.asarray(errors))
    return {"frames": len(values), "distance_mae_m": float(values[:, 0].mean()),
            "bearing_mae_deg": float(np.degrees(values[:, 1]).mean())}


def evaluate_detector(model_path: str, data: str, json_path: str | None = None, network: str | None = None,
                      opencv: bool = True, on_progress: Callable | None = None) -> DetectorEvaluation:
    """Score the detector ``model_path`` on the recordings ``data`` (one or more, joined by commas)."""
    model, _ = load_detector(model_path)
    paths = data_files(data)
    camera = check_recordings(paths)
    check_frame_size(model.config, camera, ", ".join(map(str, paths)))
    frames = load_frames(paths)
    truth = truth_sightings(frames)
    found, floors = detector_sightings(model, frames, on_progress)
    result = DetectorEvaluation(len(frames), recorded_seconds(frames), recordings=frames.files)
    result.sources["detector"] = _source_figures(frames, found, truth, SCORE_THRESHOLD, DETECTOR_TRACKER)
    result.free_floor = scan_errors(floors, frames.free_floor)
    if opencv:
        seen = opencv_sightings(frames, recording_camera(paths[0]))
        result.sources["opencv"] = _source_figures(frames, seen, truth, 1.0, TrackerConfig())
    result.sources["truth"] = {"identities": identities(frames, truth, truth, TrackerConfig())}
    if network:
        result.sources["network"] = _network_figures(network, paths)
    if json_path:
        write_json(json_path, {"model": str(model_path), **result.to_dict()})
    return result


def _source_figures(data: DetectionFrames, found: list[tuple], truth: list[tuple], operating: float,
                    tracker: TrackerConfig) -> dict:
    worlds = [data.world_of(n) for n in range(len(data))]
    height, width = data.frames.shape[1:3]
    least = pixels_at(LEAST_PIXELS, width, height)
    figures = detection_figures(zip(found, truth, worlds, strict=True), operating, least).as_dict()
    kept = [tuple(d for d in frame if d.score >= min(operating, tracker.low_score)) for frame in found]
    return {**figures, "target": target_errors([tuple(d for d in f if d.score >= operating) for f in found], truth,
                                               least),
            "identities": {**identities(data, kept, truth, tracker),
                           "target_track": target_track_misled(data, kept, truth, tracker)}}


def _network_figures(network: str, paths: list[Path]) -> dict:
    """Today's single-target network on the same recordings: its `evaluate` figures per recording."""
    # the follower's evaluation: the pair network's decoding and heads
    from deeptrack_cli.train.evaluate import evaluate_episodes
    from deeptrack_cli.train.kinds.episodes import EPISODE_KIND

    per_file = {}
    for path in paths:
        try:
            per_file[str(path)] = evaluate_episodes(EPISODE_KIND, network, str(path)).to_dict()
        except UserInputError as err:
            raise UserInputError(f"--network {network}: {err}") from None
    return per_file


def format_detector_evaluation(result: DetectorEvaluation) -> str:
    lines = [f"{result.frames} frames ({result.seconds / 60:.1f} min) of {len(result.recordings)} recordings"]
    for name, figures in result.sources.items():
        if "recall" in figures:
            lines.append(f"{name:9s} AP50 {figures['ap50']:.3f}, recall {figures['recall']:.3f} of "
                         f"{figures['robots_to_find']} robots (200+ px), {figures['false_per_frame']:.3f} false a "
                         f"frame")
            for group in ("target", "distractor"):
                errors = figures["errors"].get(group)
                if errors:
                    lines.append(f"          {group}: distance {errors['distance_mae_m']:.3f} m "
                                 f"({errors['distance_within_goal']:.2f} within 0.10 m + 3 %), bearing "
                                 f"{errors['bearing_mae_deg']:.2f} deg, heading {errors['heading_mae_deg']:.1f} deg")
            for world, values in figures["by_world"].items():
                lines.append(f"          {world}: recall {values['recall']:.3f}, {values['false_per_frame']:.3f} "
                             f"false a frame, AP50 {values['ap50']:.3f}")
        ids = figures.get("identities")
        if ids:
            motion = ids["track_motion"]
            own = ids.get("target_track")
            lines.append(f"{name:9s} through the tracker: IDF1 {ids['idf1']:.3f}, {ids['id_switches']} ID switches, "
                         f"the target's {ids['target_switches']} ({ids['target_switches_per_10_min']:.2f} per 10 min), "
                         f"MOTA {ids['mota']:.3f}; the tracks' own motion off by {motion['speed_rmse']:.3f} m/s, "
                         f"{motion['turn_rmse']:.3f} rad/s (RMSE)")
            if own:
                lines.append(f"          the target's own track took a distractor's detection in "
                             f"{own['frames_misled']} frames of {own['frames']}, in {own['episodes_misled']} of "
                             f"{own['episodes']} episodes")
        if name == "network":
            for path, values in figures.items():
                lines.append(f"network   {Path(path).name}: target distance {values['distance_mae_m']:.3f} m, "
                             f"bearing {values['bearing_mae_deg']:.2f} deg (mean absolute, every pair)")
    if result.free_floor.get("frames"):
        per_bin = " ".join(f"{v:.2f}" for v in result.free_floor["mae_per_bin_m"])
        lines.append(f"free floor: {result.free_floor['mae_m']:.3f} m off (mean absolute) over "
                     f"{result.free_floor['frames']} frames; per bearing, left to right: {per_bin}")
    return "\n".join(lines)
