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
        self.follower = Robot(self.client, config.robot, np.array([0.0, 0.0, 0.0]), self.dt)
        self.target = Robot(self.client, config.robot, np.array([2.0, 0.0, 0.0]), self.dt, color=TARGET_TINT)
        self.steps = 0  # physics steps run since the scene was made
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

    @property
    def time(self) -> float:
        """Simulated seconds since the scene was made."""
        return self.steps * self.dt

    @property
    def robots(self) -> tuple[Robot, Robot]:
        return (self.follower, self.target)

    def command(self, robot: Robot, v: float, w: float) -> None:
        """From now on ``robot`` drives towards (v, w) within its acceleration limit (non-blocking).

        A moving command always wakes the body: Bullet puts a body that has crept slowly for a
        while to sleep on its own, and a sleeping body ignores its motors.
        """
        starts = robot.command(v, w)
        if starts or (v, w) != (0.0, 0.0):
            robot.hold_asleep(False)

    def advance(self, seconds: float) -> None:
        """Run the world for ``seconds``: every commanded robot moves at once.

        A robot standing still with nothing commanded sleeps meanwhile: it stays exactly where
        it stands (an awake robot creeps by about a millimetre per step on its frictionless
        caster) and costs the physics step nothing.
        """
        for robot in self.robots:
            if robot.at_rest():
                robot.hold_asleep(True)
        self._run(int(round(seconds / self.dt)))

    def _run(self, steps: int) -> None:
        for _ in range(steps):
            for robot in self.robots:
                robot.apply_step()
            p.stepSimulation(physicsClientId=self.client)
        self.steps += steps

    def drive(self, robot: Robot, v: float, w: float, seconds: float) -> None:
        """Send (v, w) to ``robot`` for ``seconds``, then stop it; returns once it stands still.

        Built on the non-blocking interface: the command, ``seconds`` of world time, the stop,
        the ramp down at the acceleration limit, and ``settle_seconds`` so the frame taken next
        shows it standing. The ramp down mirrors the ramp up, so the distance covered is
        exactly v times ``seconds``, as if the command had been held with no inertia. Only
        ``robot`` is awake meanwhile (see ``advance``).
        """
        for other in self.robots:
            other.hold_asleep(other is not robot)
        robot.command(v, w)
        ramp = robot.seconds_to_rest()
        moving = int(round(seconds / self.dt))
        self._run(moving)
        robot.command(0.0, 0.0)
        total = int(round((seconds + ramp) / self.dt))
        self._run(total - moving + int(round(self.config.settle_seconds * self.config.physics_hz)))

    def place_target_relative(self, forward: float, lateral: float) -> np.ndarray:
        """Put the target at (forward, lateral) from the follower, same heading; its pose."""
        pose = compose(self.follower.pose(), forward, lateral)
        self.target.place(pose)
        return pose

    def capture(self) -> tuple[np.ndarray, np.ndarray]:
        """The follower's frame and the target's mask in it."""
        rgb, ids = self.camera.capture(self.follower.pose())
        return rgb, ids == self.target.body
