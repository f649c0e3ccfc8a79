"""`deeptrack/StopAndGo-v0`: the paper's protocol (its Figure 6) as a gymnasium environment.

One step is one protocol step. The observation holds the pair: ``image`` is [I1, I2]
(2 x H x W x 3 uint8), the follower's frame before and after the target drove one step while
the follower stood still, beside ``own_velocity`` (the follower's last command) and ``time``.
The action is the follower's (v, w) for step 4 — a class policy sends its class's velocity —
within the robot's top speeds (a command outside is clipped). Then the next step's target
half runs and its pair is observed.

``reset(seed=s, options={"episode": k})`` draws episode k of seed s exactly as `deeptrack
track --mode stop-and-go --seed s` does: the placement, the follower's start and the target's
commands; ``options`` may also set any of them (``placement``, ``start``, ``commands``).

The reward is AD-VAT's, as `track`'s table sums it: max(1 - |rho - rho*| / rho* -
|theta - theta*| / (fov / 2), -1) at the end of each step, theta measured from the start
bearing; 0 once lost (the table counts a lost step as -1). ``terminated``: the target is
lost ('out of view' in I2, whereupon the follower is sent nothing, or 'distance' once the
follower answered); ``truncated``: the commands are used up.
When the pair nears a wall both robots are moved together to a free spot by one rigid
transform: their relative pose is untouched, and the stored paths are unrolled.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from operator import attrgetter
from typing import Any, ClassVar

import gymnasium as gym
import numpy as np

from deeptrack_cli.configs.collect import CollectConfig
from deeptrack_cli.configs.track import TrackConfig
from deeptrack_cli.domain.classes import nearest_class
from deeptrack_cli.envs.base import SceneEnv
from deeptrack_cli.envs.commands import class_commands, load_scenario_file, uniform_commands
from deeptrack_cli.envs.episode import band_room
from deeptrack_cli.envs.limits import top_speeds
from deeptrack_cli.envs.overlay import MarkedBox, box_marks, draw_overlay, truth_box
from deeptrack_cli.envs.stop_and_go_episode import Episode, bearing, step_reward
from deeptrack_cli.formats import STOP_AND_GO as STOP_AND_GO_MODE
from deeptrack_cli.sim import frames
from deeptrack_cli.sim.pose import relative
from deeptrack_cli.sim.world import find_room, follower_half, pair_has_room, relocate_pair, target_half
from deeptrack_cli.streams import STOP_AND_GO, stream
from deeptrack_cli.vision.detection import MIN_ASPECT, MIN_FILL, find_boxes


@dataclass(frozen=True)
class PairSpec:
    """The protocol as its policies see it (a collection config's scene, step and classes): the pair protocol's,
    which judges nothing; `track`'s StopAndGoSpec adds how its episodes are drawn and the band they are lost outside."""

    collect: CollectConfig
    distance_band: float = math.inf  # lost when the distance leaves start * (1 +- band)
    mode: ClassVar[str] = STOP_AND_GO_MODE
    camera_hz: ClassVar[int] = 0  # no camera rate: one pair a protocol step
    lost_seconds: ClassVar[float] = 0.0  # a target gone from I2 is lost at that step
    camera = property(attrgetter("collect.sim.camera"))
    classes = property(lambda self: np.asarray(self.collect.classes))
    step_seconds = property(attrgetter("collect.step_seconds"))
    v_range = property(attrgetter("collect.v_range"))
    w_range = property(attrgetter("collect.w_range"))
    limits = property(lambda self: top_speeds(self.collect.sim.robot))  # what an answer is clipped to


@dataclass(frozen=True, kw_only=True)
class StopAndGoSpec(PairSpec):
    """The scene and protocol (a collection config), and how `track` draws its episodes."""

    seed: int
    steps: int
    scenario: str  # 'classes', 'uniform' or 'file'
    hold: tuple[int, int]  # a command is held for hold[0]..hold[1] steps
    scripted: np.ndarray | None = None  # --scenario file: (steps, 2)


def stop_and_go_spec(config: TrackConfig, collect: CollectConfig) -> StopAndGoSpec:
    scripted = load_scenario_file(config.scenario_file, collect.v_range, collect.w_range) \
        if config.scenario == "file" else None
    return StopAndGoSpec(collect, config.distance_band, seed=config.seed, steps=config.steps,
                         scenario=config.scenario, hold=(config.hold_min, config.hold_max), scripted=scripted)


@dataclass
class EpisodePlan:
    """What an episode starts from: the same for every policy."""

    placement: tuple[float, float]
    start: np.ndarray  # the follower's start pose
    commands: np.ndarray  # (steps, 2) the target's [v, w] per step
    rng: np.random.Generator  # the episode's stream, for relocations


def episode_plan(spec: StopAndGoSpec, seed: int, episode: int) -> EpisodePlan:
    """The placement, start pose and target commands of one episode."""
    collect = spec.collect
    rng = stream(seed, episode, STOP_AND_GO)
    placements = collect.placements()
    placement = placements[int(rng.integers(len(placements)))]
    start = find_room(rng, collect.sim.arena, collect.sim.robot, np.array([*placement, 0.0]), 0.0,
                      collect.longest_step_m)
    if spec.scenario == "classes":
        commands = class_commands(rng, spec.steps, np.asarray(collect.classes), spec.hold)
    elif spec.scenario == "uniform":
        commands = uniform_commands(rng, spec.steps, collect.v_range, collect.w_range, spec.hold)
    else:
        commands = spec.scripted[:spec.steps]
    return EpisodePlan(placement, start, commands, rng)


def pair_spaces(collect: CollectConfig, steps: int) -> tuple[gym.spaces.Box, gym.spaces.Dict, np.ndarray]:
    """The action box (the robot's top speeds either way), the pair observation, and the top speeds."""
    robot, camera = collect.sim.robot, collect.sim.camera
    top = np.array([robot.max_linear_speed, 2 * robot.max_linear_speed / robot.wheel_separation])
    action = gym.spaces.Box(-top.astype(np.float32), top.astype(np.float32), dtype=np.float32)
    observation = gym.spaces.Dict({
        "image": gym.spaces.Box(0, 255, (2, camera.height, camera.width, 3), np.uint8),
        "own_velocity": gym.spaces.Box(-top, top, dtype=np.float64),
        "time": gym.spaces.Box(0.0, (steps + 1) * collect.step_seconds, (1,), np.float64),
    })
    return action, observation, top


def with_overrides(plan: EpisodePlan, options: dict[str, Any]) -> EpisodePlan:
    """The plan with a chosen ``placement`` (forward, left m), follower ``start`` pose or target ``commands``."""
    if "placement" in options:
        plan = dataclasses.replace(plan, placement=tuple(float(x) for x in options["placement"]))
    if "start" in options:
        plan = dataclasses.replace(plan, start=np.asarray(options["start"], dtype=np.float64))
    if "commands" in options:
        plan = dataclasses.replace(plan, commands=np.asarray(options["commands"], dtype=np.float64).reshape(-1, 2))
    return plan


class StopAndGoEnv(SceneEnv):
    metadata = {"render_modes": ["rgb_array"], "render_fps": 2}
    reset_options = ("episode", "placement", "start", "commands")

    def __init__(self, spec: StopAndGoSpec, render_mode: str | None = None):
        super().__init__(render_mode)
        self.stop_and_go_spec = spec
        self.action_space, self.observation_space, self.top = pair_spaces(spec.collect, spec.steps)
        self.episode: Episode | None = None
        self.answer = None  # what the policy answered to the current pair (``annotate``)
        self.marks: tuple[MarkedBox, ...] = ()  # ... and the boxes it wants drawn

    @property
    def task(self) -> dict[str, float]:
        """The episode's set-point: the start distance, the distance to keep."""
        return {"start_distance": self.start_distance}

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        seed = self.checked_reset(seed, options)
        super().reset(seed=seed)
        self.next_episode(seed, options, self.stop_and_go_spec.seed)
        self.plan = with_overrides(episode_plan(self.stop_and_go_spec, self.seed_value, self.index), options or {})
        self.open_scene(self.stop_and_go_spec.collect.sim)
        self.scene.follower.place(self.plan.start)
        self.scene.place_target_relative(*self.plan.placement)
        self.start_distance = math.hypot(*self.plan.placement)
        self.unroll = np.eye(3)  # actual world -> unrolled frame
        self.episode = Episode(placement=self.plan.placement)
        self.episode.follower_path.append(self.scene.follower.pose())
        self.episode.target_path.append(self.scene.target.pose())
        self.step_index, self.own, self.done = 0, np.zeros(2), False
        self._target_half()
        return self._observation(), self._info()

    def step(self, action):
        if self.episode is None or self.done:
            raise RuntimeError("the episode is over (or never began): call reset() first")
        velocity = self.checked_action(action)
        self.own = np.minimum(np.maximum(velocity, -self.top), self.top)
        follower_half(self.scene, self.own, self.stop_and_go_spec.collect.step_seconds)
        self._finish_step(self.own, getattr(self.answer, "predicted_class", None))
        reward = 0.0 if self.episode.lost_reason else self._reward()
        if self.episode.lost_reason is None and self.step_index < len(self.plan.commands):
            self._target_half()  # the next pair, or the loss of a target gone from it
        terminated = self.episode.lost_reason is not None
        truncated = not terminated and len(self.episode.relative) == len(self.plan.commands)
        self.done = terminated or truncated
        return self._observation(), reward, terminated, truncated, self._info()

    def _target_half(self) -> None:
        """The next step up to I2; a target not in I2 is lost before the follower is asked."""
        collect = self.stop_and_go_spec.collect
        sim, travel = collect.sim, collect.longest_step_m
        if not pair_has_room(sim.arena, sim.robot, self.scene.follower.pose(), self.scene.target.pose(),
                             travel, travel):
            self.unroll = self.unroll @ np.linalg.inv(relocate_pair(self.scene, self.plan.rng, travel))
        self.command = self.plan.commands[self.step_index]
        self.true_class = int(nearest_class(np.asarray(collect.classes), self.command)[0])
        self.step_index += 1
        self.pair = target_half(self.scene, self.command, collect.step_seconds)
        self.answer, self.marks = None, ()
        if not self.pair.target_mask.any():
            self._finish_step(None, None)
            self.done = True

    def _finish_step(self, velocity: np.ndarray | None, predicted: int | None) -> None:
        """Judge the step once the follower answered (or was sent nothing) and record it."""
        episode, scene = self.episode, self.scene
        lost = None if self.pair.target_mask.any() else "out of view"
        after = relative(scene.follower.pose(), scene.target.pose())
        band = self.stop_and_go_spec.distance_band
        if not lost and band_room(math.hypot(after[0], after[1]), self.start_distance, band) < 0:
            lost = "distance"  # judged once the follower has answered, as at the end of a step
        episode.commands.append(np.asarray(self.command))
        episode.actions.append(velocity if velocity is not None else np.zeros(2))
        episode.predicted.append(predicted)
        episode.true_class.append(self.true_class)
        episode.relative.append(after)
        episode.follower_path.append(frames.apply(self.unroll, scene.follower.pose()))
        episode.target_path.append(frames.apply(self.unroll, scene.target.pose()))
        if lost:
            episode.lost_reason, episode.lost_at = lost, self.step_index

    def _observation(self) -> dict[str, np.ndarray]:
        pair = np.stack([self.pair.image1, self.pair.image2])
        return {"image": pair, "own_velocity": self.own.copy(),
                "time": np.array([self.step_index * self.stop_and_go_spec.collect.step_seconds])}

    def _info(self) -> dict[str, Any]:
        rel = relative(self.scene.follower.pose(), self.scene.target.pose())
        return {"episode_index": self.index, "step": self.step_index, "target_velocity": np.array(self.command),
                "true_class": self.true_class, "distance_m": math.hypot(rel[0], rel[1]),
                "bearing_rad": bearing(rel), "relative_heading_rad": float(rel[2]),
                "visible": bool(self.pair.target_mask.any()), "start_distance_m": self.start_distance,
                "lost_reason": self.episode.lost_reason}

    def _reward(self) -> float:
        placement = np.array([*self.plan.placement, 0.0])
        hfov = math.radians(self.stop_and_go_spec.collect.sim.camera.hfov_deg)
        return float(step_reward(self.episode.relative[-1], self.start_distance, bearing(placement), hfov))

    def annotate(self, answer, marks: tuple[MarkedBox, ...] = (), path: np.ndarray | None = None) -> None:
        """The policy's answer to this pair (``velocity``, ``predicted_class``, ``note``): kept in the
        episode's record (the class it answered) and drawn by ``render()`` with the boxes the policy
        wants drawn (``Policy.video_marks``); no stop-and-go policy plans a path, so ``path`` is not drawn."""
        self.answer, self.marks = answer, tuple(marks)

    def render(self) -> np.ndarray | None:
        if self.render_mode != "rgb_array" or self.episode is None:
            return None
        answer = self.answer
        predicted, note = getattr(answer, "predicted_class", None), getattr(answer, "note", "")
        answered = "lost" if answer is None else f"[{answer.velocity[0]:.2f}, {answer.velocity[1]:+.2f}]"
        lines = [f"step {self.step_index}",
                 f"true  [{self.command[0]:.2f}, {self.command[1]:+.2f}] class {self.true_class}",
                 f"sent  {answered}" + ("" if predicted is None else f" class {predicted}"), note]
        detected = find_boxes(self.pair.image2, min_aspect=MIN_ASPECT, min_fill=MIN_FILL)
        return draw_overlay(self.pair.image2, lines, box_marks(detected, self.marks), truth_box(self.pair.target_mask))
