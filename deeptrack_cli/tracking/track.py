"""One robot's track: a coordinated-turn Kalman filter, kept in the follower's odometry frame.

The state is [x, y, vx, vy, w] in the follower's odometry frame (integrated from its own
velocity): there the follower's own motion moves nothing, so a still robot stays still however
the follower drives, a robot's velocity is its own, and a sequence of position readings shows
its velocity vector directly (a network's relative heading is poor: the TurtleBot is nearly
round, so its heading shows only in how it moves). The velocity vector rotates at w (a
coordinated turn: a constant-velocity model lags a turning robot by several degrees), with
white-noise acceleration and angular acceleration (an extended Kalman filter: the prediction is
non-linear in w). Every track of a tracker shares one ``Odometry`` (the follower's pose in that
frame), through which a track is read in the follower's current frame.

The motion model is written over many states at once (a tracker predicts all its tracks
together, with the Jacobian in closed form); tests pin both to a one-state reference. A track
with no sighting is only predicted, so its spread grows with the process noise and the gate on it
widens: a robot that was hidden is found again where its track has carried it.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np

from deeptrack_cli.domain.frames import rotation, to_frame
from deeptrack_cli.domain.motion import drive_arc
from deeptrack_cli.perception.record import Box, Sighting
from deeptrack_cli.tracking.config import TrackerConfig

STRAIGHT_ANGLE = 1e-6  # rad: a turn of less than this in one step is taken straight
MIN_POLAR_DISTANCE = 0.05  # m: a predicted position nearer than this is given this distance in polar form
POSITION, MOTION, WHOLE = slice(0, 2), slice(2, 5), slice(0, 5)  # parts of the state [x, y, vx, vy, w]


@dataclass
class Odometry:
    """The follower's [x, y, heading] in its odometry frame, integrated from its own velocity."""

    pose: np.ndarray = field(default_factory=lambda: np.zeros(3))

    def drive(self, v: float, w: float, dt: float) -> None:
        self.pose = drive_arc(self.pose, v, w, dt)

    def to_follower(self, points: np.ndarray) -> np.ndarray:
        """(..., 2) odometry-frame points as (forward, left) in the follower's current frame."""
        return to_frame(self.pose, points)


def _turn_terms(w: np.ndarray, dt: float) -> tuple[np.ndarray, ...]:
    """Per state: sin(w dt)/w, (1 - cos(w dt))/w, their derivatives in w, cos(w dt) and sin(w dt) (the straight
    limits where w dt ~ 0, as the target filter's _turn takes them)."""
    angle = w * dt
    c, s = np.cos(angle), np.sin(angle)
    straight = np.abs(angle) < STRAIGHT_ANGLE
    if not straight.any():  # the usual case: no masks to pay for
        sin_term, cos_term = s / w, (1 - c) / w
        return sin_term, cos_term, (dt * c - sin_term) / w, (dt * s - cos_term) / w, c, s
    safe_w = np.where(straight, 1.0, w)
    sin_term = np.where(straight, dt, s / safe_w)
    cos_term = np.where(straight, 0.0, (1 - c) / safe_w)
    d_sin_term = np.where(straight, 0.0, (dt * c - sin_term) / safe_w)
    d_cos_term = np.where(straight, dt ** 2 / 2, (dt * s - cos_term) / safe_w)
    return sin_term, cos_term, d_sin_term, d_cos_term, c, s


def _turned(states: np.ndarray, terms: tuple[np.ndarray, ...]) -> np.ndarray:
    x, y, vx, vy, w = states.T
    sin_term, cos_term, _, _, c, s = terms
    return np.stack([x + sin_term * vx - cos_term * vy, y + cos_term * vx + sin_term * vy,
                     c * vx - s * vy, s * vx + c * vy, w], axis=1)


def _jacobians(states: np.ndarray, dt: float, terms: tuple[np.ndarray, ...]) -> np.ndarray:
    vx, vy = states[:, 2], states[:, 3]
    sin_term, cos_term, d_sin_term, d_cos_term, c, s = terms
    one, zero = np.ones(len(states)), np.zeros(len(states))
    return np.array([[one, zero, sin_term, -cos_term, d_sin_term * vx - d_cos_term * vy],
                     [zero, one, cos_term, sin_term, d_cos_term * vx + d_sin_term * vy],
                     [zero, zero, c, -s, -dt * (s * vx + c * vy)],
                     [zero, zero, s, c, dt * (c * vx - s * vy)],
                     [zero, zero, zero, zero, one]]).transpose(2, 0, 1)


