"""The world both robots live in: room checks, placement, rigid relocation, one protocol step.

Collection and the closed loop share these rules, so a pair of robots is judged to have room,
is moved to a free spot, and goes through the paper's capture-drive-capture-answer step the
same way in both (docs/protocol.md §7).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass

import numpy as np

from deeptrack_cli.configs.sim import ArenaConfig, RobotConfig
from deeptrack_cli.errors import UserInputError
from deeptrack_cli.perception.truth import TrueRobot
from deeptrack_cli.sim import frames
from deeptrack_cli.sim.pose import compose, relative
from deeptrack_cli.sim.scene import Scene

PLACEMENT_TRIES = 10_000


class NoRoomError(UserInputError):
    """The room has no spot where the pair fits with its travel."""


def clear_of_walls(arena: ArenaConfig, pose: np.ndarray, reach: float) -> bool:
    """True when everything within ``reach`` of ``pose`` keeps the arena's margin to the walls."""
    limit = (arena.size / 2 - arena.margin) - reach
    return bool(abs(pose[0]) <= limit and abs(pose[1]) <= limit)


def pair_has_room(arena: ArenaConfig, robot: RobotConfig, follower: np.ndarray, target: np.ndarray,
                  follower_travel: float, target_travel: float) -> bool:
    """Both robots, with their footprint and the distance each may still drive, clear of the walls."""
    return (clear_of_walls(arena, follower, follower_travel + robot.footprint_radius)
            and clear_of_walls(arena, target, target_travel + robot.footprint_radius))


def place_relative(follower: np.ndarray, rel: np.ndarray) -> np.ndarray:
    """The world pose of a robot at ``rel`` = [forward, left, yaw] from ``follower``."""
    pose = compose(follower, rel[0], rel[1])
    pose[2] = follower[2] + rel[2]
    return pose


def find_room(rng: np.random.Generator, arena: ArenaConfig, robot: RobotConfig, rel: np.ndarray,
              follower_travel: float, target_travel: float) -> np.ndarray:
    """A random follower pose from which the pair, the target at ``rel``, has room (rejection sampling)."""
    half = arena.size / 2
    for _ in range(PLACEMENT_TRIES):
        pose = np.array([rng.uniform(-half, half), rng.uniform(-half, half), rng.uniform(-math.pi, math.pi)])
        if pair_has_room(arena, robot, pose, place_relative(pose, rel), follower_travel, target_travel):
            return pose
    raise NoRoomError(
        f"the arena ({arena.size} m) has no room for the target at {float(rel[0]):.2f} m ahead, "
        f"{float(rel[1]):.2f} m left with {target_travel:.2f} m of travel; use a larger arena or nearer placements"
    )


def relocate_pair(scene: Scene, rng: np.random.Generator, travel: float, moving: bool = False) -> np.ndarray:
    """Move both robots by one rigid transform to where each can drive ``travel``; returns the transform.

    Their relative pose, the only thing following is about, is untouched. Robots at rest
    (stop-and-go) are put down at rest; ``moving`` robots are carried along with their
    velocities and the ramps they drive (continuous mode).
    """
    follower, target = scene.follower.pose(), scene.target.pose()
    rel = relative(follower, target)
    new = find_room(rng, scene.config.arena, scene.config.robot, rel, travel, travel)
    transform = frames.matrix(new) @ np.linalg.inv(frames.matrix(follower))
    if moving:
        for robot in scene.robots:
            robot.move_by(transform)
    else:
        scene.follower.place(new)
        scene.target.place(place_relative(new, rel))
    return transform


@dataclass
class ProtocolStep:
    """What one step of the paper's protocol saw (its Figure 6)."""

    image1: np.ndarray  # the follower's frame before the target moved
    image2: np.ndarray  # ... and after
    target_mask: np.ndarray  # (H, W) bool, the target's pixels in image2
    follower_pose: np.ndarray  # where the follower stood for both frames
    target_after: np.ndarray  # the target's pose at image2
    ids1: np.ndarray | None = None  # (H, W) the body id of every pixel of image1
    ids2: np.ndarray | None = None  # ... of image2
    # every robot of the scene (the target first, then the distractors) as it stood at image1 and at image2
    robots1: tuple[TrueRobot, ...] = ()
    robots2: tuple[TrueRobot, ...] = ()


Driving = Mapping[int, tuple[float, float]]  # body id -> the (v, w) it drives


def scene_robots(scene: Scene, driving: Driving | None = None) -> tuple[TrueRobot, ...]:
    """The target (identity 0) and the distractors (1, 2, ...) as they stand now, seen from the follower, each
    with the (v, w) ``driving`` gives its body (at rest when it gives none)."""
    follower = scene.follower.pose()
    driving = driving or {}
    return tuple(TrueRobot(k, robot.body, relative(follower, robot.pose()), driving.get(robot.body, (0.0, 0.0)))
                 for k, robot in enumerate((scene.target, *scene.distractors)))


Answer = Callable[[np.ndarray, np.ndarray, np.ndarray], "np.ndarray | None"]  # (I1, I2, mask) -> (v, w)


def target_half(scene: Scene, command: np.ndarray, seconds: float) -> ProtocolStep:
    """Steps 1-3 of the protocol: capture I1; the target drives ``command``; capture I2. In both frames'
    robots the target drives ``command`` (what moves it between them; it stands still in both)."""
    follower_pose = scene.follower.pose()
    image1, ids1 = scene.capture_ids()
    driving = {scene.target.body: (float(command[0]), float(command[1]))}
    robots1 = scene_robots(scene, driving)
    scene.drive(scene.target, *command, seconds)
    target_after = scene.target.pose()
    image2, ids2 = scene.capture_ids()
    return ProtocolStep(image1, image2, ids2 == scene.target.body, follower_pose, target_after, ids1, ids2, robots1,
                        scene_robots(scene, driving))


def follower_half(scene: Scene, reply: np.ndarray | None, seconds: float) -> None:
    """Step 4: the follower drives ``reply`` (None: it is not sent anything)."""
    if reply is not None:
        scene.drive(scene.follower, *reply, seconds)


def protocol_step(scene: Scene, command: np.ndarray, seconds: float, answer: Answer) -> ProtocolStep:
    """Capture I1; the target drives ``command``; capture I2; the follower drives ``answer(...)``."""
    step = target_half(scene, command, seconds)
    follower_half(scene, answer(step.image1, step.image2, step.target_mask), seconds)
    return step
