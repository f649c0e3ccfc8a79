"""The follower's pipeline, with no simulator: a perception record -> the tracker -> the planner on its own map.

One ``Pipeline`` drives the ``detector-follower`` policies in the simulator and the ``Follower`` API
on a robot alike. Each frame it is given a perception record (``perceive``: the robot detector's
robots and free-floor scan, or the truth's for the privileged ablation) and the velocity the
follower drives now; the tracker (tracking/) keeps one track per robot, carried by that motion in
the follower's odometry frame, and the target's track is the one that started on the robot it was
pointed at; the free-floor scans build the map (planning/scan_map.py) in the same frame; the
planner (planning/) drives the best of its rolled-out sequences against the target's and the other
tracks' predicted paths. Until the target has a track it turns on the spot to look for it.
"""

from __future__ import annotations

import copy
import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from deeptrack_cli.configs.sim import CameraConfig, RobotConfig
from deeptrack_cli.control.law import SEARCH_TURN, TargetEstimate, follow
from deeptrack_cli.envs.floor_view import nearest_floor
from deeptrack_cli.envs.free_range import bin_bearings
from deeptrack_cli.envs.limits import FollowerLimits
from deeptrack_cli.perception.record import Perception
from deeptrack_cli.planning.config import PlannerConfig
from deeptrack_cli.planning.planner import Plan, Planner
from deeptrack_cli.planning.scan_map import ScanMap
from deeptrack_cli.planning.scene import Drive, PlanScene
from deeptrack_cli.tracking.config import TargetChoice, TrackerConfig
from deeptrack_cli.tracking.nearest import NearestSighting
from deeptrack_cli.tracking.tracker import Tracker

ROBOT = RobotConfig()  # the follower's own wheels: known to it, not the simulator's truth
NEAR_FLOOR_DOUBT = 0.4  # m beyond the nearest floor seen where a scan's reading is still too poor to clear a kept hit
UNSEEN_HOLD = 0.3  # s unmatched after which the target's track is coasting: the follower does not back off it
PATH_STEP = 0.1  # s between the points of the tracks' predicted paths (the planner's times are whole multiples)
COVER_NEARER = 0.3  # m: a robot seen this much nearer than the target, its box across the target's, covers it ...
COVER_HOLD = 0.5  # s: ... and the target's distance stays in doubt this long after it last did ...
COVER_LONGEST = 3.0  # s: ... for at most this long after its last reading in the clear


def follower_drive(limits: FollowerLimits, robot: RobotConfig = ROBOT) -> Drive:
    """The follower's wheels within ``limits``, at ``robot``'s acceleration and track (a TurtleBot-2's)."""
    return Drive(limits.v_min, limits.v_max, limits.w_max, robot.max_wheel_accel, robot.wheel_separation / 2)


def to_map(pose: np.ndarray, points: np.ndarray) -> np.ndarray:
    """(..., 2) points given in the follower's frame (forward, left) at ``pose`` [x, y, yaw], in the map frame."""
    c, s = math.cos(pose[2]), math.sin(pose[2])
    return np.stack([pose[0] + c * points[..., 0] - s * points[..., 1],
                     pose[1] + s * points[..., 0] + c * points[..., 1]], axis=-1)


def track_estimate(track) -> TargetEstimate:
    """What the follower law drives on, from a track: distance, bearing, heading and speed of its robot."""
    forward, left = track.position()
    return TargetEstimate(math.hypot(forward, left), math.atan2(left, forward), track.heading(), track.speed())


def law_estimate(track, estimate: TargetEstimate, on_sighting: bool) -> TargetEstimate:
    """What the follower law drives on: the track's ``estimate`` (``track_estimate``), or with ``on_sighting`` the
    place of the sighting the track took this frame with the track's heading and speed. A reading that is good on
    its own (the pair network's, within 0.05 m in the empty room) lags nothing, where the track's place lags a
    target that speeds up or turns; the motion comes from the track, as the network's own is poor
    (tracking/track.py)."""
    if not (on_sighting and track.matched and track.last_place is not None):
        return estimate
    forward, left = track.last_place
    return TargetEstimate(math.hypot(forward, left), math.atan2(left, forward), estimate.heading, estimate.speed)


def target_hint(tracker: Tracker) -> np.ndarray:
    """Where the target's track put it at the last frame, [distance, bearing, 1], for a network that takes a target
    hint (``train --target-hint``); zeros while there is no target's track."""
    target = tracker.target
    if target is None:
        return np.zeros(3, np.float32)
    forward, left = target.position()
    return np.array([np.hypot(forward, left), np.arctan2(left, forward), 1.0], np.float32)


