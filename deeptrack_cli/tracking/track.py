"""One robot's track: the target filter's coordinated-turn Kalman filter, kept in the follower's odometry frame.

The state is the one the target filter keeps, [x, y, vx, vy, w] in the follower's odometry frame
(control/target_filter.py, whose text says why a fixed frame and a coordinated turn): there the
follower's own motion moves nothing, so a still robot stays still however the follower drives,
and a robot's velocity is its own. Every track of a tracker shares one ``Odometry`` (the follower's
pose in that frame), through which a track is read in the follower's current frame.

The motion model is the target filter's ``_turn``, written here over many states at once (a
tracker predicts all its tracks together, with the Jacobian in closed form); tests pin both to
the target filter's own functions. A track with no sighting is only predicted, so its spread
grows with the process noise and the gate on it widens: a robot that was hidden is found again
where its track has carried it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from deeptrack_cli.control.target_filter import MIN_POLAR_DISTANCE, drive_arc
from deeptrack_cli.perception.record import Sighting
from deeptrack_cli.tracking.config import TrackerConfig

STRAIGHT_ANGLE = 1e-6  # rad: a turn of less than this in one step is taken straight (as the target filter's _turn)


def rotation(theta: float) -> np.ndarray:
    c, s = math.cos(theta), math.sin(theta)
    return np.array([[c, -s], [s, c]])


@dataclass
class Odometry:
    """The follower's [x, y, heading] in its odometry frame, integrated from its own velocity."""

    pose: np.ndarray = field(default_factory=lambda: np.zeros(3))

    def drive(self, v: float, w: float, dt: float) -> None:
        self.pose = drive_arc(self.pose, v, w, dt)

    def to_follower(self, points: np.ndarray) -> np.ndarray:
        """(..., 2) odometry-frame points as (forward, left) in the follower's current frame."""
        return (points - self.pose[:2]) @ rotation(self.pose[2])

    def to_odometry(self, forward: float, left: float) -> np.ndarray:
        return self.pose[:2] + rotation(self.pose[2]) @ np.array([forward, left])


