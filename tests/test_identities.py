"""Identity figures (IDF1, ID switches, MOTA by motmetrics) on constructed frames; the tracker replayed on labels."""

from __future__ import annotations

import numpy as np
import pytest

from deeptrack_cli.perception.record import TRUTH, Sighting
from deeptrack_cli.tracking.identities import FrameIdentities, identity_figures, own_velocities, replay
from deeptrack_cli.tracking.tracker import Tracker


def crossing(t: int) -> np.ndarray:
    """Two robots 2 m ahead: the target from the left to the right, the other the other way, crossing at t = 5."""
    return np.array([[2.0, 0.5 - 0.1 * t], [2.0, -0.5 + 0.1 * t]])


def test_a_perfect_tracker_scores_one_and_no_switch():
    frames = [FrameIdentities(np.array([0, 1]), crossing(t), np.array([7, 8]), crossing(t)) for t in range(10)]
    figures = identity_figures([frames])
    assert (figures.frames, figures.id_switches, figures.target_switches) == (10, 0, 0)
    assert figures.idf1 == pytest.approx(1.0) and figures.mota == pytest.approx(1.0)


def test_tracks_that_swap_robots_at_the_crossing_count_one_switch_each():
    frames = []
    for t in range(10):
        places = crossing(t)
        tracks = places if t < 6 else places[::-1]  # after the crossing track 7 follows the other robot
        frames.append(FrameIdentities(np.array([0, 1]), places, np.array([7, 8]), tracks))
    figures = identity_figures([frames])
    assert figures.id_switches == 2 and figures.target_switches == 1
    assert figures.mota == pytest.approx(1 - 2 / 20)
    # a match is kept while the track stays within the gate of its robot (the MOT rule), so the swap at t = 6
    # is counted at t = 8, when the robots are 0.6 m apart: each robot keeps its own track for 8 of 10 frames
    assert figures.idf1 == pytest.approx(16 / 20)


def test_a_missed_robot_and_a_false_track_are_counted():
    frames = [FrameIdentities(np.array([0, 1]), crossing(0), np.array([7]), crossing(0)[:1]),
              FrameIdentities(np.array([0]), crossing(1)[:1], np.array([7, 9]), np.array([[2.0, 0.4], [4.0, 3.0]]))]
    figures = identity_figures([frames])
    assert (figures.misses, figures.false_tracks, figures.id_switches) == (1, 1, 0)


def test_the_tracker_replayed_on_labels_keeps_two_still_robots_apart():
    times = np.arange(20) * 0.1
    poses = np.zeros((20, 3))
    frames = [(Sighting(2.0, 0.4, 1.0, TRUTH, identity=0), Sighting(2.0, -0.4, 1.0, TRUTH, identity=1))] * 20
    figures = identity_figures([replay(Tracker(), times, poses, frames)])
    assert figures.id_switches == 0 and figures.idf1 > 0.9


def test_own_velocities_read_the_followers_motion():
    times = np.arange(5) * 0.1
    poses = np.stack([0.3 * times, np.zeros(5), 0.2 * times], axis=1)  # nearly straight at 0.3 m/s, turning 0.2
    velocities = own_velocities(times, poses)
    assert velocities[0].tolist() == [0.0, 0.0]
    np.testing.assert_allclose(velocities[1:, 1], 0.2, atol=1e-9)
    np.testing.assert_allclose(velocities[1:, 0], 0.3, atol=0.01)


def test_a_gate_that_is_no_distance_is_refused():
    with pytest.raises(ValueError, match="gate"):
        identity_figures([], gate_m=0.0)
    with pytest.raises(ValueError, match="no frames"):
        identity_figures([[]])


def test_episodes_are_scored_apart_though_their_identities_repeat():
    one = [FrameIdentities(np.array([0, 1]), crossing(t), np.array([7, 8]), crossing(t)) for t in range(10)]
    other = [FrameIdentities(np.array([0, 1]), crossing(t), np.array([3, 4]), crossing(t)) for t in range(10)]
    figures = identity_figures([one, other])  # robot 0 of each episode is its own robot
    assert figures.frames == 20 and figures.idf1 == pytest.approx(1.0) and figures.id_switches == 0


def test_motion_errors_compare_each_robot_with_the_track_nearest_it():
    from deeptrack_cli.tracking.identities import motion_errors

    frame = FrameIdentities(np.array([0, 1]), crossing(0), np.array([7]), crossing(0)[:1] + 0.1,
                            np.array([[0.3, 0.1], [0.2, 0.0]]), np.array([[0.4, 0.1]]))
    errors = motion_errors([[frame]])
    assert errors["pairs"] == 1  # the second robot has no track within the gate
    assert errors["speed_rmse"] == pytest.approx(0.1) and errors["turn_rmse"] == pytest.approx(0.0)
