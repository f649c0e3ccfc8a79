"""The expert, and every follower that drives by the planner (``planning/``): the pipeline and its ablations.

``expert`` is the pipeline on the simulator's truth: the truth's perception record
(every robot whose own pixels are in the frame) -> the tracker of every robot (``tracking/``)
-> the planner on the room's map, the target's track and the other tracks. It knows only what
its camera shows, perfectly: a robot hidden behind an obstacle is coasted by its track, one that
never came into view is unknown. The learned follower runs the same tracker and planner on its
own perception record and its own map, so the gap between them is perception alone.
``planner-oracle`` plans on the whole truth: the target's and every other robot's pose and
command (predicted along their turns), and the room. ``planner-target-only`` plans on the
target's truth alone, with no map and no other robots: what the map and the other robots are
worth to the planner. In the empty world there is nothing to plan round, and every one of them
drives the follower law (``control/law.py``) on the truth, as the expert always has there.
``pose-feedback`` is the expert with the law's feedback only, v = k_d (d - d*), w = k_b b (no
velocity feed-forward): what the target's velocity adds (``copy``, in copy.py, sends the
target's velocity alone).
"""

from __future__ import annotations

import math

import numpy as np

from deeptrack_cli.configs.pipeline import planner_config, tracker_config
from deeptrack_cli.control.law import SEARCH_TURN, TargetEstimate, follow
from deeptrack_cli.envs.overlay import MarkedBox
from deeptrack_cli.pipeline import follower_drive, track_estimate, tracked_futures
from deeptrack_cli.planning.planner import Plan, Planner, Wheels, turn_path
from deeptrack_cli.planning.scene import PlanScene
from deeptrack_cli.policies.base import CONTINUOUS, NO_AIM, Action, Policy, PolicyContext, Truth, aim_at, register
from deeptrack_cli.policies.tracked_video import path_pixels, track_marks
from deeptrack_cli.tracking.config import TargetChoice, TrackerConfig
from deeptrack_cli.tracking.tracker import Tracker

TURN_FADE = 2.0  # s: a robot's predicted turn rate fades as exp(-t / TURN_FADE)


def truth_estimate(truth: Truth) -> TargetEstimate:
    return TargetEstimate(truth.distance, truth.bearing, truth.heading, float(truth.target_velocity[0]))


class PlannedPolicy(Policy):
    modes = frozenset({CONTINUOUS})
    privileged = True
    uses_map = True
    uses_others = True
    feed_forward = True  # the law's velocity feed-forward

    def __init__(self, context: PolicyContext):
        super().__init__(context)
        self.config = planner_config(context.planner)
        self.planner: Planner | None = None
        self.last_plan: Plan | None = None
        self.plan_pose: np.ndarray | None = None  # the follower's true pose the last plan was made from

    def reset(self) -> None:
        if self.planner is not None:
            self.planner.reset()
            self.wheels.reset()
        self.last_plan, self.plan_pose = None, None
        self.out_of_view = 0.0  # s the target has been outside the field of view (as the follower reckons it)

    def count_out_of_view(self, bearing: float) -> float:
        """The time the target has been out of the field of view, with this frame's bearing of it."""
        out = abs(bearing) > math.radians(self.context.camera.hfov_deg) / 2
        self.out_of_view = self.out_of_view + 1.0 / self.context.camera_hz if out else 0.0
        return self.out_of_view

    def _planner(self, info) -> Planner:
        if self.planner is None:
            drive = follower_drive(self.context.limits, info["robot"])
            self.planner = Planner(drive, self.config)
            self.wheels = Wheels(drive)
        return self.planner

    def driven(self, observation) -> np.ndarray:
        """The velocity the wheels drive at this frame (the last command, ramped: ``Wheels``)."""
        return self.wheels.advance(observation["own_velocity"], 1.0 / self.context.camera_hz)

    def video_path(self) -> np.ndarray | None:
        """The planner's chosen path of this frame on the floor (its poses in the world frame, as the truth's)."""
        return path_pixels(self.last_plan, self.plan_pose, self.context.camera)

    def act(self, observation, info) -> Action:
        self.last_plan = None
        truth = Truth.of(info)
        aim = aim_at(truth.distance, truth.bearing)
        law = self.limited(*follow(truth_estimate(truth), self.context.standoff, self.feed_forward))
        if info["world"].relocates:  # an endless room: nothing to plan round, the law on the truth
            return Action(law, aim=aim)
        planner = self._planner(info)
        pose = np.asarray(info["follower_pose"], dtype=np.float64)
        target = np.asarray(info["target_pose"], dtype=np.float64)
        v, w = info["driving"][0]
        others = np.zeros((0, len(planner.times), 2))
        if self.uses_others:
            others = np.array([turn_path(p[:2], p[2], dv, dw, planner.times, TURN_FADE)
                               for p, (dv, dw) in zip(info["distractor_poses"], info["driving"][1:], strict=True)
                               ]).reshape(-1, len(planner.times), 2)
        scene = PlanScene(pose, self.driven(observation), self.context.standoff,
                          self.context.distance_band, math.radians(self.context.camera.hfov_deg) / 2,
                          turn_path(target[:2], target[2], v, w, planner.times, TURN_FADE), others,
                          info["room"] if self.uses_map else None, law, self.count_out_of_view(truth.bearing),
                          self.context.lost_seconds)
        self.last_plan, self.plan_pose = planner.plan(scene), pose
        return Action(self.limited(*self.last_plan.command), aim=aim)