def _turn_terms(w: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """sin(w dt)/w, (1 - cos(w dt))/w, cos(w dt), sin(w dt) per state (their straight limits where w dt ~ 0)."""
    angle = w * dt
    straight = np.abs(angle) < STRAIGHT_ANGLE
    safe_w = np.where(straight, 1.0, w)
    sin_term = np.where(straight, dt, np.sin(angle) / safe_w)
    cos_term = np.where(straight, 0.0, (1 - np.cos(angle)) / safe_w)
    return sin_term, cos_term, np.cos(angle), np.sin(angle)


def turn_many(states: np.ndarray, dt: float | np.ndarray) -> np.ndarray:
    """(K, 5) states after ``dt`` on their turns: the target filter's ``_turn``, row by row."""
    x, y, vx, vy, w = states.T
    sin_term, cos_term, c, s = _turn_terms(w, dt)
    return np.stack([x + sin_term * vx - cos_term * vy, y + cos_term * vx + sin_term * vy,
                     c * vx - s * vy, s * vx + c * vy, w], axis=1)


def turn_jacobians(states: np.ndarray, dt: float) -> np.ndarray:
    """(K, 5, 5) d turn_many / d state, in closed form (the target filter differences its _turn numerically)."""
    _, _, vx, vy, w = states.T
    sin_term, cos_term, c, s = _turn_terms(w, dt)
    straight = np.abs(w * dt) < STRAIGHT_ANGLE
    safe_w = np.where(straight, 1.0, w)
    d_sin_term = np.where(straight, 0.0, (dt * c - sin_term) / safe_w)  # d/dw of sin(w dt)/w
    d_cos_term = np.where(straight, dt ** 2 / 2, (dt * s - cos_term) / safe_w)  # d/dw of (1 - cos(w dt))/w
    jacobians = np.zeros((len(states), 5, 5))
    jacobians[:, 0, 0] = jacobians[:, 1, 1] = jacobians[:, 4, 4] = 1.0
    jacobians[:, 0, 2], jacobians[:, 0, 3] = sin_term, -cos_term
    jacobians[:, 1, 2], jacobians[:, 1, 3] = cos_term, sin_term
    jacobians[:, 2, 2], jacobians[:, 2, 3], jacobians[:, 3, 2], jacobians[:, 3, 3] = c, -s, s, c
    jacobians[:, 0, 4] = d_sin_term * vx - d_cos_term * vy
    jacobians[:, 1, 4] = d_cos_term * vx + d_sin_term * vy
    jacobians[:, 2, 4] = -dt * (s * vx + c * vy)
    jacobians[:, 3, 4] = dt * (c * vx - s * vy)
    return jacobians


def process_noise(dt: float, accel: float, turn_accel: float) -> np.ndarray:
    """(5, 5) white-noise acceleration on x and y, angular acceleration on w (the target filter's)."""
    block = accel ** 2 * np.array([[dt ** 4 / 4, dt ** 3 / 2], [dt ** 3 / 2, dt ** 2]])
    process = np.zeros((5, 5))
    process[np.ix_([0, 2], [0, 2])] = block
    process[np.ix_([1, 3], [1, 3])] = block
    process[4, 4] = (turn_accel * dt) ** 2
    return process


def to_polar(follower_points: np.ndarray, odometry: Odometry,
             covariances: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(distance (K,), bearing (K,), (K, 2, 2) covariance in (distance, bearing)) of K positions given as
    (forward, left) in the follower's frame with their (K, 2, 2) odometry-frame covariances."""
    forward, left = follower_points[:, 0], follower_points[:, 1]
    distance = np.maximum(np.hypot(forward, left), MIN_POLAR_DISTANCE)
    polar = np.empty((len(distance), 2, 2))
    polar[:, 0, 0], polar[:, 0, 1] = forward / distance, left / distance
    polar[:, 1, 0], polar[:, 1, 1] = -left / distance ** 2, forward / distance ** 2
    carried = polar @ rotation(odometry.pose[2]).T  # odometry frame -> follower frame -> polar
    return distance, np.arctan2(left, forward), carried @ covariances @ carried.transpose(0, 2, 1)


def sighting_measurement(sighting: Sighting, odometry: Odometry,
                         config: TrackerConfig) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(observe, measured, noise) of one sighting in the odometry frame: its position (range noise along the
    line of sight, bearing noise across it), and its velocity vector and turn rate where it carries them."""
    distance, bearing = sighting.distance, sighting.bearing
    range_var, bearing_var = config.sighting_covariance(distance)
    sight = rotation(odometry.pose[2] + bearing)
    position = odometry.pose[:2] + sight[:, 0] * distance
    position_noise = sight @ np.diag([range_var, distance ** 2 * bearing_var]) @ sight.T
    if sighting.heading is None or sighting.velocity is None:
        return np.eye(5)[:2], position, position_noise
    speed, turn_rate = sighting.velocity
    along = rotation(odometry.pose[2] + sighting.heading)
    across_sd = max(abs(speed), config.min_speed) * math.radians(config.heading_deg)
    noise = np.zeros((5, 5))
    noise[:2, :2] = position_noise
    noise[2:4, 2:4] = along @ np.diag([config.speed_sd ** 2, across_sd ** 2]) @ along.T
    noise[4, 4] = config.turn_rate_sd ** 2
    return np.eye(5), np.concatenate([position, along[:, 0] * speed, [turn_rate]]), noise


@dataclass(eq=False)
class Track:
    """One robot: its filter (state and covariance in the odometry frame) and its life (hits, time unmatched)."""

    id: int
    state: np.ndarray  # (5,) [x, y, vx, vy, w] in the odometry frame: m, m/s, rad/s
    covariance: np.ndarray  # (5, 5)
    odometry: Odometry  # the follower's pose, shared by every track of one tracker
    hits: int = 1  # sightings taken, the first included
    since_matched: float = 0.0  # s since it last took a sighting
    confirmed: bool = False
    matched: bool = True  # whether it took a sighting in the latest frame
    last_identity: int | None = None  # the identity of the last sighting it took (the truth's; None otherwise)

    @classmethod
    def start(cls, track_id: int, sighting: Sighting, odometry: Odometry, config: TrackerConfig) -> Track:
        """A tentative track from one sighting: unknown motion is zero with a wide spread, then corrected
        with the sighting's velocity and turn rate where it carries them."""
        observe, measured, noise = sighting_measurement(sighting, odometry, config)
        state = np.zeros(5)
        state[:2] = measured[:2]
        covariance = np.diag([0.0, 0.0, config.birth_speed_sd ** 2, config.birth_speed_sd ** 2,
                              config.birth_turn_rate_sd ** 2])
        covariance[:2, :2] = noise[:2, :2]
        track = cls(track_id, state, covariance, odometry, confirmed=config.confirm_hits <= 1,
                    last_identity=sighting.identity)
        if len(measured) == 5:
            track._correct(observe[2:], measured[2:], noise[2:, 2:])
        return track

    def take(self, sighting: Sighting, config: TrackerConfig) -> None:
        """Correct the filter with a sighting matched to this track, and count the match."""
        self._correct(*sighting_measurement(sighting, self.odometry, config))
        self.hits += 1
        self.since_matched = 0.0
        self.matched = True
        self.confirmed = self.confirmed or self.hits >= config.confirm_hits
        self.last_identity = sighting.identity

    def _correct(self, observe: np.ndarray, measured: np.ndarray, noise: np.ndarray) -> None:
        """The Kalman update for a measurement ``observe @ state`` (the target filter's)."""
        innovation_cov = observe @ self.covariance @ observe.T + noise
        gain = np.linalg.solve(innovation_cov, observe @ self.covariance).T
        self.state = self.state + gain @ (measured - observe @ self.state)
        self.covariance = (np.eye(5) - gain @ observe) @ self.covariance

    def position(self) -> np.ndarray:
        """(forward, left) m in the follower's current frame."""
        return self.odometry.to_follower(self.state[:2])

    def velocity(self) -> np.ndarray:
        """The robot's own velocity over the ground, (forward, left) m/s along the follower's current axes."""
        return self.state[2:4] @ rotation(self.odometry.pose[2])

    def heading(self) -> float:
        """rad: the direction of the robot's motion relative to the follower's heading."""
        forward, left = self.velocity()
        return math.atan2(left, forward)

    def speed(self) -> float:
        return math.hypot(self.state[2], self.state[3])

    @property
    def turn_rate(self) -> float:
        return float(self.state[4])

    def covariance_of_position(self) -> np.ndarray:
        """(2, 2) spread of the position in (distance m, bearing rad) from the follower."""
        return to_polar(self.position()[None], self.odometry, self.covariance[None, :2, :2])[2][0]
