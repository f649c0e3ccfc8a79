"""The simulated robots, camera and arena (docs/protocol.md §2 and §3)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from deeptrack_cli.configs.checks import require, require_finite, require_seeds

MIN_IMAGE_WIDTH = 32
MIN_IMAGE_HEIGHT = 24
MAX_IMAGE_SIDE = 4096  # px: a frame beyond it would not fit a renderer's buffer


@dataclass(frozen=True)
class RobotConfig:
    """Kobuki drive figures: the controller turns (v, w) into wheel speeds within these limits."""

    wheel_radius: float = 0.035  # m, Kobuki drive wheel
    wheel_separation: float = 0.230  # m, between the two drive wheels
    max_linear_speed: float = 0.7  # m/s, Kobuki's top speed
    max_wheel_accel: float = 1.0  # m/s^2, per wheel rim, Kobuki's acceleration limit
    motor_force: float = 6.0  # N m, velocity-motor torque limit per wheel
    rest_height: float = 0.0700  # m, height of the base's centre of mass when resting
    footprint_radius: float = 0.18  # m, the Kobuki base with its bumper, for room checks

    def __post_init__(self) -> None:
        require_finite(self)
        for name in ("wheel_radius", "wheel_separation", "max_linear_speed", "max_wheel_accel", "motor_force",
                     "rest_height", "footprint_radius"):
            require(getattr(self, name) > 0, f"robot {name} must be positive")


@dataclass(frozen=True)
class CameraConfig:
    """The follower's forward camera: the Kinect RGB frame of the TurtleBot-2 description."""

    width: int = 640  # px
    height: int = 480  # px
    hfov_deg: float = 60.0  # horizontal field of view (TurtleBot Gazebo camera)
    mount_x: float = -0.087  # m, ahead of the base centre (negative: behind)
    mount_z: float = 0.297  # m, above the floor
    near: float = 0.05  # m, clip plane
    far: float = 8.0  # m, clip plane

    def __post_init__(self) -> None:
        require_finite(self)
        require(self.width >= MIN_IMAGE_WIDTH and self.height >= MIN_IMAGE_HEIGHT,
                f"image size {self.width}x{self.height} is too small to render; "
                f"use at least {MIN_IMAGE_WIDTH}x{MIN_IMAGE_HEIGHT}")
        require(self.width <= MAX_IMAGE_SIDE and self.height <= MAX_IMAGE_SIDE,
                f"image size {self.width}x{self.height} is too large to render; use at most "
                f"{MAX_IMAGE_SIDE}x{MAX_IMAGE_SIDE}")
        require(10.0 <= self.hfov_deg <= 150.0, f"camera field of view {self.hfov_deg} deg is outside 10..150")
        require(0 < self.near < self.far, f"camera clip planes {self.near}..{self.far} m must satisfy 0 < near < far")

    @property
    def vfov_deg(self) -> float:
        half = math.tan(math.radians(self.hfov_deg) / 2) * self.height / self.width
        return math.degrees(2 * math.atan(half))

    @property
    def focal_px(self) -> float:
        return (self.width / 2) / math.tan(math.radians(self.hfov_deg) / 2)

    def intrinsics(self) -> list[list[float]]:
        """The 3x3 pinhole matrix K of the rendered image (square pixels, centred)."""
        f = self.focal_px
        return [[f, 0.0, self.width / 2], [0.0, f, self.height / 2], [0.0, 0.0, 1.0]]


@dataclass(frozen=True)
class ArenaConfig:
    """An indoor room with a textured floor and walls, no obstacles (the paper's Figure 5)."""

    size: float = 10.0  # m, side of the square room
    wall_height: float = 2.5  # m
    wall_segments: int = 5  # textured panels per wall, so backgrounds differ along a wall
    margin: float = 0.6  # m, closest a robot may come to a wall before the pair is moved
    light_direction: tuple[float, float, float] = (0.4, 0.3, 1.0)
    texture_seed: int = 7  # the room's look; fixed so every position sees the same room

    def __post_init__(self) -> None:
        require_finite(self)
        require_seeds(self)
        require(6.0 <= self.size <= 100.0, f"arena size {self.size} m is outside 6..100 m")
        require(self.wall_height > 0, f"arena wall height {self.wall_height} m must be positive")
        require(1 <= self.wall_segments <= 100, f"arena wall segments {self.wall_segments} is outside 1..100")
        require(0 <= self.margin < self.size / 2, f"arena margin {self.margin} m is outside 0..half the size")
        require(len(self.light_direction) == 3 and any(self.light_direction),
                f"arena light direction {self.light_direction} must be three numbers, not all 0")


@dataclass(frozen=True)
class SimConfig:
    """Everything the simulated scene needs."""

    robot: RobotConfig = field(default_factory=RobotConfig)
    camera: CameraConfig = field(default_factory=CameraConfig)
    arena: ArenaConfig = field(default_factory=ArenaConfig)
    physics_hz: int = 100  # physics steps per simulated second (measured: drives within 3 mm of 240 Hz)
    settle_seconds: float = 0.05  # still time after a drive so the robot rests before a frame

    def __post_init__(self) -> None:
        require_finite(self)
        require(20 <= self.physics_hz <= 1000, f"--physics-hz {self.physics_hz} is outside 20..1000")
        require(0 <= self.settle_seconds <= 5, f"settle seconds {self.settle_seconds} is outside 0..5")
