"""The paper's pair protocol in a drawn world: a room with obstacles and other robots around the pair.

`collect --world NAME` (pair mode) draws one room per position, from the position's room stream
``(seed, position, PAIR_COLLECTION, ROOM)`` (deeptrack_cli/streams.py): its look, its obstacles and its
distractors, which are never a benchmark's nor a continuous collection's. The
protocol is the paper's, with what a furnished room adds:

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
from deeptrack_cli.envs.distractors import DistractorPilot
from deeptrack_cli.envs.steering import Room, arc
from deeptrack_cli.envs.worlds import draw_world, line_is_clear
from deeptrack_cli.sim.scene import Layout, Scene
from deeptrack_cli.sim.world import PLACEMENT_TRIES, Driving, NoRoomError, ProtocolStep, place_relative, scene_robots
from deeptrack_cli.streams import PAIR_COLLECTION, stream

PAIR_CLEARANCE = 0.35  # m, base centre to a wall or an obstacle's edge, for both robots and their arcs
ROBOT_KEEP = 0.6  # m, base centre to base centre: how near a distractor comes to the pair and its arcs
PILOT_PERIOD = 0.1  # s, how often a distractor's pilot answers while the target drives
VETO_HORIZON = 1.5  # s of a distractor's arc that must keep ROBOT_KEEP from the pair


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


class PairWorld:
    """One position's drawn room and its distractors' pilots; the pair's checks and the target's step there."""

    def __init__(self, config: CollectConfig, position: int, placement: tuple[float, float], seed: int):
        self.config = config
        self.rel = np.array([placement[0], placement[1], 0.0])
        self.drawn = draw_world(config.world, config.sim, seed, position, PAIR_COLLECTION, self.rel)
        self.room = self.drawn.room
        self.pilots = [DistractorPilot(stream(s), self.room) for s in self.drawn.pilot_seeds]

    @property
    def layout(self) -> Layout:
        return self.drawn.layout

    @property
    def start(self) -> np.ndarray:
        """The follower's first pose: the drawn start, where the pair has room with the target in view."""
        return self.drawn.follower_start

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
        follower, target = scene.follower.pose(), scene.target.pose()
        poses = [robot.pose() for robot in scene.distractors]
        commanded = {}
        for k, (robot, pilot) in enumerate(zip(scene.distractors, self.pilots, strict=True)):
            others = [pose[:2] for j, pose in enumerate(poses) if j != k]
            v, w = pilot.command(poses[k], follower, target, others, PILOT_PERIOD)
            limit = min(ROBOT_KEEP, nearest(poses[k][None, :2], kept))  # one already nearer may only go away
            if v != 0 and nearest(arc(poses[k], v, w, VETO_HORIZON), kept) < limit:
                v, w = 0.0, 0.0
            scene.command(robot, v, w)
            commanded[robot.body] = (float(v), float(w))
        return commanded
