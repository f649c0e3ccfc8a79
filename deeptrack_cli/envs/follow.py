"""`deeptrack/Follow-v0`: continuous following as a gymnasium environment.

One step is one camera period: the follower's command is applied, both robots move at once
for ``physics_hz / camera_hz`` physics steps (each ramps towards its command within the wheel
acceleration limit), and the follower's next frame is captured. The observation is what the
follower's own sensors give: ``image`` (uint8 H x W x 3, its camera), ``own_velocity`` (its
last commanded [v, w], the odometry a real robot has) and ``time`` (the frame's timestamp, s
since the episode began). The action is (v, w) within the follower's limits (a command
outside is clipped). The truth (distance, bearing, relative heading, the target's velocity,
whether its pixels are in view) is in ``info``, never in the observation.

In a drawn world (``world`` other than 'empty') the target counts as out of view when it is
outside the field of view; an occluded target is still in view for the loss rules.

``reset(seed=s, options={"episode": k})`` starts episode k of seed s — the start placement,
standoff and target motion that `deeptrack track --seed s` draws for its episode k; without
``episode`` it starts episode 0 of a new seed, and the next episode of the same seed when no
seed is given. The reward is the active-tracking reward of AD-VAT / D-VAT,
r = max(1 - |d - d*| / d_max - |b| / b_max, -1) (d_max: the distance band, band * d*; b_max:
half the camera's field of view), 0 once the target is lost. ``terminated``: the target is
lost (``info["lost_reason"]``: 'out of view', 'distance' or 'collision'); ``truncated``: the
episode's time is over. Every episode is run in a fresh scene, so it depends on nothing that
ran before it.
"""

from __future__ import annotations

import math
from typing import Any

import gymnasium as gym
import numpy as np

from deeptrack_cli.envs.base import SceneEnv
from deeptrack_cli.envs.episode import LossRules, ServoEpisode, WorldEpisode, loss, record_tick, tracking_reward
from deeptrack_cli.envs.follow_spec import FollowSpec
from deeptrack_cli.envs.free_range import bin_bearings
from deeptrack_cli.envs.overlay import MarkedBox, box_marks, draw_overlay, truth_box
from deeptrack_cli.envs.plans import ServoPlan, relocation_rng, servo_plan
from deeptrack_cli.envs.world import ServoWorld
from deeptrack_cli.envs.worlds import World
from deeptrack_cli.perception.record import FreeFloor, Perception
from deeptrack_cli.perception.truth import truth_perception
from deeptrack_cli.vision.detection import MIN_ASPECT, MIN_FILL, find_boxes


