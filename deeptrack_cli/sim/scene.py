"""A PyBullet client holding the arena, the target and the follower with its camera; in a drawn world,
obstacles and other robots too."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from deeptrack_cli.configs.sim import ArenaConfig, SimConfig
from deeptrack_cli.sim.arena import build_arena
from deeptrack_cli.sim.bullet import p
from deeptrack_cli.sim.camera import Camera
from deeptrack_cli.sim.obstacles import Obstacle, build_obstacles
from deeptrack_cli.sim.pose import compose
from deeptrack_cli.sim.robot import Robot
from deeptrack_cli.sim.room import RoomLook
from deeptrack_cli.streams import stream

TARGET_TINT = (0.30, 0.30, 0.33, 1.0)
OTHER_TINTS = ((0.75, 0.25, 0.2, 1.0), (0.2, 0.4, 0.8, 1.0), (0.85, 0.85, 0.82, 1.0), (0.3, 0.65, 0.35, 1.0),
               (0.85, 0.65, 0.15, 1.0), (0.55, 0.3, 0.6, 1.0))  # distractors that do not look like the target


@dataclass(frozen=True)
class Layout:
    """What the scene builds of a world: the room's look, its obstacles, its other robots."""

    look: RoomLook
    obstacles: tuple[Obstacle, ...] = ()
    distractors: tuple[np.ndarray, ...] = ()  # start poses
    same_look: bool = False  # distractors look like the target
    noise_seed: int = 0  # the camera's noise stream
    solid_walls: bool = True  # walls a robot meets (the empty world's are for the eye: the pair is relocated first)

    @classmethod
    def fixed_room(cls, arena: ArenaConfig) -> Layout:
        """The empty world's room: the arena's own textures and light, a plain camera, walls for the eye."""
        return cls(RoomLook.of_arena(arena), solid_walls=False)


class Scene:
    """Two TurtleBot-2 robots in the room; every PyBullet call names this scene's client.

    Use as a context manager, or call ``close``: each scene owns its own DIRECT client, so
    several scenes can live in one process.
    """

    def __init__(self, config: SimConfig, layout: Layout | None = None):
        """``layout``: the world's room (the empty world's fixed room when not given)."""
        layout = layout or Layout.fixed_room(config.arena)
        self.config, self.layout = config, layout
        self.client = p.connect(p.DIRECT)
        p.setGravity(0, 0, -9.81, physicsClientId=self.client)
        p.setTimeStep(1.0 / config.physics_hz, physicsClientId=self.client)
        arena = layout.look.arena(config.arena)
        self.walls = build_arena(self.client, arena, solid_walls=layout.solid_walls)[1:]
        self.obstacles = build_obstacles(self.client, list(layout.obstacles))
        self.follower = Robot(self.client, config.robot, np.array([0.0, 0.0, 0.0]), self.dt)
        self.target = Robot(self.client, config.robot, np.array([2.0, 0.0, 0.0]), self.dt, color=TARGET_TINT)
        self.distractors = [
            Robot(self.client, config.robot, pose, self.dt,
                  color=TARGET_TINT if layout.same_look else OTHER_TINTS[k % len(OTHER_TINTS)])
            for k, pose in enumerate(layout.distractors)]
        self.steps = 0  # physics steps run since the scene was made
        self.camera = Camera(self.client, config.camera, arena)
        self.noise = stream(layout.noise_seed)
        # what each body is, for the contact query every tick asks (the bodies are fixed once built)
        self.body_kinds = {self.target.body: "target", **{d.body: "distractor" for d in self.distractors},
                           **{body: "obstacle" for body in self.obstacles}, **{body: "wall" for body in self.walls}}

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
    def robots(self) -> tuple[Robot, ...]:
        """The follower, the target, then any distractors."""
        return (self.follower, self.target, *self.distractors)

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
        """The follower's frame and the target's own visible pixels in it (what occludes it hides them)."""
        rgb, ids = self.capture_ids()
        return rgb, ids == self.target.body

    def capture_ids(self) -> tuple[np.ndarray, np.ndarray]:
        """The follower's frame (exposed as a drawn room's camera does) and the body id of every pixel."""
        rgb, ids = self.camera.capture(self.follower.pose())
        return self.layout.look.expose(rgb, self.noise), ids

    def touched_by(self, robot: Robot) -> str | None:
        """What ``robot`` is in contact with — 'target', 'distractor', 'obstacle', 'wall' — or None (the
        floor aside); one contact query, the target named first when it touches several things."""
        touched = {self.body_kinds.get(point[2])
                   for point in p.getContactPoints(bodyA=robot.body, physicsClientId=self.client)}
        return next((kind for kind in ("target", "distractor", "obstacle", "wall") if kind in touched), None)
