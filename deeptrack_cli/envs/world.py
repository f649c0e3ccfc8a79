"""Both robots driving at once, the follower's camera and controller ticking at camera rate.

One tick is one camera period: the follower's frame is captured, the controller answers,
both robots are commanded (each ramps towards its command within the wheel acceleration
limit) and the physics runs ``physics_hz / camera_hz`` steps with both moving. When either
robot nears a wall both are carried to free floor by one rigid transform, velocities and
all, so the relative pose and the motion go on as if the room were endless: that is the empty
world's rule (``World.relocates``). In a drawn world nothing is relocated: the target steers
around walls, obstacles and robots, the distractors drive their own paths, and the follower
touching anything is a collision.
"""

from __future__ import annotations

import numpy as np

from deeptrack_cli.envs.distractors import DistractorPilot, pilot_answers
from deeptrack_cli.envs.free_range import free_ranges
from deeptrack_cli.envs.steering import steer_target
from deeptrack_cli.envs.worlds import World
from deeptrack_cli.errors import UserInputError
from deeptrack_cli.perception.truth import TrueRobot
from deeptrack_cli.sim import frames
from deeptrack_cli.sim.pose import relative
from deeptrack_cli.sim.scene import Scene
from deeptrack_cli.sim.world import NoRoomError, pair_has_room, relocate_pair, scene_robots
from deeptrack_cli.streams import stream

RELOCATE_TRAVEL = (2.0, 1.0, 0.5)  # m of room sought after a relocation, most first
ROOM_REACH = 0.3  # m, room either robot must keep before the pair is relocated


def camera_substeps(physics_hz: int, camera_hz: int) -> int:
    """Physics steps per camera period; the camera rate must divide the physics rate."""
    if camera_hz < 1 or physics_hz % camera_hz:
        rates = [r for r in range(1, physics_hz + 1) if physics_hz % r == 0]
        raise UserInputError(f"--camera-hz {camera_hz} does not divide the physics rate ({physics_hz} Hz); "
                             f"use one of {', '.join(map(str, rates))}")
    return physics_hz // camera_hz


