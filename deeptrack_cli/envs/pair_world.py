"""The paper's pair protocol in a position's world: how its pairs are set up (``pair_rules``).

In the empty world (``RelocatedPairs``) the pair is the paper's: the follower is moved to free
floor when a pair lacks room near a wall. `collect --world NAME` (pair mode) draws one room per
position, from the position's room stream ``(seed, position, PAIR_COLLECTION, ROOM)``
(deeptrack_cli/streams.py): its look, its obstacles and its distractors, which are never a
benchmark's nor a continuous collection's (``DrawnPairs``). The protocol is the paper's, with
what a furnished room adds:

- **Where the pair stands.** Before every pair the target's command is drawn first; the pair
  stays where the follower stands only if both robots, and the arcs both drive this pair (the
  target's step, and the follower's answer, which in a collection is the copied command), keep
  ``PAIR_CLEARANCE`` from walls and obstacle edges and ``ROBOT_KEEP`` from every distractor, and
  no obstacle stands between them; else the follower is put down where they do. So no placement
  overlaps an obstacle, and the command's draw is never biased by the room.
- **The distractors** drive their own paths (``envs.distractors``) while the target drives its
  step, across the view and past the target, so I1 and I2 differ by more than the target. They
  never touch the pair: a distractor moves only while its arc ``VETO_HORIZON`` s ahead keeps
  ``ROBOT_KEEP`` from the follower, its answer's arc and the target's whole step; else it stops
  (a ramp down keeps its arc's curvature, so it stops on the arc that was checked).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from deeptrack_cli.configs.collect import CollectConfig
from deeptrack_cli.domain.velocities import class_velocity, uniform_velocity
from deeptrack_cli.envs.distractors import DistractorPilot, pilot_answers
from deeptrack_cli.envs.steering import Room, arc
from deeptrack_cli.envs.worlds import World, build_world, line_is_clear
from deeptrack_cli.sim.pose import compose
from deeptrack_cli.sim.scene import Scene
from deeptrack_cli.sim.world import (
    PLACEMENT_TRIES,
    Driving,
    NoRoomError,
    ProtocolStep,
    find_room,
    pair_has_room,
    place_relative,
    scene_robots,
    target_half,
)
from deeptrack_cli.streams import PAIR_COLLECTION, stream

PAIR_CLEARANCE = 0.35  # m, base centre to a wall or an obstacle's edge, for both robots and their arcs
ROBOT_KEEP = 0.6  # m, base centre to base centre: how near a distractor comes to the pair and its arcs
PILOT_PERIOD = 0.1  # s, how often a distractor's pilot answers while the target drives
VETO_HORIZON = 1.5  # s of a distractor's arc that must keep ROBOT_KEEP from the pair


def sample_velocity(config: CollectConfig, rng: np.random.Generator) -> np.ndarray:
    """A target command: uniform over the ranges (v low end excluded), or an exact class."""
    if config.sampling == "classes":
        return class_velocity(rng, config.classes)
    return uniform_velocity(rng, config.v_range, config.w_range)


def clearances(room: Room, points: np.ndarray) -> np.ndarray:
    """(N,) free distance from each point (N, 2) to the nearest wall or obstacle edge (``Room.clearance`` for many)."""
    free = room.half - np.abs(points).max(axis=1)
    for ox, oy, radius in room.obstacles:
        free = np.minimum(free, np.hypot(points[:, 0] - ox, points[:, 1] - oy) - radius)
    return free


def nearest(points: np.ndarray, others: np.ndarray) -> float:
    """The least distance between a point of ``points`` (N, 2) and one of ``others`` (M, 2); inf without others."""
    if not len(others) or not len(points):
        return math.inf
    return float(np.min(np.hypot(points[:, None, 0] - others[None, :, 0], points[:, None, 1] - others[None, :, 1])))


def distractor_places(scene: Scene) -> np.ndarray:
    """(M, 2) where the distractors stand."""
    return np.array([robot.pose()[:2] for robot in scene.distractors]).reshape(-1, 2)


def pair_world(config: CollectConfig, position: int, seed: int) -> World:
    """Position ``position``'s world (its room drawn from the position's room stream); the empty world's pair
    starts at the room's centre, moved to free floor before its first pair."""
    placement = config.placements()[position]
    rel = np.array([placement[0], placement[1], 0.0])
    centre = np.zeros(3)
    return build_world(config.world, config.sim, seed, position, PAIR_COLLECTION, rel,
                       (centre, place_relative(centre, rel)))


