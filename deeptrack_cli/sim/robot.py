"""A TurtleBot-2 in PyBullet, driven by wheel velocity control from a commanded (v, w)."""

from __future__ import annotations

from importlib import resources

import numpy as np

from deeptrack_cli.configs.sim import RobotConfig
from deeptrack_cli.sim.bullet import p

LEFT_WHEEL = "wheel_left_joint"
RIGHT_WHEEL = "wheel_right_joint"


def urdf_path() -> str:
    """The shipped TurtleBot-2 URDF (package data)."""
    return str(resources.files("deeptrack_cli.urdf") / "turtlebot2.urdf")


def speed_profile(peak_wheel_speed: float, max_accel: float, seconds: float, dt: float) -> np.ndarray:
    """Per-step fraction (0..1) of the command: ramp up, hold, ramp down at the limit.

    The ramp down mirrors the ramp up, so the distance covered is exactly the commanded
    speed times ``seconds``, as if the command had been held for ``seconds`` with no
    inertia. The profile lasts ``seconds`` plus one ramp.
    """
    ramp = min(peak_wheel_speed / max_accel, seconds) if peak_wheel_speed > 0 else 0.0
    steps = int(round((seconds + ramp) / dt))
    t = (np.arange(steps) + 0.5) * dt
    if ramp <= 0:
        return (t < seconds).astype(float)
    up = np.clip(t / ramp, 0.0, 1.0)
    down = np.clip((seconds + ramp - t) / ramp, 0.0, 1.0)
    return np.minimum(up, down)


class Robot:
    """One TurtleBot-2 body in a PyBullet client."""

    def __init__(self, client: int, config: RobotConfig, pose: np.ndarray, color: tuple | None = None):
        self.client = client
        self.config = config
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
        self.place(pose)
        if color is not None:
            p.changeVisualShape(self.body, -1, rgbaColor=color, physicsClientId=client)
        self.set_wheel_speeds(0.0, 0.0)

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
        self.set_wheel_speeds(0.0, 0.0)

    def hold_asleep(self, asleep: bool) -> None:
        """Put the body to sleep (it does not move until touched) or wake it to drive."""
        state = p.ACTIVATION_STATE_SLEEP if asleep else p.ACTIVATION_STATE_WAKE_UP
        p.changeDynamics(self.body, -1, activationState=state, physicsClientId=self.client)

    def set_wheel_speeds(self, left: float, right: float) -> None:
        """Wheel rim speeds in m/s, sent to the velocity motors."""
        r = self.config.wheel_radius
        p.setJointMotorControlArray(
            self.body, [self.left, self.right], p.VELOCITY_CONTROL, targetVelocities=[left / r, right / r],
            forces=[self.config.motor_force] * 2, physicsClientId=self.client,
        )

    def drive_profile(self, v: float, w: float, seconds: float, dt: float) -> tuple[np.ndarray, float, float]:
        """The per-step fraction of (v, w) this robot can follow, and the two rim speeds."""
        half = self.config.wheel_separation / 2
        left, right = v - w * half, v + w * half
        peak = max(abs(left), abs(right))
        profile = speed_profile(peak, self.config.max_wheel_accel, seconds, dt)
        return profile, left, right