def tracked_futures(tracker: Tracker, target, times: np.ndarray, pose: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(T, 2) where the target's track and (K, T, 2) where every other confirmed track will be at the planner's
    ``times``, in the map frame of the follower's ``pose``."""
    others = [track for track in tracker.tracks if track is not target]
    paths = tracker.predict_paths([target, *others], float(times[-1]), PATH_STEP)
    picked = to_map(pose, paths[:, np.rint(times / PATH_STEP).astype(int) - 1])
    return picked[0], picked[1:]


def covered(target, sightings) -> bool:
    """Whether a robot seen this frame stands in front of the target's track's sighting (``COVER_NEARER`` nearer,
    its box across the target's): the detector then reads the half-hidden target too near."""
    if not target.matched or target.last_box is None:
        return False
    x, _, width, _ = target.last_box
    distance = math.hypot(*target.position())
    return any(s.box is not None and s.distance < distance - COVER_NEARER and s.box[0] < x + width
               and x < s.box[0] + s.box[2] for s in sightings)


def lifted(path: np.ndarray, clear_path: np.ndarray, eye: np.ndarray) -> np.ndarray:
    """(T, 2) ``path``'s places, each moved out along its line from ``eye`` (2,) to at least the distance of
    ``clear_path``'s place at the same time (both in the map frame)."""
    rel = path - eye
    distance = np.maximum(np.hypot(rel[:, 0], rel[:, 1]), 1e-9)
    farther = np.hypot(*(clear_path - eye).T)
    return eye + rel * (np.maximum(distance, farther) / distance)[:, None]


@dataclass(frozen=True)
class Ablation:
    """Which parts of the pipeline a follower runs with; all on by default, each off is an ablation: the law without
    the target's velocity (``feed_forward``), each robot the nearest sighting standing still (``filtered``:
    tracking/nearest.py), the tracker's gate opened (``associate``), open floor for the planner (``avoid``)."""

    feed_forward: bool = True
    filtered: bool = True
    associate: bool = True
    avoid: bool = True

    def __post_init__(self) -> None:
        for field in dataclasses.fields(self):
            value = getattr(self, field.name)
            if not isinstance(value, bool):
                raise ValueError(f"{field.name} must be True or False, got {value!r:.40}")

    @property
    def tracker_kind(self) -> type[Tracker]:
        return Tracker if self.filtered else NearestSighting

    def tracker(self, config: TrackerConfig) -> TrackerConfig:
        """``config``, its gate opened wide without association (every pair of a track and a sighting is taken)."""
        return config if self.associate else dataclasses.replace(config, gate=math.inf)


@dataclass(frozen=True)
class Answer:
    """One frame's decision: the command, where the target's track puts it (None: no target yet) and a note."""

    command: np.ndarray  # (2,) (v, w) within the limits
    aim: tuple[float, float] | None  # (forward, left) m
    note: str


class Pipeline:
    """The tracker, the scan map and the planner of one follower (the module's text)."""

    def __init__(self, limits: FollowerLimits, camera: CameraConfig, scan_reach: float, scan_bins: int,
                 planner: PlannerConfig, tracker: TrackerConfig, parts: Ablation = Ablation(),
                 law_on_sighting: bool = False):
        """``camera``: the follower's (its view, and where it sits: how near it sees the floor); ``parts``: which
        parts it runs with (``Ablation``); ``law_on_sighting``: the law's feedback on the place of the target's
        newest sighting (``law_estimate``)."""
        self.tracker_kind, self.law_on_sighting, self.feed_forward = parts.tracker_kind, law_on_sighting, \
            parts.feed_forward
        hfov_deg = camera.hfov_deg
        self.camera = camera
        self.limits, self.tracker_config, self.uses_map = limits, parts.tracker(tracker), parts.avoid
        self.drive = follower_drive(limits)
        self.planner = Planner(self.drive, planner)
        self.half_fov = math.radians(hfov_deg) / 2
        self.bearings = bin_bearings(hfov_deg, scan_bins)
        blind = nearest_floor(camera) + NEAR_FLOOR_DOUBT
        self.map = ScanMap(scan_reach, blind=min(blind, scan_reach / 2))
        self.reset()

    def reset(self, target: TargetChoice | None = None) -> None:
        """Forget every track, the map and the odometry; ``target`` says which robot of the first frame to follow
        (by default the one nearest the image's centre)."""
        self.tracker = self.tracker_kind(self.tracker_config)
        self.tracker.reset(target)
        self.planner.reset()
        self.map.reset()
        self.last_time: float | None = None
        self.out_of_view = 0.0  # s the target's track has been outside the field of view
        self.first_distance: float | None = None  # m, the target's when its track was first there
        self.last_plan: Plan | None = None  # the latest frame's plan (None: it planned none), poses in the map frame
        self.clear: tuple[float, object] | None = None  # (time, copy) of the target's track at its last reading in
        # the clear, while another robot covers it
        self.covered_at = -math.inf  # s, when another robot last covered the target

    def snapshot(self) -> tuple:
        """Everything ``step`` changes, to ``restore`` after a refused call (the tracker and the target's track in
        the clear copied together: the track shares the tracker's odometry)."""
        return (copy.deepcopy((self.tracker, self.clear)), self.map.points.copy(), self.map.times.copy(),
                self.planner.previous, self.planner.field, self.planner.view, self.last_time, self.out_of_view,
                self.first_distance, self.last_plan, self.covered_at)

    def restore(self, saved: tuple) -> None:
        ((self.tracker, self.clear), self.map.points, self.map.times, self.planner.previous, self.planner.field,
         self.planner.view, self.last_time, self.out_of_view, self.first_distance, self.last_plan,
         self.covered_at) = copy.deepcopy(saved[0]), *saved[1:]

    def _doubted(self, target, perception: Perception, now: float):
        """While another robot covers the target (``covered``) and ``COVER_HOLD`` after, for at most
        ``COVER_LONGEST`` after its last reading in the clear: a function of the times (T,) s from now to where its
        track as it was then will be, (T, 2) in the map frame; else None (and the track now is the one in the clear)."""
        if covered(target, perception.robots):
            self.covered_at = now
        if now - self.covered_at > COVER_HOLD:
            if target.matched:
                self.clear = (now, copy.copy(target))
                self.clear[1].state = target.state.copy()
            return None
        if self.clear is None or now - self.clear[0] > COVER_LONGEST:
            return None
        since, ghost = now - self.clear[0], self.clear[1]

        def where(times: np.ndarray) -> np.ndarray:
            steps = np.rint((since + times) / PATH_STEP).astype(int)
            path = self.tracker.predict_paths([ghost], float(steps.max()) * PATH_STEP, PATH_STEP)[0]
            here = np.concatenate([target.odometry.to_follower(ghost.state[:2])[None], path])[steps]
            return to_map(self.tracker.odometry.pose, here)
        return where

    def step(self, perception: Perception, own: np.ndarray, standoff: float | None, distance_band: float,
             lost_seconds: float) -> Answer:
        """The command for this frame's ``perception``, the follower driving ``own`` (v, w) now; the standoff to
        keep (None: the distance the target's track was first at) and the loss rule's band and time (what the
        planner keeps clear of)."""
        now = perception.time
        dt = 0.0 if self.last_time is None else now - self.last_time
        self.last_time = now
        self.last_plan = None
        self.tracker.step(perception, tuple(own), dt)
        pose = self.tracker.odometry.pose  # the own motion integrated since the reset: the map's frame
        if perception.free_floor is not None:
            robots = np.array([track.position() for track in self.tracker.tracks]).reshape(-1, 2)
            sure = [[s.forward, s.left] for s in perception.robots if s.score >= self.tracker_config.high_score]
            self.map.see(pose, perception.free_floor.bearings, perception.free_floor.ranges, now,
                         np.concatenate([robots, perception.places().reshape(-1, 2)]), np.array(sure).reshape(-1, 2))
        target = self.tracker.target
        if target is None:
            return Answer(self.limits.clip(0.0, SEARCH_TURN), None, "looking for the target")
        estimate = track_estimate(target)
        if self.first_distance is None:
            self.first_distance = estimate.distance
        standoff = self.first_distance if standoff is None else standoff
        target_path, others = tracked_futures(self.tracker, target, self.planner.times, pose)
        doubted = self._doubted(target, perception, now)
        if doubted is not None:  # not nearer than its track in the clear would be now
            clear_path = doubted(np.concatenate([[0.0], self.planner.times]))
            target_path = lifted(target_path, clear_path[1:], pose[:2])
            place = lifted(target.state[None, :2], clear_path[:1], pose[:2])
            aim = target.odometry.to_follower(place[0])
            estimate = TargetEstimate(math.hypot(*aim), estimate.bearing, estimate.heading, estimate.speed)
        else:
            aim = target.position()
        coasting = target.since_matched >= UNSEEN_HOLD  # its place is a guess: never back away from it
        self.out_of_view = self.out_of_view + dt if abs(estimate.bearing) > self.half_fov else 0.0
        driven = estimate if doubted is not None else law_estimate(target, estimate, self.law_on_sighting)
        law = self.limits.clip(*follow(driven, standoff, self.feed_forward))
        if coasting:
            law[0] = max(law[0], 0.0)
        scene = PlanScene(pose, own, standoff, distance_band, self.half_fov, target_path, others,
                          self.map.snapshot(pose) if self.uses_map else None, law, self.out_of_view, lost_seconds,
                          near_costs=not coasting)
        plan = self.last_plan = self.planner.plan(scene)
        note = f"d {estimate.distance:.2f} b {math.degrees(estimate.bearing):+.0f} tracks {len(self.tracker.tracks)}"
        return Answer(self.limits.clip(*plan.command), (float(aim[0]), float(aim[1])), note)
