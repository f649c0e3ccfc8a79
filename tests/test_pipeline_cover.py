"""What the pipeline's law drives on: a target reading taken through a nearer robot is doubted (its distance is not
let come nearer than its track in the clear would be), and the newest sighting's place where the law takes it."""

from __future__ import annotations

import math

import numpy as np
import pytest

from deeptrack_cli.configs.sim import CameraConfig
from deeptrack_cli.configs.track import FOLLOWER_V_RANGE, FOLLOWER_W_MAX
from deeptrack_cli.envs.limits import FollowerLimits
from deeptrack_cli.perception.record import DETECTOR, TRUTH, Perception, Sighting
from deeptrack_cli.pipeline import Ablation, Pipeline, covered, law_estimate, track_estimate
from deeptrack_cli.planning.config import DETECTOR_PLANNER
from deeptrack_cli.tracking import Tracker
from deeptrack_cli.tracking.config import DETECTOR_TRACKER, TargetChoice

CAMERA = CameraConfig(width=160, height=120, hfov_deg=60.0)


def seen(distance: float, bearing_deg: float, score: float = 0.9) -> Sighting:
    """A detector's sighting with the box a TurtleBot (0.18 m radius) shows at that place in a 160 px, 60-degree
    frame."""
    half = math.degrees(math.atan2(0.18, distance)) / 60.0 * 160
    centre = 80 - bearing_deg / 60.0 * 160
    return Sighting.polar(distance, math.radians(bearing_deg), score=score, source=DETECTOR,
                          box=(centre - half, 40.0, 2 * half, 30.0))


def run(cover_from: float) -> list[tuple[float, float]]:
    """(distance noted, v sent) each frame: the target drives away straight ahead at 0.3 m/s from 2.5 m; from
    ``cover_from`` s a robot 1.0 m away, its box across the target's, makes the detector read the target 0.7 m
    too near."""
    pipeline = Pipeline(FollowerLimits(*FOLLOWER_V_RANGE, FOLLOWER_W_MAX), CAMERA, 3.0, 12, DETECTOR_PLANNER,
                        DETECTOR_TRACKER, Ablation(avoid=False))
    pipeline.reset(TargetChoice(bearing=0.0))
    own, out = np.zeros(2), []
    for k in range(40):
        t = k / 10
        true = 2.5 + 0.3 * t - sum(v for _, v in out) / 10  # the follower's own drive taken off
        robots = [seen(true, 0.0)]
        if t >= cover_from:
            robots = [seen(true - 0.7, 0.0), seen(1.0, -12.0)]
        answer = pipeline.step(Perception(t, robots, None), own, 2.5, 0.5, 2.0)
        own = answer.command
        out.append((float(answer.note.split()[1]), float(own[0])))
    return out


class Seen:
    """A target's track that took the sighting ``seen(2.5, 0)`` this frame."""

    matched, last_box = True, seen(2.5, 0.0).box

    def position(self) -> np.ndarray:
        return np.array([2.5, 0.0])


def test_a_nearer_robot_covers_the_target_where_its_box_overlaps_the_target_s():
    assert covered(Seen(), [seen(1.4, -10.0)])
    assert not covered(Seen(), [seen(1.4, -30.0)])  # beside it
    assert not covered(Seen(), [seen(2.4, -3.0)])  # across it, but not nearer


def test_a_target_read_near_through_a_nearer_robot_is_not_backed_off_from():
    clear, doubted = run(math.inf), run(2.0)
    # in the clear the follower keeps up; through the nearer robot it still takes the target as far as it was
    assert min(d for d, _ in doubted[25:]) > 2.3
    assert min(v for _, v in doubted[22:]) >= 0.0
    assert abs(np.mean([d for d, _ in doubted[25:]]) - np.mean([d for d, _ in clear[25:]])) < 0.3


def test_the_law_on_the_newest_sighting_takes_its_place_and_the_tracks_motion():
    """With ``on_sighting`` the law's distance and bearing are the sighting the target's track took this frame
    (a reading that lags nothing), its heading and speed the track's; without one this frame, or without the
    setting, the track's own estimate."""
    tracker = Tracker()
    for k in range(20):  # a robot driving away at 0.3 m/s, 2 m ahead at first
        tracker.step(Perception(0.1 * k, (Sighting(2.0 + 0.03 * k, 0.0, 0.9, TRUTH),)), (0.0, 0.0), 0.1)
    jump = Sighting(3.2, 0.4, 0.9, TRUTH)  # the newest reading, ahead of where the track puts it
    tracker.step(Perception(2.0, (jump,)), (0.0, 0.0), 0.1)
    target = tracker.target
    on_track = track_estimate(target)
    on_sighting = law_estimate(target, on_track, True)
    assert on_sighting.distance == pytest.approx(math.hypot(3.2, 0.4))
    assert on_sighting.bearing == pytest.approx(math.atan2(0.4, 3.2))
    assert on_track.distance < on_sighting.distance - 0.1
    assert (on_sighting.heading, on_sighting.speed) == (on_track.heading, on_track.speed)
    assert law_estimate(target, on_track, False) == on_track
    tracker.step(Perception(2.1, ()), (0.0, 0.0), 0.1)  # nothing seen: the track's guess
    assert law_estimate(tracker.target, track_estimate(tracker.target), True) == track_estimate(tracker.target)