class ServoWorld:
    """A scene run tick by tick; poses are also kept in an unrolled frame (relocations removed)."""

    def __init__(self, scene: Scene, world: World, camera_hz: int, rng: np.random.Generator, reach: float,
                 standoff: float = 0.0):
        self.scene, self.world = scene, world
        self.standoff = standoff  # m, the follower's set-point: a drawn world's target keeps clear of it by a share
        self.pilots = [DistractorPilot(stream(seed), world.room) for seed in world.pilot_seeds]
        self.camera_hz = camera_hz
        self.substeps = camera_substeps(scene.config.physics_hz, camera_hz)
        self.rng = rng
        self.reach = reach  # m, room either robot must have before the next check
        self.unroll = np.eye(3)  # actual world -> unrolled frame
        self.relocations = 0
        self.driving: dict[int, tuple[float, float]] = {}  # body id -> the (v, w) it was last commanded

    @property
    def period(self) -> float:
        return 1.0 / self.camera_hz

    @property
    def time(self) -> float:
        return self.scene.time

    def start(self) -> None:
        """Both robots at the world's start."""
        self.scene.follower.place(self.world.follower_start)
        self.scene.target.place(self.world.target_start)
        self.unroll = np.eye(3)

    def capture(self) -> tuple[np.ndarray, np.ndarray]:
        """The follower's view and the body id of every pixel of it (``Scene.capture_ids``)."""
        return self.scene.capture_ids()

    def true_robots(self) -> list[TrueRobot]:
        """The target (identity 0) and the distractors (1, 2, ...) as the simulator knows them, seen from the
        follower, each with the command it drives."""
        return list(scene_robots(self.scene, self.driving))

    def relative(self) -> np.ndarray:
        """The target seen from the follower: [forward, left, heading difference]."""
        return relative(self.scene.follower.pose(), self.scene.target.pose())

    def contact(self) -> str | None:
        """What the follower touches: 'target', 'distractor', 'obstacle' or 'wall' (the empty world's walls are
        for the eye: only the target is there to touch); None when nothing."""
        return self.scene.touched_by(self.scene.follower)

    def surroundings(self) -> dict:
        """The world's truth for a privileged driver: the world, its pose, the room, the distractors (the target
        it keeps at the standoff by its law)."""
        scene = self.scene
        poses = [robot.pose() for robot in scene.distractors]  # one query a robot, for both keys
        return {"world": self.world, "follower_pose": scene.follower.pose(), "room": self.world.room,
                "robot": scene.config.robot, "distractors_xy": [pose[:2] for pose in poses],
                "obstacles": self.world.layout.obstacles, "target_pose": scene.target.pose(),
                "distractor_poses": poses,
                "driving": [self.driving.get(robot.body, (0.0, 0.0)) for robot in (scene.target, *scene.distractors)]}

    def free_range(self, hfov_deg: float) -> np.ndarray | None:
        """The true free-range scan of the follower's view (envs/free_range.py); None in a world that relocates,
        whose room is endless."""
        if self.world.relocates:
            return None
        scene = self.scene
        robots = [robot.pose()[:2] for robot in (*scene.distractors, scene.target)]
        return free_ranges(scene.follower.pose(), self.world.room.half, self.world.layout.obstacles, robots, hfov_deg)

    def distractors_relative(self) -> np.ndarray:
        """(K, 3) each distractor seen from the follower: [forward, left, heading difference]."""
        follower = self.scene.follower.pose()
        return np.array([relative(follower, robot.pose()) for robot in self.scene.distractors]).reshape(-1, 3)

    def paths(self) -> tuple[np.ndarray, np.ndarray]:
        """Follower and target poses in the unrolled frame."""
        return (frames.apply(self.unroll, self.scene.follower.pose()),
                frames.apply(self.unroll, self.scene.target.pose()))

    def tick(self, follower_command: np.ndarray, target_command: np.ndarray) -> None:
        """Command both robots (and any distractors) and run one camera period."""
        if self.world.relocates:
            self._keep_room()
            v, w = float(target_command[0]), float(target_command[1])
        else:
            v, w = self._steered_target(target_command)
            self._command_distractors()
        self.scene.command(self.scene.follower, float(follower_command[0]), float(follower_command[1]))
        self.scene.command(self.scene.target, v, w)
        self.driving[self.scene.target.body] = (float(v), float(w))
        self.scene.advance(self.substeps / self.scene.config.physics_hz)

    def _steered_target(self, command: np.ndarray) -> tuple[float, float]:
        """The scenario's command, turned away from walls, obstacles and robots (a drawn world has no relocation)."""
        scene = self.scene
        distractors = [robot.pose()[:2] for robot in scene.distractors]
        return steer_target(scene.target.pose(), float(command[0]), float(command[1]), self.world.room,
                            scene.follower.pose(), distractors, self.standoff)

    def _command_distractors(self) -> None:
        scene = self.scene
        _poses, answers = pilot_answers(scene, self.pilots, self.period)
        for robot, (v, w) in zip(scene.distractors, answers, strict=True):
            scene.command(robot, v, w)
            self.driving[robot.body] = (float(v), float(w))

    def _keep_room(self) -> None:
        sim = self.scene.config
        follower, target = self.scene.follower.pose(), self.scene.target.pose()
        if pair_has_room(sim.arena, sim.robot, follower, target, self.reach, self.reach):
            return
        for travel in RELOCATE_TRAVEL:
            try:
                transform = relocate_pair(self.scene, self.rng, travel, moving=True)
            except NoRoomError:
                continue
            self.unroll = self.unroll @ np.linalg.inv(transform)
            self.relocations += 1
            return
        raise NoRoomError("the arena has no room for the pair at this distance; use a larger arena")
