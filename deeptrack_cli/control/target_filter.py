"""A Kalman filter of the target on a turn, in the follower's own odometry frame.

The network reads the target's pose from every pair, but each reading stands alone: its
relative heading in particular is poor (the TurtleBot is nearly round, so heading shows only
in how the target moves), and a heading error goes straight into the feed-forward term.
Placed in a fixed frame (the follower's odometry, integrated from its own velocity), a
sequence of position readings shows the target's velocity vector directly. The filter keeps
the target's position, velocity and turn rate there, [x, y, vx, vy, w], moving on a
coordinated turn (the velocity vector rotates at w; a constant-velocity model lags a turning
target by several degrees), with white-noise acceleration and angular acceleration, and takes
three measurements per reading (an extended Kalman filter: the prediction is non-linear in w,
and so is the speed):

- position, from distance and bearing (range noise along the line of sight, bearing noise
  across it);
- speed, the length of the velocity vector (a direction-free measurement: the network's
  heading would pin the vector to a wrong direction);
- turn rate, the network's w.

The network's relative heading only starts the filter, with a wide spread; from then on the
track of positions gives the direction of motion.

``estimate`` gives the filtered state in the follower's current frame: distance, bearing,
the heading of the velocity vector and the speed. The follower takes the velocity from it and
the distance and bearing from the newest reading, which lag nothing (filtered positions lag a
target that changes speed, and the readings' own errors are small). Between readings (or
while the target is out of view) the state is only predicted.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from deeptrack_cli.control.law import TargetEstimate
from deeptrack_cli.domain.frames import rotation

MIN_POLAR_DISTANCE = 0.05  # m: a predicted position nearer than this is given this distance in polar form


@dataclass(frozen=True)
class FilterNoise:
    """Standard deviations of the filter's models (chosen on tuning seeds: docs/benchmarks.md)."""

    range_m: float = 0.07  # of a distance reading
    bearing_deg: float = 1.0  # of a bearing reading
    speed: float = 0.08  # m/s, of a speed reading
    heading_deg: float = 45.0  # of the relative-heading reading that starts the filter
    turn_rate: float = 0.3  # rad/s, of a turn-rate reading
    accel: float = 0.3  # m/s^2, the target's acceleration (process noise)
    turn_accel: float = 0.5  # rad/s^2, the target's angular acceleration (process noise)
    min_speed: float = 0.05  # m/s: below it the speed reading is not used (its direction is undefined)