def turn_many(states: np.ndarray, dt: float) -> np.ndarray:
    """(K, 5) states after ``dt`` on their turns: the target filter's ``_turn``, row by row."""
    return _turned(states, _turn_terms(states[:, 4], dt))


def turn_jacobians(states: np.ndarray, dt: float) -> np.ndarray:
    """(K, 5, 5) d turn_many / d state, in closed form (the target filter differences its _turn numerically)."""
    return _jacobians(states, dt, _turn_terms(states[:, 4], dt))


@lru_cache(maxsize=16)
def process_noise(dt: float, accel: float, turn_accel: float) -> np.ndarray:
    """(5, 5) white-noise acceleration on x and y, angular acceleration on w (the target filter's); read-only,
    kept for the few frame intervals a tracker sees."""
    block = accel ** 2 * np.array([[dt ** 4 / 4, dt ** 3 / 2], [dt ** 3 / 2, dt ** 2]])
    process = np.zeros((5, 5))
    process[np.ix_([0, 2], [0, 2])] = block
    process[np.ix_([1, 3], [1, 3])] = block
    process[4, 4] = (turn_accel * dt) ** 2
    process.flags.writeable = False
    return process


def predict_many(states: np.ndarray, covariances: np.ndarray, dt: float, accel: float,
                 turn_accel: float) -> tuple[np.ndarray, np.ndarray]:
    """(K, 5) states and (K, 5, 5) covariances after ``dt`` on their turns (the extended Kalman prediction)."""
    terms = _turn_terms(states[:, 4], dt)
    jacobians = _jacobians(states, dt, terms)
    covariances = jacobians @ covariances @ jacobians.transpose(0, 2, 1) + process_noise(dt, accel, turn_accel)
    return _turned(states, terms), covariances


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


def _spread(c: float, s: float, along_var: float, across_var: float) -> tuple[tuple[float, float], ...]:
    """The 2x2 covariance with ``along_var`` along the unit direction (c, s) and ``across_var`` across it."""
    cross = (along_var - across_var) * c * s
    return (along_var * c * c + across_var * s * s, cross), (cross, along_var * s * s + across_var * c * c)


def sighting_positions(sightings: Sequence[Sighting], odometry: Odometry,
                       config: TrackerConfig) -> tuple[np.ndarray, np.ndarray]:
    """(M, 2) positions of M sightings in the odometry frame and their (M, 2, 2) spread: range noise along
    the line of sight, bearing noise across it (as the target filter's). A handful a frame: plain floats."""
    x, y, theta = odometry.pose.tolist()
    bearing_rad = math.radians(config.bearing_deg)
    positions, noises = [], []
    for sighting in sightings:
        distance = sighting.distance
        sight = theta + sighting.bearing
        c, s = math.cos(sight), math.sin(sight)
        positions.append((x + distance * c, y + distance * s))
        noises.append(_spread(c, s, (config.range_m + config.range_fraction * distance) ** 2,
                              (distance * bearing_rad) ** 2))
    return np.array(positions).reshape(-1, 2), np.array(noises).reshape(-1, 2, 2)


def sighting_motions(sightings: Sequence[Sighting], odometry: Odometry,
                     config: TrackerConfig) -> tuple[np.ndarray, np.ndarray]:
    """(M, 3) [vx, vy, w] of M sightings that carry a heading and a velocity, in the odometry frame, and their
    (M, 3, 3) spread: speed noise along the heading, heading noise across it, turn-rate noise."""
    theta = float(odometry.pose[2])
    heading_rad, turn_var = math.radians(config.heading_deg), config.turn_rate_sd ** 2
    motions, noises = [], []
    for sighting in sightings:
        speed, turn_rate = sighting.velocity
        c, s = math.cos(theta + sighting.heading), math.sin(theta + sighting.heading)
        motions.append((speed * c, speed * s, turn_rate))
        (a, b), (_, d) = _spread(c, s, config.speed_sd ** 2, (max(abs(speed), config.min_speed) * heading_rad) ** 2)
        noises.append(((a, b, 0.0), (b, d, 0.0), (0.0, 0.0, turn_var)))
    return np.array(motions).reshape(-1, 3), np.array(noises).reshape(-1, 3, 3)


