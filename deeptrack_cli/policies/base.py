"""The one policy contract: every policy, in either mode, answers the environment's observation.

A policy is made once per run with a ``PolicyContext`` (fixed for an episode: the camera, the
class table, the rates, the standoff asked for) and then, episode after episode, ``reset()``
and ``act(observation, info)`` once per environment step. ``observation`` is what the
follower's own sensors give (``deeptrack_cli.envs``: the camera image, or the pair [I1, I2] in
stop-and-go, the last commanded velocity, the frame's time); ``info`` is the simulator's
truth, which only a policy marked ``privileged`` may read (the experts and the oracle:
ceilings, never vision baselines). A policy names the modes it runs in. A new policy is a new
module in this folder that registers itself with ``@register(name)``.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from deeptrack_cli.configs.sim import CameraConfig
from deeptrack_cli.domain.classes import nearest_class
from deeptrack_cli.envs.limits import FollowerLimits
from deeptrack_cli.envs.overlay import MarkedBox
from deeptrack_cli.formats import CONTINUOUS, STOP_AND_GO
from deeptrack_cli.policies.registry import Registry

if TYPE_CHECKING:  # for the hint alone: the contract loads without the simulator's modules
    from deeptrack_cli.envs.follow_spec import FollowSpec
    from deeptrack_cli.envs.stop_and_go import PairSpec

NO_AIM = (math.nan, math.nan)  # Action.aim of a policy that says where it aims, at a frame it follows nothing


def aim_at(distance: float, bearing: float) -> tuple[float, float]:
    """Action.aim of a robot at ``distance`` m and ``bearing`` rad (positive left): (forward, left) m."""
    return distance * math.cos(bearing), distance * math.sin(bearing)


@dataclass(frozen=True)
class PolicyContext:
    """Fixed for an episode; ``standoff`` and ``start_distance`` change from one episode to the next."""

    mode: str  # 'stop-and-go' or 'continuous'
    camera: CameraConfig
    classes: np.ndarray  # (K, 2) the dataset's velocity classes
    step_seconds: float  # s, the dataset's step: how far apart its two frames were
    model_path: str | None = None
    detector_path: str | None = None  # continuous: the robot detector's checkpoint (None: ``model_path``)
    camera_hz: int = 0  # continuous: camera and controller rate
    standoff: float | None = None  # continuous: m, the distance to keep (a set-point every follower is given)
    limits: FollowerLimits | None = None  # continuous: what the follower may be sent
    distance_band: float = 0.75  # continuous: the target is lost when |d - standoff| > band * standoff
    lost_seconds: float = 2.0  # continuous: ... or when it has been out of view longer than this
    # continuous: (x, y, w, h) px of the target in the episode's first frame (which robot to follow); None: not shown
    target_box: tuple[float, float, float, float] | None = None
    planner: str = ""  # continuous: the run's planner settings, KEY=VALUE,... over the policy's own planner defaults
    tracker: str = ""  # continuous: the run's tracker settings, KEY=VALUE,... over the policy's own tracker defaults
    start_distance: float = 0.0  # stop-and-go: m, target from follower at the start
    v_range: tuple[float, float] = (0.0, 0.0)  # stop-and-go: the class ranges that bound an answer
    w_range: tuple[float, float] = (0.0, 0.0)

    def replace(self, **changes) -> PolicyContext:
        return dataclasses.replace(self, **changes)


def policy_context(spec: PairSpec | FollowSpec, model_path: str | None = None, planner: str = "",
                   tracker: str = "", standoff: float | None = None, detector_path: str | None = None
                   ) -> PolicyContext:
    """What a policy of ``spec``'s world is made with, from the attributes both modes' specs share: `track`, the
    collections and their drivers all build it here. ``rollout`` sets each episode's set-point (``world.task``)."""
    return PolicyContext(mode=spec.mode, camera=spec.camera, classes=spec.classes, step_seconds=spec.step_seconds,
                         model_path=model_path, detector_path=detector_path, camera_hz=spec.camera_hz,
                         standoff=standoff, limits=spec.limits,
                         distance_band=spec.distance_band, lost_seconds=spec.lost_seconds, planner=planner,
                         tracker=tracker, v_range=spec.v_range, w_range=spec.w_range)


@dataclass(frozen=True)
class Truth:
    """The simulator's ground truth of one step, read from the environment's ``info``."""

    distance: float  # m, base centre to base centre
    bearing: float  # rad, of the target in the follower's frame, positive to the left
    heading: float  # rad, the target's heading relative to the follower's
    target_velocity: np.ndarray  # (2,) the target's commanded [v, w]

    @classmethod
    def of(cls, info: dict[str, Any]) -> Truth:
        return cls(info["distance_m"], info["bearing_rad"], info["relative_heading_rad"], info["target_velocity"])


@dataclass(frozen=True)
class Action:
    velocity: np.ndarray  # (2,) [v, w] for the follower
    predicted_class: int | None = None  # classifier policies: the class answered
    note: str = ""  # what it read (a class, an estimate), drawn on the video
    # continuous: (forward, left) m in the follower's base frame, where the policy takes the robot it
    # follows to be at this frame (the mislead figure scores the robot nearest it: track/modes/
    # field_metrics.py); NO_AIM while it follows nothing (searching); None: the policy does not say
    aim: tuple[float, float] | None = None


class Policy:
    """Base class: ``reset`` at each episode start, ``act`` once per environment step."""

    name = "policy"
    modes: frozenset[str] = frozenset({STOP_AND_GO, CONTINUOUS})
    privileged = False  # reads the simulator's truth from ``info``
    is_classifier = False  # its answers are classes, so a per-step accuracy exists
    network_seconds = 0.0  # time spent in a network, summed over calls
    # (x, y, w, h) px of the detection the policy follows at the current frame, if it says (a policy that
    # associates its readings with one robot sets it in act); videos mark it (``video_marks``)
    followed_box: tuple[float, float, float, float] | None = None

    @classmethod
    def check_setup(cls, context: PolicyContext) -> None:
        """Raise a UserInputError when the run cannot make this policy (before any work is done)."""

    def __init__(self, context: PolicyContext):
        self.context = context

    def reset(self) -> None:
        """Forget the previous episode."""

    def act(self, observation: dict[str, np.ndarray], info: dict[str, Any]) -> Action:
        raise NotImplementedError

    def video_marks(self) -> tuple[MarkedBox, ...]:
        """Boxes to draw on the video of the current frame beside every robot the detector finds; the hook a
        policy overrides to show more (its candidates, their scores). By default the detection it follows,
        when it sets ``followed_box``; none otherwise."""
        if self.followed_box is None:
            return ()
        return (MarkedBox(tuple(float(v) for v in self.followed_box), "followed", followed=True),)

    def video_path(self) -> np.ndarray | None:
        """The path the policy planned at the current frame, (N, 2) px of the camera frame where it lies on the
        floor (``envs.floor_view.floor_pixels``: NaN rows for points the frame does not show), drawn on the video
        as a line; the hook a planning policy overrides. None by default: nothing drawn."""
        return None

    def class_action(self, velocity: np.ndarray) -> Action:
        """The nearest class of ``velocity``, as the follower would be sent it."""
        k = int(nearest_class(self.context.classes, velocity)[0])
        return Action(np.asarray(self.context.classes[k], dtype=np.float64), k)

    def limited(self, v: float, w: float) -> np.ndarray:
        """(v, w) within the follower's limits (in stop-and-go the robot's top speeds, ``envs.limits.top_speeds``)."""
        return self.context.limits.clip(v, w)


REGISTRY = Registry()
register = REGISTRY.register
