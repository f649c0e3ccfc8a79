"""A tracker of every robot in view, and of the one the follower follows among them.

A follower that keeps one filter, of the target, and asks each frame which reading is the
target's, is not enough among look-alike robots: a distractor that crosses the target's line of
sight takes the target's place unless the distractor is tracked too. This tracker keeps one track
per robot (track.py: a coordinated-turn Kalman filter in the follower's odometry frame) and, each
frame:

1. drives the follower by its own velocity and predicts every track;
2. assigns the frame's sightings to tracks with an optimal assignment inside the gate
   (assignment.py), in two stages as ByteTrack does: the confident sightings against every
   track, then the weak ones against the tracks still unmatched, so a robot half hidden (a weak
   sighting) keeps its track while a weak false alarm starts none (with ``confirmed_first`` the
   tentative tracks wait for a third stage, as ByteTrack's do, and with ``likelihood_cost`` a pair
   costs its negative log-likelihood, not its distance alone);
3. corrects each matched track, starts a tentative track from each unmatched confident sighting
   (confirmed after ``confirm_hits`` matches) and ends the tracks unmatched for too long.

The target is chosen once, in the first frame with sightings after ``reset`` (the robot nearest
the image's centre, or a ``TargetChoice``), and never switches on purpose: ``target`` is that one
track until it ends, and then ``target_lost``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from deeptrack_cli.perception.record import Perception, Sighting
from deeptrack_cli.tracking.assignment import assign_in_two_stages, box_overlap, gate_costs, likelihood_costs
from deeptrack_cli.tracking.config import TargetChoice, TrackerConfig
from deeptrack_cli.tracking.track import Odometry, Track, _turn_terms, correct, predict_many, to_polar

Pairs = list[tuple[Track, Sighting]]


class Tracker:
    """Every robot's track in the follower's odometry frame, the follower's own pose there, and the target."""

    def __init__(self, config: TrackerConfig = TrackerConfig()):
        self.config = config
        self.reset()

    def reset(self, target: TargetChoice | None = None) -> None:
        """Forget every track and the follower's pose; the next frame with sightings chooses the target."""
        self.odometry = Odometry()
        self._tracks: list[Track] = []
        self._next_id = 1
        self._choice = target if target is not None else TargetChoice()
        self._choosing = True
        self.target: Track | None = None
        self.target_lost = False  # the target's track has ended (it is not chosen again)
        self.target_matched = False  # whether the target's track took a sighting in the latest frame

    @property
    def tracks(self) -> list[Track]:
        """The confirmed tracks (the target's among them once chosen)."""
        return [track for track in self._tracks if track.confirmed]

    @property
    def all_tracks(self) -> list[Track]:
        """Every live track, the tentative ones too."""
        return list(self._tracks)

    def step(self, perception: Perception, own_velocity: tuple[float, float], dt: float) -> None:
        """Take one frame: the follower drove ``own_velocity`` (v m/s, w rad/s) for ``dt`` s since the last."""
        if dt > 0:
            self.odometry.drive(float(own_velocity[0]), float(own_velocity[1]), dt)
        sightings = [s for s in perception.robots if s.score >= self.config.low_score]
        confident = [n for n, s in enumerate(sightings) if s.score >= self.config.high_score]
        weak = [n for n, s in enumerate(sightings) if s.score < self.config.high_score]
        pairs = self._update_tracks(sightings, confident, weak, dt)
        taken = {n for _, n in pairs}
        born = [(self._start(sightings[n]), sightings[n]) for n in confident if n not in taken]
        if self._choosing:
            self._choose_target([(self._tracks[k], sightings[n]) for k, n in pairs] + born)
        self._end_stale()
        self.target_matched = self.target is not None and self.target.matched

    def _update_tracks(self, sightings: list[Sighting], confident: list[int], weak: list[int],
                       dt: float) -> list[tuple[int, int]]:
        """Predict every track by ``dt``, assign it the frame's sightings and correct it with the one it took;
        the (track index, sighting index) pairs matched. The tracks' filters go through as one array."""
        if not self._tracks:
            return []
        states = np.stack([track.state for track in self._tracks])
        covariances = np.stack([track.covariance for track in self._tracks])
        if dt > 0:
            states, covariances = predict_many(states, covariances, dt, self.config.accel, self.config.turn_accel)
            unseen = np.array([track.since_matched > 0 for track in self._tracks])
            if unseen.any():  # coasting: a robot seldom circles for long (the paths' fade, as it goes)
                states[unseen, 4] *= math.exp(-dt / self.config.turn_decay_seconds)
        pairs = []
        if sightings:
            gated, costs = self._costs(states, covariances, sightings)
            tentative = [k for k, track in enumerate(self._tracks) if not track.confirmed] \
                if self.config.confirmed_first else []
            pairs = assign_in_two_stages(costs, confident, weak, self.config.gate, gated, tentative)
        if pairs:
            rows = [k for k, _ in pairs]
            states[rows], covariances[rows] = correct(states[rows], covariances[rows],
                                                      [sightings[n] for _, n in pairs], self.odometry, self.config)
        for track, state, covariance in zip(self._tracks, states, covariances, strict=True):
            track.state, track.covariance, track.matched = state, covariance, False
            track.since_matched += max(dt, 0.0)
        for k, n in pairs:
            self._tracks[k].count_match(sightings[n], self.config)
        return pairs

    def _costs(self, states: np.ndarray, covariances: np.ndarray,
               sightings: list[Sighting]) -> tuple[np.ndarray, np.ndarray]:
        """(K, N) the gate's squared Mahalanobis distance of every sighting from every track's prediction, and
        (K, N) what the assignment minimises: that distance, or with ``likelihood_cost`` the pair's negative
        log-likelihood (assignment.py)."""
        distance, bearing, track_cov = to_polar(self.odometry.to_follower(states[:, :2]), self.odometry,
                                                covariances[:, :2, :2])
        polar = np.array([(s.distance, s.bearing) for s in sightings])
        sighting_cov = np.zeros((len(sightings), 2, 2))
        sighting_cov[:, 0, 0] = (self.config.range_m + self.config.range_fraction * polar[:, 0]) ** 2
        sighting_cov[:, 1, 1] = math.radians(self.config.bearing_deg) ** 2
        predicted = np.stack([distance, bearing], axis=1)
        if self.config.likelihood_cost:
            return likelihood_costs(predicted, track_cov, polar, sighting_cov)
        gated = gate_costs(predicted, track_cov, polar, sighting_cov)
        return gated, gated

    def _start(self, sighting: Sighting) -> Track:
        track = Track.start(self._next_id, sighting, self.odometry, self.config)
        self._next_id += 1
        self._tracks.append(track)
        return track

    def _choose_target(self, candidates: Pairs) -> None:
        """The target among this frame's sightings that are in a track (none chosen while none fits)."""
        if self._choice.box is not None:
            boxed = [(box_overlap(self._choice.box, s.box), t) for t, s in candidates if s.box is not None]
            chosen = max(boxed, key=lambda pair: pair[0], default=(0.0, None))
            track = chosen[1] if chosen[0] > 0 else None
        else:
            aim = self._choice.bearing if self._choice.bearing is not None else 0.0
            track = min(candidates, key=lambda pair: abs(math.remainder(pair[1].bearing - aim, math.tau)),
                        default=(None, None))[0]
        if track is not None:
            track.confirmed = True  # the follower follows it at once
            self.target, self._choosing = track, False

    def _end_stale(self) -> None:
        live = [track for track in self._tracks if track.since_matched < self._end_after(track) - 1e-9]
        if self.target is not None and self.target not in live:
            self.target, self.target_lost = None, True
        self._tracks = live

    def _end_after(self, track: Track) -> float:
        if track is self.target:
            return self.config.target_end_after_seconds
        if track.confirmed:
            return self.config.end_after_seconds
        return self.config.tentative_end_after_seconds

    def predict_paths(self, tracks: Sequence[Track], horizon_s: float, step_s: float) -> np.ndarray:
        """(K, T, 2) each track's (forward, left) at step_s, 2 step_s, ... T step_s (T = round(horizon_s /
        step_s)) on its coordinated turn, its turn rate fading as exp(-t / turn_decay_seconds), in the
        follower's current frame with the follower taken as still (a planner adds its own motion)."""
        if step_s <= 0 or horizon_s < 0:
            raise ValueError(f"predict_paths needs step_s > 0 and horizon_s >= 0, got step_s={step_s}, "
                             f"horizon_s={horizon_s}")
        steps = round(horizon_s / step_s)
        paths = np.zeros((len(tracks), steps, 2))
        if not tracks or not steps:
            return paths
        states = np.stack([track.state for track in tracks])
        x, y, vx, vy, w = (states[:, k:k + 1] for k in range(5))
        fade = np.exp(-(np.arange(steps) + 0.5) * step_s / self.config.turn_decay_seconds)
        rates = w * fade[None]  # (K, T): each step's turn rate, taken at its middle
        before = np.concatenate([np.zeros((len(tracks), 1)), np.cumsum(rates * step_s, axis=1)[:, :-1]], axis=1)
        c, s = np.cos(before), np.sin(before)
        vx, vy = c * vx - s * vy, s * vx + c * vy  # the velocity at each step's start
        sin_term, cos_term = _turn_terms(rates, step_s)[:2]  # each step's arc, as the filter's prediction takes it
        paths[..., 0] = x + np.cumsum(sin_term * vx - cos_term * vy, axis=1)
        paths[..., 1] = y + np.cumsum(cos_term * vx + sin_term * vy, axis=1)
        return self.odometry.to_follower(paths)
