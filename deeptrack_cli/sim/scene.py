"""A PyBullet client holding the arena, the target and the follower with its camera."""

from __future__ import annotations

import numpy as np

from deeptrack_cli.configs.sim import SimConfig
from deeptrack_cli.sim.arena import build_arena
from deeptrack_cli.sim.bullet import p
from deeptrack_cli.sim.camera import Camera
from deeptrack_cli.sim.pose import compose
from deeptrack_cli.sim.robot import Robot

TARGET_TINT = (0.30, 0.30, 0.33, 1.0)


class Scene:
    """Two TurtleBot-2 robots in the room; every PyBullet call names this scene's client.

    Use as a context manager, or call ``close``: each scene owns its own DIRECT client, so
    several scenes can live in one process.
    """

    def __init__(self, config: SimConfig):
        self.config = config
        self.client = p.connect(p.DIRECT)
        p.setGravity(0, 0, -9.81, physicsClientId=self.client)
        p.setTimeStep(1.0 / config.physics_hz, physicsClientId=self.client)
        build_arena(self.client, config.arena)
        self.follower = Robot(self.client, config.robot, np.array([0.0, 0.0, 0.0]))
        self.target = Robot(self.client, config.robot, np.array([2.0, 0.0, 0.0]), color=TARGET_TINT)
        self.camera = Camera(self.client, config.camera, config.arena)

    def __enter__(self) -> Scene:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        if self.client is not None and p.isConnected(self.client):
            p.disconnect(self.client)
        self.client = None

    @property
    def dt(self) -> float:
        return 1.0 / self.config.physics_hz

    def step(self, count: int = 1) -> None:
        for _ in range(count):
            p.stepSimulation(physicsClientId=self.client)

    def drive(self, robot: Robot, v: float, w: float, seconds: float) -> None:
        """Send (v, w) to ``robot`` for ``seconds`` within its acceleration limit, then stop.

        The other robot sleeps meanwhile: it stays exactly where it stands (an awake robot
        creeps by about a millimetre per step on its frictionless caster) and costs the
        physics step nothing. The robot comes to rest before
        this returns, so the frame taken next shows it standing.
        """
        for other in (self.follower, self.target):
            other.hold_asleep(other is not robot)
        profile, left, right = robot.drive_profile(v, w, seconds, self.dt)
        sent = None
        for fraction in profile:
            if fraction != sent:  # the hold phase repeats one command: send it once
                robot.set_wheel_speeds(fraction * left, fraction * right)
                sent = fraction
            p.stepSimulation(physicsClientId=self.client)
        robot.set_wheel_speeds(0.0, 0.0)
        self.step(int(round(self.config.settle_seconds * self.config.physics_hz)))

    def place_target_relative(self, forward: float, lateral: float) -> np.ndarray:
        """Put the target at (forward, lateral) from the follower, same heading; its pose."""
        pose = compose(self.follower.pose(), forward, lateral)
        self.target.place(pose)
        return pose

    def capture(self) -> tuple[np.ndarray, np.ndarray]:
        """The follower's frame and the target's mask in it."""
        rgb, ids = self.camera.capture(self.follower.pose())
        return rgb, ids == self.target.body
