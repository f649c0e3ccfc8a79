"""The world both robots live in: room checks, placement, rigid relocation, one protocol step.

Collection and the closed loop share these rules, so a pair of robots is judged to have room,
is moved to a free spot, and goes through the paper's capture-drive-capture-answer step the
same way in both (docs/protocol.md §7).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from deeptrack_cli.configs.sim import ArenaConfig, RobotConfig
from deeptrack_cli.errors import UserInputError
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


Answer = Callable[[np.ndarray, np.ndarray, np.ndarray], "np.ndarray | None"]  # (I1, I2, mask) -> (v, w)


def target_half(scene: Scene, command: np.ndarray, seconds: float) -> ProtocolStep:
    """Steps 1-3 of the protocol: capture I1; the target drives ``command``; capture I2."""
    follower_pose = scene.follower.pose()
    image1, _ = scene.capture()
    scene.drive(scene.target, *command, seconds)
    target_after = scene.target.pose()
    image2, mask = scene.capture()
    return ProtocolStep(image1, image2, mask, follower_pose, target_after)


def follower_half(scene: Scene, reply: np.ndarray | None, seconds: float) -> None:
    """Step 4: the follower drives ``reply`` (None: it is not sent anything)."""
    if reply is not None:
        scene.drive(scene.follower, *reply, seconds)


def protocol_step(scene: Scene, command: np.ndarray, seconds: float, answer: Answer) -> ProtocolStep:
    """Capture I1; the target drives ``command``; capture I2; the follower drives ``answer(...)``."""
    step = target_half(scene, command, seconds)
    follower_half(scene, answer(step.image1, step.image2, step.target_mask), seconds)
    return step