class TargetFilter:
    """The target's [x, y, vx, vy, w] in the follower's odometry frame, and the follower's pose there."""

    def __init__(self, noise: FilterNoise = FilterNoise()):
        self.noise = noise
        self.reset()

    def reset(self) -> None:
        self.pose = np.zeros(3)  # the follower's [x, y, heading] in its odometry frame
        self.state: np.ndarray | None = None
        self.covariance = np.eye(5)

    @property
    def started(self) -> bool:
        return self.state is not None

    @property
    def turn_rate(self) -> float:
        """The target's filtered turn rate, rad/s."""
        assert self.state is not None, "no reading yet"
        return float(self.state[4])

    def predict(self, own_velocity: np.ndarray, dt: float) -> None:
        """Move the follower by its own (v, w) for ``dt`` seconds and the target along its turn."""
        if dt <= 0:
            return
        self.pose = drive_arc(self.pose, float(own_velocity[0]), float(own_velocity[1]), dt)
        if self.state is None:
            return
        jacobian = _turn_jacobian(self.state, dt)
        self.state = _turn(self.state, dt)
        self.covariance = jacobian @ self.covariance @ jacobian.T + self._process(dt)

    def update(self, reading: TargetEstimate, turn_rate: float) -> None:
        """Take one reading: distance, bearing, relative heading and speed in the follower's frame,
        and the target's turn rate. The heading only starts the filter (see the module's text)."""
        position, position_cov = self._position_measurement(reading.distance, reading.bearing, self.noise.range_m,
                                                            self.noise.bearing_deg)
        if self.state is None:
            self._start(position, position_cov, reading, turn_rate)
            return
        self._correct(np.eye(5)[:2], position, position_cov)
        speed = math.hypot(self.state[2], self.state[3])
        if speed > self.noise.min_speed:  # |v| is a direction-free measurement of the velocity
            jacobian = np.array([[0.0, 0.0, self.state[2] / speed, self.state[3] / speed, 0.0]])
            self._correct(jacobian, np.array([max(reading.speed, 0.0) - speed]) + jacobian @ self.state,
                          np.array([[self.noise.speed ** 2]]))
        self._correct(np.eye(5)[4:], np.array([turn_rate]), np.array([[self.noise.turn_rate ** 2]]))

    def update_position(self, distance: float, bearing: float, range_m: float, bearing_deg: float) -> None:
        """Take a reading of the target's position only (a detector's: no speed, no turn rate), with
        its own spread: ``range_m`` along the line of sight, ``bearing_deg`` across it."""
        assert self.state is not None, "a position reading only corrects a started filter"
        position, position_cov = self._position_measurement(distance, bearing, range_m, bearing_deg)
        self._correct(np.eye(5)[:2], position, position_cov)

    def predicted_position(self) -> tuple[float, float, np.ndarray]:
        """(distance m, bearing rad, their 2x2 covariance): where the target should be now, in the
        follower's current frame (the position part of the covariance, carried into polar form)."""
        assert self.state is not None, "no reading yet"
        back = rotation(-self.pose[2])
        forward, left = back @ (self.state[:2] - self.pose[:2])
        distance = max(math.hypot(forward, left), MIN_POLAR_DISTANCE)
        polar = np.array([[forward / distance, left / distance],
                          [-left / distance ** 2, forward / distance ** 2]]) @ back
        return distance, math.atan2(left, forward), polar @ self.covariance[:2, :2] @ polar.T

    def _start(self, position: np.ndarray, position_cov: np.ndarray, reading: TargetEstimate,
               turn_rate: float) -> None:
        speed = max(reading.speed, 0.0)
        along = rotation(self.pose[2] + reading.heading)
        across = max(speed, self.noise.min_speed) * math.radians(self.noise.heading_deg)
        self.state = np.concatenate([position, along @ np.array([speed, 0.0]), [turn_rate]])
        self.covariance = np.zeros((5, 5))
        self.covariance[:2, :2] = position_cov
        self.covariance[2:4, 2:4] = along @ np.diag([self.noise.speed ** 2, across ** 2]) @ along.T
        self.covariance[4, 4] = self.noise.turn_rate ** 2

    def _correct(self, observe: np.ndarray, measured: np.ndarray, noise: np.ndarray) -> None:
        """The Kalman update for a measurement ``observe @ state`` (linearised where it is not linear)."""
        innovation_cov = observe @ self.covariance @ observe.T + noise
        gain = self.covariance @ observe.T @ np.linalg.inv(innovation_cov)
        self.state = self.state + gain @ (measured - observe @ self.state)
        self.covariance = (np.eye(5) - gain @ observe) @ self.covariance

    def _process(self, dt: float) -> np.ndarray:
        block = self.noise.accel ** 2 * np.array([[dt ** 4 / 4, dt ** 3 / 2], [dt ** 3 / 2, dt ** 2]])
        process = np.zeros((5, 5))
        process[np.ix_([0, 2], [0, 2])] = block
        process[np.ix_([1, 3], [1, 3])] = block
        process[4, 4] = (self.noise.turn_accel * dt) ** 2
        return process

    def estimate(self) -> TargetEstimate:
        """The filtered target in the follower's current frame."""
        assert self.state is not None, "no reading yet"
        back = rotation(-self.pose[2])
        forward, left = back @ (self.state[:2] - self.pose[:2])
        vx, vy = back @ self.state[2:4]
        return TargetEstimate(math.hypot(forward, left), math.atan2(left, forward), math.atan2(vy, vx),
                              math.hypot(vx, vy))

    def _position_measurement(self, d: float, b: float, range_m: float,
                              bearing_deg: float) -> tuple[np.ndarray, np.ndarray]:
        world = rotation(self.pose[2] + b)  # line of sight, then across it
        spread = np.diag([range_m ** 2, (d * math.radians(bearing_deg)) ** 2])
        return self.pose[:2] + world @ np.array([d, 0.0]), world @ spread @ world.T


def drive_arc(pose: np.ndarray, v: float, w: float, dt: float) -> np.ndarray:
    """A unicycle's pose after driving (v, w) for dt (the exact arc)."""
    x, y, theta = pose
    if abs(w) < 1e-9:
        return np.array([x + v * dt * math.cos(theta), y + v * dt * math.sin(theta), theta])
    radius = v / w
    new_theta = theta + w * dt
    return np.array([x + radius * (math.sin(new_theta) - math.sin(theta)),
                     y - radius * (math.cos(new_theta) - math.cos(theta)), new_theta])


def _turn(state: np.ndarray, dt: float) -> np.ndarray:
    """The target's state after ``dt`` on its current turn (a straight line when w is 0)."""
    x, y, vx, vy, w = state
    angle = w * dt
    if abs(angle) < 1e-6:
        sin_term, cos_term = dt, 0.0  # sin(w dt)/w and (1 - cos(w dt))/w as w -> 0
    else:
        sin_term, cos_term = math.sin(angle) / w, (1 - math.cos(angle)) / w
    c, s = math.cos(angle), math.sin(angle)
    return np.array([x + sin_term * vx - cos_term * vy, y + cos_term * vx + sin_term * vy,
                     c * vx - s * vy, s * vx + c * vy, w])


def _turn_jacobian(state: np.ndarray, dt: float, step: float = 1e-5) -> np.ndarray:
    """d _turn / d state by central differences (five states: cheap, and exact enough)."""
    columns = []
    for i in range(5):
        delta = np.zeros(5)
        delta[i] = step
        columns.append((_turn(state + delta, dt) - _turn(state - delta, dt)) / (2 * step))
    return np.stack(columns, axis=1)
