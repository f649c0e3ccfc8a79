"""What a policy that tracks every robot and plans draws on its video: each track by its identity, and its path.

The expert (planned.py) and the ``detector-follower`` policies (detected.py) keep a tracker of every
robot (``tracking/``) and plan on the target's track; their ``video_marks`` and ``video_path`` are
drawn from here, so both show the same things in the same way. A track that took a sighting this
frame is drawn on that sighting's box; one that took none (coasting on its prediction) as a dashed
box where a robot at its predicted place would show, so a viewer sees it is carried, not seen.
"""

from __future__ import annotations

import numpy as np

from deeptrack_cli.configs.sim import CameraConfig
from deeptrack_cli.domain.frames import to_frame
from deeptrack_cli.envs.floor_view import floor_pixels, robot_box
from deeptrack_cli.envs.overlay import TRACKED, MarkedBox
from deeptrack_cli.planning.planner import Plan
from deeptrack_cli.tracking.track import Track
from deeptrack_cli.tracking.tracker import Tracker


def track_label(track: Track, target: bool) -> str:
    return f"target #{track.id}" if target else f"#{track.id}"


def track_marks(tracker: Tracker, camera: CameraConfig) -> tuple[MarkedBox, ...]:
    """Every confirmed track labelled with its id, the target's thick and labelled 'target #id' (drawn last, on
    top); a track whose box would lie outside the frame (out of view, or behind the camera) is left out."""
    target = tracker.target
    marks = []
    for track in sorted(tracker.tracks, key=lambda track: track is target):
        seen = track.matched and track.last_box is not None
        box = track.last_box if seen else robot_box(*(float(v) for v in track.position()), camera)
        if box is None:
            continue
        is_target = track is target
        marks.append(MarkedBox(tuple(float(v) for v in box), track_label(track, is_target), followed=is_target,
                               dashed=not track.matched, color=None if is_target else TRACKED))
    return tuple(marks)


def path_pixels(plan: Plan | None, pose: np.ndarray, camera: CameraConfig) -> np.ndarray | None:
    """The plan's path on the floor, (T, 2) px of the camera frame (NaN rows where the frame does not show it);
    ``pose`` is the follower's [x, y, yaw] in the frame the plan's poses are given in (the odometry frame, or the
    world's). None without a plan."""
    if plan is None:
        return None
    return floor_pixels(to_frame(np.asarray(pose, dtype=np.float64), np.asarray(plan.path)[:, :2]), camera)
