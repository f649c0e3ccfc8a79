"""A robot half hidden behind a nearer one: its distance reading is doubted, and the track leans on its prediction."""

from __future__ import annotations

import math

import pytest

from deeptrack_cli.perception.occlusion import HIDDEN_RANGE_DOUBT, covered_share, doubt_hidden, half_hidden
from deeptrack_cli.perception.record import DETECTOR, Perception, Sighting
from deeptrack_cli.tracking import Tracker, TrackerConfig

DT = 0.1


def robot(forward: float, box: tuple[float, float, float, float] | None, left: float = 0.0,
          doubt: float = 1.0) -> Sighting:
    return Sighting(forward, left, 0.9, DETECTOR, box=box, range_doubt=doubt)


def test_the_robot_behind_a_nearer_ones_box_is_half_hidden_and_the_nearer_one_is_not():
    behind = robot(3.4, (60, 40, 20, 20))  # its base meets the floor at row 60
    front = robot(2.0, (66, 36, 30, 34))  # lower in the frame (row 70): nearer; covers 70 % of the one behind
    apart = robot(2.5, (120, 38, 24, 26))
    assert covered_share(behind.box, front.box) == pytest.approx(0.7)
    assert half_hidden([behind, front, apart]) == [True, False, False]
    doubted = doubt_hidden([behind, front, apart, robot(2.0, None)])
    assert [s.range_doubt for s in doubted] == [HIDDEN_RANGE_DOUBT, 1.0, 1.0, 1.0]
    assert (doubted[0].forward, doubted[0].left, doubted[0].box) == (behind.forward, behind.left, behind.box)


def test_a_barely_touching_box_or_one_standing_farther_hides_nothing():
    behind = robot(3.4, (60, 40, 20, 20))
    assert half_hidden([behind, robot(2.0, (78, 40, 20, 30))]) == [False, False]  # covers 10 % of it
    assert half_hidden([behind, robot(4.0, (62, 36, 16, 20))]) == [False, True]  # its base is higher: it stands
    # farther, and the one "behind" is in front of it


def test_a_doubted_distance_pulls_the_track_less_and_keeps_the_bearing():
    def track_after(reading: Sighting) -> tuple[float, float]:
        tracker = Tracker(TrackerConfig(confirm_hits=1))
        for k in range(10):  # a still robot 3.4 m ahead
            tracker.step(Perception(k * DT, (robot(3.4, None),)), (0.0, 0.0), DT)
        tracker.step(Perception(10 * DT, (reading,)), (0.0, 0.0), DT)
        forward, left = tracker.target.position()
        return math.hypot(forward, left), math.atan2(left, forward)

    bearing = math.radians(4.0)
    near = (2.8 * math.cos(bearing), 2.8 * math.sin(bearing))
    plain, plain_bearing = track_after(robot(near[0], None, near[1]))
    doubted, doubted_bearing = track_after(robot(near[0], None, near[1], doubt=HIDDEN_RANGE_DOUBT))
    assert 3.4 - doubted < 0.5 * (3.4 - plain)
    assert doubted_bearing == pytest.approx(plain_bearing, abs=math.radians(0.5))


def test_a_range_doubt_under_one_is_refused():
    with pytest.raises(ValueError, match="range_doubt"):
        robot(2.0, None, doubt=0.5)