class FollowEnv(SceneEnv):
    metadata = {"render_modes": ["rgb_array"], "render_fps": 10}
    reset_options = ("episode", "world")  # world: the episode's World when already built (a collection's)

    def __init__(self, spec: FollowSpec, render_mode: str | None = None):
        super().__init__(render_mode)
        self.follow_spec = spec
        self.metadata = {**self.metadata, "render_fps": spec.camera_hz}
        limits, camera = spec.limits, spec.sim.camera
        low, high = np.array([limits.v_min, -limits.w_max]), np.array([limits.v_max, limits.w_max])
        self.action_space = gym.spaces.Box(low.astype(np.float32), high.astype(np.float32), dtype=np.float32)
        self.observation_space = gym.spaces.Dict({
            "image": gym.spaces.Box(0, 255, (camera.height, camera.width, 3), np.uint8),
            "own_velocity": gym.spaces.Box(low, high, dtype=np.float64),
            "time": gym.spaces.Box(0.0, spec.draw.seconds + 1.0, (1,), np.float64),
        })
        self.episode: ServoEpisode | None = None
        self.plan: ServoPlan | None = None
        self.answer = None  # what the policy answered to the current frame (``annotate``)
        self.marks: tuple[MarkedBox, ...] = ()  # ... and the boxes it wants drawn
        self.path: np.ndarray | None = None  # ... and its planned path on the floor, (N, 2) px of the frame
        self.start_box: tuple[float, float, float, float] | None = None  # the target's box in the first frame

    @property
    def task(self) -> dict[str, Any]:
        """What every follower is given at an episode's start: the standoff to keep, and which robot of the first
        frame is the one to follow (its image box, None when it does not show), as a person points it out."""
        return {"standoff": self.plan.standoff, "target_box": self.start_box}

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        seed = self.checked_reset(seed, options)
        super().reset(seed=seed)
        spec = self.follow_spec
        self.next_episode(seed, options, spec.draw.seed)
        draw = spec.draw_of(self.index, self.seed_value)  # every draw below reads its seed from here
        self.plan = servo_plan(draw, spec.sim, spec.setting, self.index)
        world = (options or {}).get("world") or spec.world_of(self.index, self.plan, draw)
        if not isinstance(world, World):
            raise ValueError(f"options['world'] must be a World (envs.worlds.build_world), got {type(world).__name__}")
        self.open_scene(spec.sim, world.layout)
        self.world = ServoWorld(self.scene, world, spec.camera_hz, relocation_rng(draw, self.index), spec.room_reach,
                                self.plan.standoff)
        self.world.start()
        self.rules = LossRules(self.plan.standoff, spec.distance_band, spec.lost_seconds)
        self.episode = ServoEpisode(standoff=self.plan.standoff) if world.relocates else \
            WorldEpisode(standoff=self.plan.standoff)
        self.ticks = int(round(draw.seconds * spec.camera_hz))
        self.tick, self.t0, self.last_seen = 0, self.world.time, 0.0
        self.own = np.zeros(2)
        self.answer, self.marks, self.path = None, (), None
        self._observe()
        target = self.perception.target
        self.start_box = None if target is None else target.box
        return self._observation(), self._info()

    def step(self, action):
        if self.episode is None or self.done:
            raise RuntimeError("the episode is over (or never began): call reset() first")
        velocity = self.checked_action(action)
        self.own = np.asarray(self.follow_spec.limits.clip(velocity[0], velocity[1]), dtype=np.float64)
        self.episode.follower_command.append(self.own)
        if isinstance(self.episode, WorldEpisode):  # where the policy aimed at the frame it answered
            self.episode.aims.append(getattr(self.answer, "aim", None))
        self.answer, self.marks, self.path = None, (), None
        self.world.tick(self.own, self.target_command)
        self.tick += 1
        self._observe()
        terminated = self.episode.lost_reason is not None
        truncated = not terminated and self.tick == self.ticks
        reward = 0.0 if terminated else self._reward()
        return self._observation(), reward, terminated, truncated, self._info()

    @property
    def done(self) -> bool:
        return self.episode.lost_reason is not None or self.tick == self.ticks

    def _observe(self) -> None:
        """Capture the frame, record the tick's truth and judge the loss rules."""
        self.time = self.world.time - self.t0
        self.image, ids = self.world.capture()
        self.ids = ids  # the frame's body id per pixel: what a recorder of the labels reads occlusions from
        self.mask = ids == self.world.scene.target.body
        self.perception = self._perceive(ids)
        self.rel = self.world.relative()
        self.visible = bool(self.mask.any())
        self.target_command = self.plan.motion.at(self.time)
        record_tick(self.episode, self.world, self.time, self.rel, self.visible, self.target_command)
        if self._in_view():
            self.last_seen = self.time
        self.hit = self.world.contact()  # one query a tick: the loss rule, the record and info share it
        self.distractors = self.world.distractors_relative()
        if isinstance(self.episode, WorldEpisode):
            self.episode.distractors.append(self.distractors)
            self.episode.collided_with = self.episode.collided_with or self.hit
        self.episode.lost_reason = loss(self.episode, self.rules, self.hit is not None, self.last_seen)
        if self.done:
            self.episode.follower_command.append(np.zeros(2))
            if isinstance(self.episode, WorldEpisode):
                self.episode.aims.append(None)
            self.episode.lost_time = self.episode.time[-1] if self.episode.lost_reason else None
            self.episode.relocations = self.world.relocations

    def _perceive(self, ids: np.ndarray) -> Perception:
        """The frame's truth as a perception record: every robot whose own pixels it shows, the true free floor."""
        hfov = self.follow_spec.sim.camera.hfov_deg
        scan = self.world.free_range(hfov)
        floor = None if scan is None else FreeFloor(bin_bearings(hfov, len(scan)), scan)
        return truth_perception(self.world.time - self.t0, ids, self.world.true_robots(), floor)

    def _in_view(self) -> bool:
        """Whether the target counts as in view for the loss rules.

        The empty world: its pixels are in the frame. A drawn world: it is inside the field of
        view, occluded or not, so an obstacle or a passing robot hiding it is the follower's
        problem to solve, not the end of the episode (the tracking rate counts only the ticks its
        own pixels are seen).
        """
        if self.world.world.relocates:
            return self.visible
        bearing = math.atan2(self.rel[1], self.rel[0])
        return abs(bearing) < math.radians(self.follow_spec.sim.camera.hfov_deg) / 2

    def _observation(self) -> dict[str, np.ndarray]:
        return {"image": self.image, "own_velocity": self.own.copy(), "time": np.array([self.time])}

    def _info(self) -> dict[str, Any]:
        rel = self.rel
        return {"episode_index": self.index, "time_s": self.time, "distance_m": math.hypot(rel[0], rel[1]),
                "bearing_rad": math.atan2(rel[1], rel[0]), "relative_heading_rad": float(rel[2]),
                "target_velocity": np.array(self.target_command), "visible": self.visible,
                "standoff_m": self.plan.standoff, "lost_reason": self.episode.lost_reason,
                "collided_with": self.hit, "distractors_relative": self.distractors.copy(),
                "perception": self.perception,
                **self.world.surroundings()}

    def _reward(self) -> float:
        spec = self.follow_spec
        return float(tracking_reward(self.episode.distance[-1], self.episode.bearing[-1], self.plan.standoff,
                                     spec.distance_band, spec.sim.camera.hfov_deg))

    def annotate(self, answer, marks: tuple[MarkedBox, ...] = (), path: np.ndarray | None = None) -> None:
        """The policy's answer to this frame (``velocity``, ``note``), the boxes it wants drawn
        (``Policy.video_marks``) and the path it planned on the floor (``Policy.video_path``), drawn by
        ``render()``."""
        self.answer, self.marks, self.path = answer, tuple(marks), path

    def render(self) -> np.ndarray | None:
        """The frame enlarged with the overlay: every robot the detector finds (thin), the one the policy
        follows (thick: its own marks, its tracks), the path it planned, the target's
        true place, and the text."""
        if self.render_mode != "rgb_array" or self.episode is None:
            return None
        episode, command = self.episode, self.target_command
        answer = self.answer
        note = getattr(answer, "note", "")
        detected = find_boxes(self.image, min_aspect=MIN_ASPECT, min_fill=MIN_FILL)
        sent = "-" if answer is None else f"[{answer.velocity[0]:+.2f}, {answer.velocity[1]:+.2f}]"
        last = note if not self.done else f"lost: {episode.lost_reason}" if episode.lost_reason else "end"
        lines = [f"t {self.time:5.1f} s  d {episode.distance[-1]:.2f} m  (keep {episode.standoff:.2f})",
                 f"target [{command[0]:+.2f}, {command[1]:+.2f}]  sent {sent}", last]
        return draw_overlay(self.image, lines, box_marks(detected, self.marks), truth_box(self.mask), self.path)