# the expert's tracker: the truth's sightings are never false, so a track is confirmed by its first, and the
# target's is kept 30 s unseen (the tracker's own defaults are a detector's); a run's --tracker goes over these
EXPERT_TRACKER = TrackerConfig(confirm_hits=1, target_end_after_seconds=30.0)


@register("expert")
class ExpertPolicy(PlannedPolicy):
    """truth perception -> tracker -> planner (the module's text)."""

    def reset(self) -> None:
        super().reset()
        self.tracker = Tracker(tracker_config(self.context.tracker, EXPERT_TRACKER))
        box = self.context.target_box
        choice = None if box is None else TargetChoice(box=box)
        if choice is not None:
            camera = self.context.camera
            choice.check(camera.width, camera.height, camera.hfov_deg)
        self.tracker.reset(choice)
        self.last_time: float | None = None

    def video_marks(self) -> tuple[MarkedBox, ...]:
        """Every confirmed track by its id, the target's thick (``tracked_video.track_marks``)."""
        return track_marks(self.tracker, self.context.camera)

    def act(self, observation, info) -> Action:
        self.last_plan = None
        if info["world"].relocates:  # nothing to plan round: the law on the truth, as the expert always drove there
            return super().act(observation, info)
        perception = info["perception"]
        dt = 0.0 if self.last_time is None else perception.time - self.last_time
        planner = self._planner(info)
        own = self.driven(observation)
        self.tracker.step(perception, tuple(own), dt)
        self.last_time = perception.time
        target = self.tracker.target
        if target is None:  # never seen (or its track ended): turn on the spot to look for it
            return Action(self.limited(0.0, SEARCH_TURN), aim=NO_AIM)
        pose = np.asarray(info["follower_pose"], dtype=np.float64)
        target_path, others = tracked_futures(self.tracker, target, planner.times, pose)
        estimate = track_estimate(target)
        law = self.limited(*follow(estimate, self.context.standoff, self.feed_forward))
        scene = PlanScene(pose, own, self.context.standoff, self.context.distance_band,
                          math.radians(self.context.camera.hfov_deg) / 2, target_path, others, info["room"], law,
                          self.count_out_of_view(estimate.bearing), self.context.lost_seconds)
        forward, left = target.position()
        self.last_plan, self.plan_pose = planner.plan(scene), pose
        return Action(self.limited(*self.last_plan.command), aim=(float(forward), float(left)))


@register("planner-oracle")
class PlannerOraclePolicy(PlannedPolicy):
    pass


@register("planner-target-only")
class PlannerTargetOnlyPolicy(PlannedPolicy):
    uses_map = False
    uses_others = False


@register("pose-feedback")
class PoseFeedbackPolicy(ExpertPolicy):
    feed_forward = False
