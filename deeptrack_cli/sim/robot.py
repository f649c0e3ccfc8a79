"""A TurtleBot-2 in PyBullet, driven by wheel velocity control from a commanded (v, w)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from importlib import resources

import numpy as np

from deeptrack_cli.configs.sim import RobotConfig
from deeptrack_cli.sim.bullet import p

LEFT_WHEEL = "wheel_left_joint"
RIGHT_WHEEL = "wheel_right_joint"
HEIGHT = 0.414  # m, the top of its top plate (turtlebot2.urdf: at 0.41 m, 8 mm thick), what passes over it clears


def urdf_path() -> str:
    """The shipped TurtleBot-2 URDF (package data)."""
    return str(resources.files("deeptrack_cli.urdf") / "turtlebot2.urdf")


@dataclass(frozen=True)
class WheelRamp:
    """Both rim speeds moving linearly from ``start`` to ``target`` over ``duration`` seconds.

    Times are on the robot's motion clock (seconds since it last started from rest), so a
    drive from rest and the stop after it use one time origin, as a profile planned whole
    would. Both wheels change in proportion: a ramp keeps the commanded arc's curvature.
    """

    start: tuple[float, float]
    target: tuple[float, float]
    begin: float
    duration: float

    def speeds(self, t: float) -> tuple[float, float]:
        if self.duration <= 0:
            return self.target
        up = min(max((t - self.begin) / self.duration, 0.0), 1.0)
        down = min(max((self.begin + self.duration - t) / self.duration, 0.0), 1.0)
        return (self.start[0] * down + self.target[0] * up, self.start[1] * down + self.target[1] * up)

    def end(self) -> float:
        return self.begin + self.duration


REST = WheelRamp((0.0, 0.0), (0.0, 0.0), 0.0, 0.0)


class Robot:
    """One TurtleBot-2 body in a PyBullet client."""

    def __init__(self, client: int, config: RobotConfig, pose: np.ndarray, dt: float, color: tuple | None = None):
        self.client = client
        self.config = config
        self.dt = dt  # s, one physics step
        self.body = p.loadURDF(
            urdf_path(), basePosition=[float(pose[0]), float(pose[1]), config.rest_height],
            baseOrientation=p.getQuaternionFromEuler([0, 0, float(pose[2])], physicsClientId=client),
            useFixedBase=False, physicsClientId=client,
        )
        joints = {
            p.getJointInfo(self.body, j, physicsClientId=client)[1].decode(): j
            for j in range(p.getNumJoints(self.body, physicsClientId=client))
        }
        self.left, self.right = joints[LEFT_WHEEL], joints[RIGHT_WHEEL]
        # PyBullet reports and resets the base by its centre of mass; poses here are the
        # base frame on the floor under the base centre, so convert with this offset.
        self.com_offset = np.array(p.getDynamicsInfo(self.body, -1, physicsClientId=client)[3][:2])
        p.changeDynamics(self.body, -1, activationState=p.ACTIVATION_STATE_ENABLE_SLEEPING,
                         physicsClientId=client)
        self.ramp = REST
        self.clock_steps = 0  # physics steps since the robot last started from rest
        self.sent: tuple[float, float] | None = None
        self.place(pose)
        if color is not None:
            p.changeVisualShape(self.body, -1, rgbaColor=color, physicsClientId=client)

    def pose(self) -> np.ndarray:
        """[x, y, yaw] of the base in the world."""
        pos, orn = p.getBasePositionAndOrientation(self.body, physicsClientId=self.client)
        yaw = p.getEulerFromQuaternion(orn, physicsClientId=self.client)[2]
        c, s = np.cos(yaw), np.sin(yaw)
        ox, oy = self.com_offset
        return np.array([pos[0] - (c * ox - s * oy), pos[1] - (s * ox + c * oy), yaw])

    def place(self, pose: np.ndarray) -> None:
        """Put the robot at rest at ``pose`` (used to reset, never to move it along)."""
        yaw = float(pose[2])
        orn = p.getQuaternionFromEuler([0, 0, yaw], physicsClientId=self.client)
        c, s = np.cos(yaw), np.sin(yaw)
        ox, oy = self.com_offset
        com = [float(pose[0]) + c * ox - s * oy, float(pose[1]) + s * ox + c * oy, self.config.rest_height]
        p.resetBasePositionAndOrientation(
            self.body, com, orn,
            physicsClientId=self.client,
        )
        p.resetBaseVelocity(self.body, [0, 0, 0], [0, 0, 0], physicsClientId=self.client)
        for joint in (self.left, self.right):
            angle = p.getJointState(self.body, joint, physicsClientId=self.client)[0]
            p.resetJointState(self.body, joint, angle, 0.0, physicsClientId=self.client)
        self.ramp, self.clock_steps, self._ramp_end_steps = REST, 0, 0
        self.set_wheel_speeds(0.0, 0.0)

    def move_by(self, transform: np.ndarray) -> None:
        """Carry the robot, as it moves, by the planar rigid ``transform`` (3x3).

        Unlike ``place`` it keeps everything about the motion: the base's velocity (turned
        with the transform), tilt, wheel states and the ramp being driven, so a robot in
        the middle of an arc goes on driving it from the new spot.
        """
        yaw = math.atan2(transform[1, 0], transform[0, 0])
        c, s = math.cos(yaw), math.sin(yaw)
        pos, orn = p.getBasePositionAndOrientation(self.body, physicsClientId=self.client)
        linear, angular = p.getBaseVelocity(self.body, physicsClientId=self.client)
        new_pos = [transform[0, 0] * pos[0] + transform[0, 1] * pos[1] + transform[0, 2],
                   transform[1, 0] * pos[0] + transform[1, 1] * pos[1] + transform[1, 2], pos[2]]
        turn = p.getQuaternionFromEuler([0, 0, yaw], physicsClientId=self.client)
        _, new_orn = p.multiplyTransforms([0, 0, 0], turn, [0, 0, 0], orn, physicsClientId=self.client)

        def rotate(vec):
            return [c * vec[0] - s * vec[1], s * vec[0] + c * vec[1], vec[2]]

        p.resetBasePositionAndOrientation(self.body, new_pos, new_orn, physicsClientId=self.client)
        p.resetBaseVelocity(self.body, rotate(linear), rotate(angular), physicsClientId=self.client)

    def hold_asleep(self, asleep: bool) -> None:
        """Put the body to sleep (it does not move until touched) or wake it to drive."""
        state = p.ACTIVATION_STATE_SLEEP if asleep else p.ACTIVATION_STATE_WAKE_UP
        p.changeDynamics(self.body, -1, activationState=state, physicsClientId=self.client)

    def set_wheel_speeds(self, left: float, right: float) -> None:
        """Wheel rim speeds in m/s, sent to the velocity motors (only when they change)."""
        if self.sent == (left, right):
            return
        r = self.config.wheel_radius
        p.setJointMotorControlArray(
            self.body, [self.left, self.right], p.VELOCITY_CONTROL, targetVelocities=[left / r, right / r],
            forces=[self.config.motor_force] * 2, physicsClientId=self.client,
        )
        self.sent = (left, right)

    def rim_speeds(self, v: float, w: float) -> tuple[float, float]:
        half = self.config.wheel_separation / 2
        return v - w * half, v + w * half

    @property
    def clock(self) -> float:
        """Seconds on the motion clock at the start of the next physics step."""
        return self.clock_steps * self.dt

    def command(self, v: float, w: float) -> bool:
        """Drive towards (v, w) from now on, within the wheel acceleration limit.

        Returns True when the robot starts moving from rest (its motion clock restarts).
        """
        target = self.rim_speeds(v, w)
        from_rest = self.at_rest()
        if from_rest:
            self.clock_steps = 0
            current = (0.0, 0.0)
        else:
            current = self.ramp.speeds(self.clock)
        change = max(abs(target[0] - current[0]), abs(target[1] - current[1]))
        self.ramp = WheelRamp(current, target, self.clock, change / self.config.max_wheel_accel)
        # from this step on every midpoint lies past the ramp's end, so the speed is the target
        self._ramp_end_steps = math.ceil(self.ramp.end() / self.dt)
        return from_rest and target != (0.0, 0.0)

    def at_rest(self) -> bool:
        """Commanded to stand still and no longer ramping down."""
        return self.ramp.target == (0.0, 0.0) and (self.ramp.duration <= 0 or self.clock >= self.ramp.end())

    def apply_step(self) -> None:
        """Send the wheel speeds of the physics step about to run, and count it."""
        if self.ramp is REST:
            return
        if self.clock_steps >= self._ramp_end_steps and self.sent == self.ramp.target:
            self.clock_steps += 1  # holding a speed already sent: nothing to compute
            return
        t = (self.clock_steps + 0.5) * self.dt
        self.set_wheel_speeds(*self.ramp.speeds(t))
        self.clock_steps += 1

    def seconds_to_rest(self) -> float:
        """How long the current ramp still runs (0 when it has ended)."""
        return max(self.ramp.end() - self.clock, 0.0)
