"""The pipeline follower as a library a robot can call: frames in, (v, w) out, with a robot detector.

    from deeptrack_cli import Follower
    follower = Follower.load("models/detector.pt")      # a detector checkpoint: this follower
    v, w = follower.act(rgb_frame, t, own_velocity=(v_now, w_now))

Each frame the detector (``model/detector.py``) finds every robot and the free floor; the
pipeline (``pipeline.py``) tracks every robot in the follower's odometry frame, carried by the
``own_velocity`` the robot reports, follows the track that started on the robot it was pointed
at (``target``: a box in the first frame or a bearing; by default the robot nearest the image's
centre) and plans its command with the expert's planner on a map of its own free-floor scans.
No simulator is involved.

``act`` keeps the contract of the pair network's ``Follower`` (``follower.py``): a frame of any
size (resized to the detector's, which must share the camera's field of view), a time later than
the last, an own velocity of two finite numbers; a bad call raises one ``ValueError`` naming
the problem and leaves the follower exactly as it was.
"""

from __future__ import annotations

import math
import time
from pathlib import Path

import cv2
import numpy as np

from deeptrack_cli.configs.pipeline import stored_pipeline
from deeptrack_cli.configs.sim import CameraConfig
from deeptrack_cli.configs.track import FOLLOWER_V_RANGE, FOLLOWER_W_MAX
from deeptrack_cli.envs.limits import FollowerLimits
from deeptrack_cli.follower_inputs import checked_own_velocity, checked_rgb, checked_standoff, checked_time
from deeptrack_cli.model.detector import RobotDetector
from deeptrack_cli.model.detector_checkpoint import load_detector
from deeptrack_cli.pipeline import Pipeline, detected
from deeptrack_cli.planning.config import DETECTOR_PLANNER, PlannerConfig
from deeptrack_cli.tracking.config import DETECTOR_TRACKER, TargetChoice, TrackerConfig

DISTANCE_BAND = 0.75  # share of the standoff the distance may stray (the loss rule the planner keeps clear of)
LOST_SECONDS = 2.0  # s out of view the planner treats as losing the target


class PipelineFollower:
    """A robot detector, the tracker of every robot and the planner on its own map (the module's text)."""

    def __init__(self, model: RobotDetector, standoff: float | None = None, uses_map: bool = True,
                 planner: PlannerConfig = DETECTOR_PLANNER, tracker: TrackerConfig = DETECTOR_TRACKER,
                 limits: FollowerLimits = FollowerLimits(*FOLLOWER_V_RANGE, FOLLOWER_W_MAX)):
        self.model = model
        self.standoff = checked_standoff(standoff)
        config = model.config
        self.size = (config.width, config.height)
        camera = CameraConfig(width=config.width, height=config.height, hfov_deg=config.hfov_deg)
        self.pipeline = Pipeline(limits, camera, config.free_floor_scale, config.free_floor_bins, planner, tracker,
                                 uses_map)
        self.reset()

    @classmethod
    def load(cls, path: str | Path, standoff: float | None = None, uses_map: bool = True) -> PipelineFollower:
        """The follower on the detector in checkpoint ``path`` (`deeptrack train --preset detector`), with the
        planner's and the tracker's settings the checkpoint keeps (else the detector follower's defaults);
        ``uses_map=False`` plans on open floor."""
        if not isinstance(uses_map, bool):
            raise ValueError(f"uses_map must be True or False, got {uses_map!r:.40}")
        model, payload = load_detector(path)
        planner, tracker = stored_pipeline(payload, str(path))
        return cls(model, standoff, uses_map, planner, tracker)

    def reset(self, target: TargetChoice | None = None) -> None:
        """Forget every track, the map and the time (a new episode); ``target`` picks the robot to follow: a bearing,
        or a box in px of the detector's frame (``size``: frames of another size are resized to it first)."""
        if target is not None:
            if not isinstance(target, TargetChoice):
                raise ValueError(f"target must be a TargetChoice (a box or a bearing), got {type(target).__name__}")
            target.check(*self.size, self.model.config.hfov_deg)
        self.pipeline.reset(target)
        self.previous: np.ndarray | None = None  # the last frame, for a two-frame detector
        self.last_answer = None  # the pipeline's last ``Answer`` (its aim and note, for a video)
        self.last_seconds = (0.0, 0.0)  # s the last call spent perceiving, and tracking and planning

    @property
    def tracker(self):
        return self.pipeline.tracker

    @property
    def last_time(self) -> float | None:
        """s, the last frame's time (the pipeline's clock, put back with it when a call is refused)."""
        return self.pipeline.last_time

    def act(self, frame: np.ndarray, t: float, own_velocity=(0.0, 0.0)) -> tuple[float, float]:
        """(v, w) to send now for the RGB ``frame`` taken at ``t`` s, the robot driving ``own_velocity`` [v, w]."""
        image = self._resized(checked_rgb(frame))
        t = checked_time(t, self.last_time)
        own = checked_own_velocity(own_velocity)
        saved = self.pipeline.snapshot()
        try:
            started = time.perf_counter()
            perception = detected(self.model, image, self.previous, t, self.tracker.config.low_score,
                                  self.pipeline.bearings)
            perceived = time.perf_counter()
            answer = self.pipeline.step(perception, own, self.standoff, DISTANCE_BAND, LOST_SECONDS)
            seconds = (perceived - started, time.perf_counter() - perceived)
            v, w = (float(value) for value in answer.command)
            if not (math.isfinite(v) and math.isfinite(w)):
                raise ValueError(f"the frame at t={t} led to a non-finite command (own_velocity {own.tolist()}); "
                                 "nothing was changed: check the odometry and the clock")
        except BaseException:
            self.pipeline.restore(saved)
            raise
        self.previous, self.last_answer, self.last_seconds = image, answer, seconds
        return v, w

    def _resized(self, frame: np.ndarray) -> np.ndarray:
        """The frame at the detector's size (its own copy: the caller may reuse its buffer)."""
        if (frame.shape[1], frame.shape[0]) == self.size:
            return frame.copy()
        if min(frame.shape[:2]) < 2:
            raise ValueError(f"frame of shape {frame.shape} is too small; send the camera's frame, at least 2x2")
        return cv2.resize(frame, self.size, interpolation=cv2.INTER_AREA)
