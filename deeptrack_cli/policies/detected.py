"""The follower on the pipeline: the robot detector -> the tracker of every robot -> the planner on its own map.

``detector-follower`` sees only its camera. Each frame the detector (``model/detector.py``) gives
every robot it finds and the free floor ahead as one perception record; the pipeline
(``deeptrack_cli/pipeline.py``, the same one the ``Follower`` API runs on a robot) tracks every robot
with the detector's settings (a track is confirmed by three sightings, sightings under 0.2 are not
taken), carried by the follower's own motion, the target's track starting on the box the episode
points out, and plans with the expert's planner on a map the follower builds from its own
free-floor scans in its odometry frame (``planning/scan_map.py``): what separates it from the
expert is perception alone. ``detector-follower-no-map`` plans with no map (open floor): what the
follower's own map is worth; ``detector-follower-no-tracker`` takes each robot to be the detection
nearest where it was last seen, standing still (no motion model, no assignment, no coasting): what
the tracker is worth; ``detector-follower-true-perception`` runs on the truth's record: what a
perfect detector would give.
"""

from __future__ import annotations

import time

import numpy as np

from deeptrack_cli.configs.network import FREE_RANGE_BINS, FREE_RANGE_SCALE
from deeptrack_cli.configs.pipeline import planner_config, stored_pipeline, tracker_config
from deeptrack_cli.detector_perception import DetectorPerceiver
from deeptrack_cli.envs.overlay import MarkedBox
from deeptrack_cli.errors import UserInputError
from deeptrack_cli.model.detector_checkpoint import load_detector
from deeptrack_cli.perception.record import FreeFloor, Perception
from deeptrack_cli.pipeline import Ablation, Pipeline
from deeptrack_cli.planning.config import DETECTOR_PLANNER, PlannerConfig
from deeptrack_cli.planning.planner import Wheels
from deeptrack_cli.policies.base import CONTINUOUS, NO_AIM, Action, Policy, PolicyContext, register
from deeptrack_cli.policies.tracked_video import path_pixels, track_marks
from deeptrack_cli.tracking.config import DETECTOR_TRACKER, TargetChoice, TrackerConfig


@register("detector-follower")
class DetectorFollowerPolicy(Policy):
    modes = frozenset({CONTINUOUS})
    needs_model = True
    parts = Ablation()  # every part of the pipeline (a subclass's ablation switches one off)
    law_on_sighting = False  # the law's feedback on the track's place (the detector's own are coarser)

    def __init__(self, context: PolicyContext):
        super().__init__(context)
        model, payload = self.load(context)
        self.network_seconds = 0.0
        self._wheels_and_planner(context, model.config.free_floor_scale, model.config.free_floor_bins,
                                 stored_pipeline(payload, str(context.detector_path or context.model_path)))
        self.perceiver = DetectorPerceiver(model, self.bearings, self.tracker.config.low_score)

    def _wheels_and_planner(self, context: PolicyContext, reach: float, bins: int,
                            stored: tuple[PlannerConfig, TrackerConfig] = (DETECTOR_PLANNER, DETECTOR_TRACKER)
                            ) -> None:
        """The pipeline with ``stored`` (the checkpoint's planner and tracker) under the run's --planner, --tracker."""
        self.pipeline = Pipeline(context.limits, context.camera, reach, bins,
                                 planner_config(context.planner, stored[0]),
                                 tracker_config(context.tracker, stored[1]), self.parts,
                                 self.law_on_sighting)
        self.wheels = Wheels(self.pipeline.drive)
        self.bearings = self.pipeline.bearings

    @property
    def tracker(self):
        return self.pipeline.tracker

    @property
    def map(self):
        return self.pipeline.map

    @property
    def planner(self):
        return self.pipeline.planner

    @classmethod
    def load(cls, context: PolicyContext):
        path = context.detector_path or context.model_path
        if not path:
            raise UserInputError(f"policy {cls.name!r} needs --detector (or --model) with a robot detector "
                                 "(`deeptrack train --preset detector`, or models/detector.pt)")
        model, payload = load_detector(path)
        camera = context.camera
        if (camera.width, camera.height) != (model.config.width, model.config.height):
            raise UserInputError(f"{path} reads {model.config.width}x{model.config.height} frames, the "
                                 f"run's camera gives {camera.width}x{camera.height}; run with --image-size "
                                 f"{model.config.width}x{model.config.height}")
        return model, payload

    @classmethod
    def check_setup(cls, context: PolicyContext) -> None:
        cls.load(context)

    def reset(self) -> None:
        self.pipeline.reset(self.target_choice())
        if self.perceiver is not None:
            self.perceiver.reset()
        self.wheels.reset()
        self.perception: Perception | None = None

    def target_choice(self) -> TargetChoice | None:
        """Which robot of the first frame the target's track starts on: the one the episode's box points out."""
        box = self.context.target_box
        return None if box is None else TargetChoice(box=box)

    def perceive(self, observation, info, now: float) -> Perception | None:
        """This frame's record from the detector (the frame and, for a two-frame detector, the one before it)."""
        started = time.perf_counter()
        record = self.perceiver.perceive(observation["image"], now, observation["own_velocity"])
        self.network_seconds += time.perf_counter() - started
        return record

    def act(self, observation, info) -> Action:
        now = float(observation["time"][0])
        own = self.wheels.advance(observation["own_velocity"], 1.0 / self.context.camera_hz)
        perception = self.perceive(observation, info, now)
        if perception is None:  # a perceiver that needs more frames first
            return Action(np.zeros(2), aim=NO_AIM, note="waiting for frames")
        self.perception = perception
        context = self.context
        decided = self.pipeline.step(perception, own, context.standoff, context.distance_band, context.lost_seconds)
        return Action(decided.command, aim=NO_AIM if decided.aim is None else decided.aim, note=decided.note)

    def video_marks(self) -> tuple[MarkedBox, ...]:
        """Every confirmed track by its id, the target's thick (``tracked_video.track_marks``)."""
        return track_marks(self.tracker, self.context.camera)

    def video_path(self) -> np.ndarray | None:
        """The planner's chosen path of this frame on the floor (its poses in the odometry frame)."""
        return path_pixels(self.pipeline.last_plan, self.tracker.odometry.pose, self.context.camera)


@register("detector-follower-no-map")
class DetectorFollowerWithoutMap(DetectorFollowerPolicy):
    parts = Ablation(avoid=False)


@register("detector-follower-no-tracker")
class DetectorFollowerWithoutTracker(DetectorFollowerPolicy):
    """Each robot the detection nearest where it was last seen, standing still (tracking/nearest.py)."""

    parts = Ablation(filtered=False)


@register("detector-follower-true-perception")
class DetectorFollowerOnTruth(DetectorFollowerPolicy):
    """The same follower on the truth's perception record (every robot in view, the true free-floor scan) in
    place of the detector's: what perfect perception would give it, with its own odometry and map."""

    privileged = True
    needs_model = False

    @classmethod
    def load(cls, context: PolicyContext):
        return None, {}

    def __init__(self, context: PolicyContext):
        Policy.__init__(self, context)
        self.network_seconds = 0.0
        self._wheels_and_planner(context, FREE_RANGE_SCALE, FREE_RANGE_BINS)
        self.perceiver = None  # the truth's record is read from the frame's info

    def perceive(self, observation, info, now: float) -> Perception:
        truth = info["perception"]
        floor = truth.free_floor or FreeFloor(self.bearings, np.full(len(self.bearings), FREE_RANGE_SCALE))
        return Perception(now, truth.robots, floor)