def carries_motion(sighting: Sighting) -> bool:
    return sighting.heading is not None and sighting.velocity is not None


def correct_part(states: np.ndarray, covariances: np.ndarray, measured: np.ndarray, noise: np.ndarray,
                 part: slice) -> tuple[np.ndarray, np.ndarray]:
    """The Kalman update of M filters at once for a measurement of the states' ``part`` (the position, the
    velocity and turn rate, or the whole state), with (M, m, m) ``noise``."""
    innovation_cov = covariances[:, part, part] + noise
    gains = np.linalg.solve(innovation_cov, covariances[:, part, :]).transpose(0, 2, 1)
    states = states + (gains @ (measured - states[:, part])[..., None])[..., 0]
    covariances = covariances - gains @ covariances[:, part, :]
    return states, (covariances + covariances.transpose(0, 2, 1)) / 2  # kept symmetric over many updates


def correct(states: np.ndarray, covariances: np.ndarray, sightings: Sequence[Sighting], odometry: Odometry,
            config: TrackerConfig) -> tuple[np.ndarray, np.ndarray]:
    """(M, 5) states and (M, 5, 5) covariances corrected with one sighting each: its position, and its velocity
    vector and turn rate where it carries them (one update of the whole state, as a frame's sightings usually
    come from one source, all with motion or all without)."""
    states, covariances = states.copy(), covariances.copy()
    positions, position_noise = sighting_positions(sightings, odometry, config)
    moving = [k for k, sighting in enumerate(sightings) if carries_motion(sighting)]
    fixed = [k for k, sighting in enumerate(sightings) if not carries_motion(sighting)]
    if fixed:
        states[fixed], covariances[fixed] = correct_part(states[fixed], covariances[fixed], positions[fixed],
                                                         position_noise[fixed], POSITION)
    if moving:
        motion, motion_noise = sighting_motions([sightings[k] for k in moving], odometry, config)
        noise = np.zeros((len(moving), 5, 5))
        noise[:, POSITION, POSITION], noise[:, MOTION, MOTION] = position_noise[moving], motion_noise
        states[moving], covariances[moving] = correct_part(states[moving], covariances[moving],
                                                           np.concatenate([positions[moving], motion], axis=1),
                                                           noise, WHOLE)
    return states, covariances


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
    last_box: Box | None = None  # px of the frame, the box of the last sighting it took (None: it gave none)
    last_place: tuple[float, float] | None = None  # (forward, left) m where the last sighting it took saw it

    @classmethod
    def start(cls, track_id: int, sighting: Sighting, odometry: Odometry, config: TrackerConfig) -> Track:
        """A tentative track from one sighting: unknown motion is zero with a wide spread, then corrected
        with the sighting's velocity and turn rate where it carries them."""
        positions, position_noise = sighting_positions([sighting], odometry, config)
        state = np.concatenate([positions[0], np.zeros(3)])
        covariance = np.diag([0.0, 0.0, config.birth_speed_sd ** 2, config.birth_speed_sd ** 2,
                              config.birth_turn_rate_sd ** 2])
        covariance[:2, :2] = position_noise[0]
        if carries_motion(sighting):
            states, covariances = correct_part(state[None], covariance[None],
                                               *sighting_motions([sighting], odometry, config), MOTION)
            state, covariance = states[0], covariances[0]
        return cls(track_id, state, covariance, odometry, confirmed=config.confirm_hits <= 1,
                   last_identity=sighting.identity, last_box=sighting.box,
                   last_place=(sighting.forward, sighting.left))

    def count_match(self, sighting: Sighting, config: TrackerConfig) -> None:
        """Count a sighting this track took (its filter corrected with it: ``correct``)."""
        self.hits += 1
        self.since_matched = 0.0
        self.matched = True
        self.confirmed = self.confirmed or self.hits >= config.confirm_hits
        self.last_identity = sighting.identity
        self.last_box = sighting.box
        self.last_place = (sighting.forward, sighting.left)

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