def pair_rules(config: CollectConfig, placement: tuple[float, float], world: World) -> RelocatedPairs | DrawnPairs:
    """How a position's pairs are set up in ``world``: relocated in the empty room, fitted in a drawn one."""
    return RelocatedPairs(config, placement) if world.relocates else DrawnPairs(config, placement, world)


class RelocatedPairs:
    """The empty world's pairs, as the paper's: the follower moved to free floor when a pair lacks room near a
    wall, the target put back at the placement, the command drawn, the step driven."""

    def __init__(self, config: CollectConfig, placement: tuple[float, float]):
        self.config, self.placement = config, placement

    def start(self, rng: np.random.Generator) -> np.ndarray:
        return self._free_spot(rng)

    def next_pair(self, scene: Scene, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray, ProtocolStep]:
        """(the target's pose before, its command, the step)."""
        config = self.config
        follower = scene.follower.pose()
        if not pair_has_room(config.sim.arena, config.sim.robot, follower, compose(follower, *self.placement), 0.0,
                             config.longest_step_m):  # the follower captures both frames before it moves
            scene.follower.place(self._free_spot(rng))
        before = scene.place_target_relative(*self.placement)
        command = sample_velocity(config, rng)
        return before, command, target_half(scene, command, config.step_seconds)

    def _free_spot(self, rng: np.random.Generator) -> np.ndarray:
        rel = np.array([self.placement[0], self.placement[1], 0.0])
        return find_room(rng, self.config.sim.arena, self.config.sim.robot, rel, 0.0, self.config.longest_step_m)


