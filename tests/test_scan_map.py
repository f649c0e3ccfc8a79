"""The follower's own map from its free-floor scans: hits kept in the odometry frame, seen through, forgotten."""

from __future__ import annotations

import math

import numpy as np
import pytest

from deeptrack_cli.planning.scan_map import PointMap, ScanMap

BEARINGS = np.radians(np.linspace(27.5, -27.5, 12))  # twelve 5-degree bins, left to right


def test_a_wall_ahead_is_kept_where_it_stands_and_blocks_the_sight_past_it():
    scans = ScanMap(reach=3.0)
    scans.see(np.zeros(3), BEARINGS, np.full(12, 1.0), 0.0)
    room = scans.snapshot(np.zeros(3))
    nearest = 1.0  # the grid's answer is never more than the true clearance, and at most two cells less
    assert nearest - 0.1 <= room.clearances(np.array([[0.0, 0.0]]))[0] <= nearest
    assert not room.sight_is_clear(np.zeros(2), np.array([2.0, 0.0]))
    assert room.sight_is_clear(np.zeros(2), np.array([0.6, 0.0]))
    # the follower drives 0.5 m on: the hits stay where they were in the odometry frame
    moved = scans.snapshot(np.array([0.5, 0.0, 0.0]))
    assert 0.4 <= moved.clearances(np.array([[0.5, 0.0]]))[0] <= 0.5


def test_an_open_scan_sees_through_old_hits_and_those_out_of_view_are_forgotten_in_time():
    scans = ScanMap(reach=3.0, keep_seconds=2.0)
    scans.see(np.zeros(3), BEARINGS, np.full(12, 1.0), 0.0)
    kept = len(scans.points)
    scans.see(np.array([0.0, 0.0, math.pi]), BEARINGS, np.full(12, 3.0), 0.5)  # turned round: the hits are behind
    assert len(scans.points) == kept
    scans.see(np.zeros(3), BEARINGS, np.full(12, 3.0), 1.0)  # facing them again, the floor is free past them
    assert len(scans.points) == 0
    scans.see(np.zeros(3), BEARINGS, np.full(12, 1.0), 1.5)
    scans.see(np.array([0.0, 0.0, math.pi]), BEARINGS, np.full(12, 3.0), 4.0)  # out of view longer than kept
    assert len(scans.points) == 0


def test_the_robots_in_view_are_not_kept_as_walls():
    scans = ScanMap(reach=3.0)
    robot = np.array([[1.2, 0.0]])  # a robot's centre straight ahead; the scan ends on its front, 0.18 m nearer
    ranges = np.full(12, 3.0)
    ranges[5:7] = 1.02
    scans.see(np.zeros(3), BEARINGS, ranges, 0.0, robots=robot)
    assert len(scans.points) == 0
    assert scans.snapshot(np.zeros(3)).sight_is_clear(np.zeros(2), robot[0])
    scans.see(np.zeros(3), BEARINGS, ranges, 0.1)  # the same hits with no robot there: a thing that stands
    assert len(scans.points) == 2


def test_a_hit_nearer_than_the_floor_the_camera_sees_is_not_cleared_by_a_scan():
    scans = ScanMap(reach=3.0, blind=0.8)
    ranges = np.full(12, 3.0)
    ranges[0] = 0.6  # a post at the left edge, nearer than the camera sees the floor
    ranges[11] = 1.5  # and one on the right, farther
    scans.see(np.zeros(3), BEARINGS, ranges, 0.0)
    scans.see(np.zeros(3), BEARINGS, np.full(12, 3.0), 0.5)  # the next scan reads the floor free in both bins
    kept = scans.points
    assert len(kept) == 1 and math.hypot(*kept[0]) == pytest.approx(0.6)
    with pytest.raises(ValueError, match="blind"):
        ScanMap(reach=3.0, blind=3.0)


def test_open_floor_answers_the_reach_and_blocks_nothing():
    room = PointMap(np.zeros((0, 2)), np.zeros(2))
    assert not room.obstacles
    assert room.clearances(np.zeros((3, 2))).tolist() == [room.reach] * 3
    assert room.sight_is_clear(np.zeros((4, 2)), np.ones((4, 2))).all()
    low, high = room.bounds()
    assert np.allclose(low, -room.reach) and np.allclose(high, room.reach)


def test_a_bad_reach_is_refused():
    with pytest.raises(ValueError, match="reach"):
        ScanMap(reach=0.05)


def test_a_robot_in_view_is_not_a_wall_where_the_floor_reads_short_in_front_of_it():
    """The detector reads the floor ending up to 1 m short of a robot 2.5 m away: in the bins the robot covers,
    such a hit is its front, not kept; a kept hit nearer than it is seen through, and one where it stands dropped."""
    scans = ScanMap(reach=3.0)
    robot = np.array([[2.5, 0.0]])
    ranges = np.full(12, 3.0)
    ranges[5:7] = 1.7  # 0.8 m short of the robot's centre: beyond ROBOT_MASK of it
    scans.see(np.zeros(3), BEARINGS, ranges, 0.0, robots=robot)
    assert len(scans.points) == 2  # seen by its place alone, the short reading stands as a wall
    scans.see(np.zeros(3), BEARINGS, ranges, 0.1, robots=robot, seen=robot)
    assert len(scans.points) == 0  # seen through to the robot, and not taken again
    scans.points, scans.times = np.array([[2.4, 0.1], [0.5, 1.5]]), np.zeros(2)  # a stale hit where it stands now
    scans.see(np.zeros(3), BEARINGS, np.full(12, 3.0), 0.2, seen=robot)  # and one beside it, out of view
    assert scans.points.tolist() == [[0.5, 1.5]]
    assert scans.snapshot(np.zeros(3)).sight_is_clear(np.zeros(2), robot[0])
