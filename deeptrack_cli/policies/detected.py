"""The follower on the pipeline: the robot detector -> the tracker of every robot -> the planner on its own map.

``detector-follower`` sees only its camera. Each frame the detector (``model/detector.py``) gives
every robot it finds and the free floor ahead as one perception record; the tracker (the
expert's, with the detector's settings: a track is confirmed by three sightings, sightings under
0.2 are not taken) keeps one
track per robot, carried by the follower's own motion; the target's track is the one that starts
on the box the episode points out. The planner is the expert's, on a map the follower builds from
its own free-floor scans in its odometry frame (``planning/scan_map.py``): what separates it from
the expert is perception alone. ``detector-follower-no-map`` plans with no map (open floor): what
the follower's own map is worth.
"""

from __future__ import annotations

import math
import time

import numpy as np

from deeptrack_cli.configs.network import FREE_RANGE_BINS, FREE_RANGE_SCALE
from deeptrack_cli.configs.pipeline import tracker_config
from deeptrack_cli.configs.sim import RobotConfig
from deeptrack_cli.control.law import SEARCH_TURN, follow
from deeptrack_cli.envs.free_range import bin_bearings
from deeptrack_cli.envs.overlay import MarkedBox
from deeptrack_cli.errors import UserInputError
from deeptrack_cli.model.detector import answer, decode, free_floor_ranges
from deeptrack_cli.model.detector_checkpoint import load_detector
from deeptrack_cli.perception.record import FreeFloor, Perception
from deeptrack_cli.planning.planner import Planner, Wheels
from deeptrack_cli.planning.scan_map import ScanMap
from deeptrack_cli.planning.scene import Drive, PlanScene
from deeptrack_cli.policies.base import CONTINUOUS, NO_AIM, Action, Policy, PolicyContext, register
from deeptrack_cli.policies.planned import track_estimate, tracked_futures
from deeptrack_cli.tracking.config import DETECTOR_TRACKER, TargetChoice
from deeptrack_cli.tracking.tracker import Tracker

ROBOT = RobotConfig()  # the follower's own wheels: known to it, not the simulator's truth


@register("detector-follower")
class DetectorFollowerPolicy(Policy):
    modes = frozenset({CONTINUOUS})
    needs_model = True
    uses_map = True

    def __init__(self, context: PolicyContext):
        super().__init__(context)
        self.model, _ = self.load(context)
        self.network_seconds = 0.0
        self._wheels_and_planner(context, self.model.config.free_floor_scale, self.model.config.free_floor_bins)

    def _wheels_and_planner(self, context: PolicyContext, reach: float, bins: int) -> None:
        limits = context.limits
        self.drive = Drive(limits.v_min, limits.v_max, limits.w_max, ROBOT.max_wheel_accel,
                           ROBOT.wheel_separation / 2)
        self.planner = Planner(self.drive, context.planner)
        self.wheels = Wheels(self.drive)
        self.bearings = bin_bearings(context.camera.hfov_deg, bins)
        self.map = ScanMap(reach)

    @classmethod
    def load(cls, context: PolicyContext):
        if not context.model_path:
            raise UserInputError(f"policy {cls.name!r} needs --model with a robot detector (`deeptrack train "
                                 "--preset detector`, or models/detector.pt)")
        model, payload = load_detector(context.model_path)
        camera = context.camera
        if (camera.width, camera.height) != (model.config.width, model.config.height):
            raise UserInputError(f"{context.model_path} reads {model.config.width}x{model.config.height} frames, the "
                                 f"run's camera gives {camera.width}x{camera.height}; run with --image-size "
                                 f"{model.config.width}x{model.config.height}")
        return model, payload

    @classmethod
    def check_setup(cls, context: PolicyContext) -> None:
        cls.load(context)

    def reset(self) -> None:
        self.tracker = Tracker(tracker_config(self.context.tracker, DETECTOR_TRACKER))
        box = self.context.target_box
        self.tracker.reset(None if box is None else TargetChoice(box=box))
        self.planner.reset()
        self.wheels.reset()
        self.map.reset()
        self.last_time: float | None = None
        self.out_of_view = 0.0
        self.perception: Perception | None = None
        self.previous: np.ndarray | None = None

    def perceive(self, observation, info, now: float) -> Perception:
        """This frame's record from the detector (the frame and, for a two-frame detector, the one before it)."""
        image = observation["image"]
        started = time.perf_counter()
        if self.model.config.frames == 2:
            images = np.concatenate([image, image if self.previous is None else self.previous], axis=2)
        else:
            images = image
        outputs = answer(self.model, images[None])
        self.network_seconds += time.perf_counter() - started
        self.previous = image
        robots = decode(outputs, self.model.config, threshold=self.tracker.config.low_score)[0]
        floor = FreeFloor(self.bearings, free_floor_ranges(outputs, self.model.config)[0])
        return Perception(now, robots, floor)

    def act(self, observation, info) -> Action:
        now = float(observation["time"][0])
        dt = 0.0 if self.last_time is None else now - self.last_time
        self.last_time = now
        own = self.wheels.advance(observation["own_velocity"], 1.0 / self.context.camera_hz)
        self.perception = self.perceive(observation, info, now)
        self.tracker.step(self.perception, tuple(own), dt)
        pose = self.tracker.odometry.pose  # the own motion integrated since the episode began: the map's frame
        self.map.see(pose, self.perception.free_floor.bearings, self.perception.free_floor.ranges, now)
        target = self.tracker.target
        if target is None:
            return Action(self.limited(0.0, SEARCH_TURN), aim=NO_AIM, note="looking for the target")
        estimate = track_estimate(target)
        half_fov = math.radians(self.context.camera.hfov_deg) / 2
        self.out_of_view = self.out_of_view + dt if abs(estimate.bearing) > half_fov else 0.0
        law = self.limited(*follow(estimate, self.context.standoff, True))
        target_path, others = tracked_futures(self.tracker, target, self.planner.times, pose)
        scene = PlanScene(pose, own, self.context.standoff, self.context.distance_band, half_fov, target_path,
                          others, self.map.snapshot(pose) if self.uses_map else None, law, self.out_of_view,
                          self.context.lost_seconds)
        plan = self.planner.plan(scene)
        note = f"d {estimate.distance:.2f} b {math.degrees(estimate.bearing):+.0f} tracks {len(self.tracker.tracks)}"
        forward, left = target.position()
        return Action(self.limited(*plan.command), aim=(float(forward), float(left)), note=note)

    def video_marks(self) -> tuple[MarkedBox, ...]:
        """Every robot the detector found this frame; the one nearest the target's track, when it took one, thick."""
        if self.perception is None or not self.perception.robots:
            return ()
        target = self.tracker.target
        taken = -1
        if target is not None and target.matched:
            taken = int(np.argmin(np.hypot(*(self.perception.places() - target.position()).T)))
        return tuple(MarkedBox(tuple(float(v) for v in s.box), "target" if k == taken else "other",
                               followed=k == taken) for k, s in enumerate(self.perception.robots) if s.box is not None)


@register("detector-follower-no-map")
class DetectorFollowerWithoutMap(DetectorFollowerPolicy):
    uses_map = False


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

    def perceive(self, observation, info, now: float) -> Perception:
        truth = info["perception"]
        floor = truth.free_floor or FreeFloor(self.bearings, np.full(len(self.bearings), FREE_RANGE_SCALE))
        return Perception(now, truth.robots, floor)