class DrawnPairs:
    """One position's drawn room and its distractors' pilots; the pair's checks and the target's step there."""

    def __init__(self, config: CollectConfig, placement: tuple[float, float], world: World):
        self.config, self.placement = config, placement
        self.rel = np.array([placement[0], placement[1], 0.0])
        self.world, self.room = world, world.room
        self.pilots = [DistractorPilot(stream(s), self.room) for s in world.pilot_seeds]

    def start(self, rng: np.random.Generator) -> np.ndarray:
        """The follower's first pose: the drawn start, where the pair has room with the target in view."""
        return self.world.follower_start

    def next_pair(self, scene: Scene, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray, ProtocolStep]:
        """The command first, then a spot where the pair and its arcs fit; (the target's pose before, the
        command, the step)."""
        command = sample_velocity(self.config, rng)
        if not self.fits(scene, scene.follower.pose(), command):
            scene.follower.place(self.free_spot(scene, rng, command))
        before = scene.place_target_relative(*self.placement)
        return before, command, self.target_half(scene, command, self.config.step_seconds)

    def pair_points(self, follower: np.ndarray, command: np.ndarray) -> np.ndarray:
        """(N, 2) where the pair stands and drives this pair: the follower and its answer's arc, the target
        at the placement and its step's arc."""
        v, w, seconds = float(command[0]), float(command[1]), self.config.step_seconds
        target = place_relative(follower, self.rel)
        return np.concatenate([follower[None, :2], arc(follower, v, w, seconds),
                               target[None, :2], arc(target, v, w, seconds)])

    def fits(self, scene: Scene, follower: np.ndarray, command: np.ndarray, others: np.ndarray | None = None
             ) -> bool:
        """The pair with ``command`` keeps clear of walls, obstacles and distractors (``others``: their
        (M, 2) places, read from the scene when not given), the target in sight."""
        points = self.pair_points(follower, command)
        others = distractor_places(scene) if others is None else others
        return bool(clearances(self.room, points).min() >= PAIR_CLEARANCE and nearest(points, others) >= ROBOT_KEEP
                    and line_is_clear(self.room, follower, place_relative(follower, self.rel)))

    def free_spot(self, scene: Scene, rng: np.random.Generator, command: np.ndarray) -> np.ndarray:
        """A random follower pose from which the pair with ``command`` fits (rejection sampling)."""
        half, others = self.room.half, distractor_places(scene)
        for _ in range(PLACEMENT_TRIES):
            pose = np.array([rng.uniform(-half, half), rng.uniform(-half, half), rng.uniform(-math.pi, math.pi)])
            if self.fits(scene, pose, command, others):
                return pose
        raise NoRoomError(f"the drawn room has no spot for the pair at {self.rel[0]:.2f} m ahead with a "
                          f"{self.config.longest_step_m:.1f} m step after {PLACEMENT_TRIES} draws; use fewer "
                          "--obstacles or --distractors, or a shorter --step-seconds")

    def target_half(self, scene: Scene, command: np.ndarray, seconds: float) -> ProtocolStep:
        """Steps 1-3 of the protocol with the distractors driving: capture I1; the target drives ``command``
        exactly (as ``Scene.drive`` does: v t covered, then at rest) while they drive their paths; capture I2.
        The robots of I1 drive the commands they start the step with, those of I2 the last they drove before
        the stop (every robot stands still in both frames)."""
        follower = scene.follower.pose()
        image1, ids1 = scene.capture_ids()
        before = scene_robots(scene)
        first, last = self._drive_step(scene, command, seconds, self.pair_points(follower, command))
        target_after = scene.target.pose()
        image2, ids2 = scene.capture_ids()
        robots1 = tuple(dataclasses.replace(robot, velocity=first.get(robot.body, (0.0, 0.0))) for robot in before)
        return ProtocolStep(image1, image2, ids2 == scene.target.body, follower, target_after, ids1, ids2, robots1,
                            scene_robots(scene, last))

    def _drive_step(self, scene: Scene, command: np.ndarray, seconds: float, kept: np.ndarray
                    ) -> tuple[Driving, Driving]:
        """The target drives ``command`` for ``seconds`` while the distractors' pilots answer, then every robot
        stops and settles; the commands of the step's first and of its last pilot period."""
        dt = scene.dt
        v, w = float(command[0]), float(command[1])
        scene.command(scene.target, v, w)
        ramp = scene.target.seconds_to_rest()
        moving = int(round(seconds / dt))
        chunk = max(int(round(PILOT_PERIOD / dt)), 1)
        first: dict[int, tuple[float, float]] | None = None
        last = {scene.target.body: (v, w)}
        for done in range(0, moving, chunk):
            last = {scene.target.body: (v, w), **self._command_distractors(scene, kept)}
            first = last if first is None else first
            scene.advance(min(chunk, moving - done) * dt)
        for robot in (scene.target, *scene.distractors):
            scene.command(robot, 0.0, 0.0)
        stopping = max([int(round((seconds + ramp) / dt)) - moving,
                        *(int(math.ceil(robot.seconds_to_rest() / dt)) for robot in scene.distractors)])
        scene.advance((stopping + int(round(scene.config.settle_seconds / dt))) * dt)
        return (last if first is None else first), last

    def _command_distractors(self, scene: Scene, kept: np.ndarray) -> dict[int, tuple[float, float]]:
        """Each distractor's pilot answers; one whose arc would come nearer the pair than ROBOT_KEEP stops. What
        each was commanded, by body id."""
        poses, answers = pilot_answers(scene, self.pilots, PILOT_PERIOD)
        commanded = {}
        for robot, pose, (v, w) in zip(scene.distractors, poses, answers, strict=True):
            limit = min(ROBOT_KEEP, nearest(pose[None, :2], kept))  # one already nearer may only go away
            if v != 0 and nearest(arc(pose, v, w, VETO_HORIZON), kept) < limit:
                v, w = 0.0, 0.0
            scene.command(robot, v, w)
            commanded[robot.body] = (float(v), float(w))
        return commanded
