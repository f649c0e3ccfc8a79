"""The many-robot tracker (deeptrack_cli/tracking/): look-alikes crossing, births and ends, coasting through a
hiding, the optimal assignment, weak sightings, the target's choice, the follower's own motion and the paths
(constructed scenes, no simulator)."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from deeptrack_cli.domain.motion import drive_arc
from deeptrack_cli.perception.record import TRUTH, Perception, Sighting
from deeptrack_cli.tracking import TargetChoice, Tracker, TrackerConfig, assign
from deeptrack_cli.tracking.assignment import assign_in_two_stages, likelihood_costs
from deeptrack_cli.tracking.track import rotation, turn_jacobians, turn_many

DT = 0.1  # s between frames
CONFIDENT, WEAK = 0.9, 0.3


def seen(pose: np.ndarray, world: np.ndarray, score: float = CONFIDENT, identity: int | None = None,
         **fields) -> Sighting:
    """The sighting of a robot at ``world`` (odometry frame) from a follower at ``pose``."""
    forward, left = (np.asarray(world, dtype=float) - pose[:2]) @ rotation(pose[2])
    return Sighting(float(forward), float(left), score, TRUTH, identity=identity, **fields)


def frame(k: int, *sightings: Sighting) -> Perception:
    return Perception(k * DT, tuple(sightings))


def still_frames(tracker: Tracker, places: list[tuple[float, float]], count: int, start: int = 0) -> None:
    """``count`` frames of still robots at ``places`` (forward, left) from a still follower."""
    for k in range(start, start + count):
        tracker.step(frame(k, *(Sighting(f, lt, CONFIDENT, TRUTH, identity=i) for i, (f, lt) in enumerate(places))),
                     (0.0, 0.0), DT)


def track_at(tracker: Tracker, place: tuple[float, float]):
    return min(tracker.all_tracks, key=lambda track: np.hypot(*(track.position() - place)))


# the motion model and the assignment

turn_rates = st.floats(0.05, 2.0).flatmap(lambda w: st.sampled_from([w, -w]))
states = st.tuples(st.floats(-5, 5), st.floats(-5, 5), st.floats(-1, 1), st.floats(-1, 1), turn_rates)


def _turn(state: np.ndarray, dt: float) -> np.ndarray:
    """One state after ``dt`` on its current turn (a straight line when w is 0): the reference, written plainly."""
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
    """d _turn / d state by central differences."""
    columns = []
    for i in range(5):
        delta = np.zeros(5)
        delta[i] = step
        columns.append((_turn(state + delta, dt) - _turn(state - delta, dt)) / (2 * step))
    return np.stack(columns, axis=1)


@settings(max_examples=60, deadline=None)
@given(st.lists(states, min_size=1, max_size=4), st.floats(0.02, 0.5))
def test_the_vectorised_turn_and_its_jacobian_are_the_one_state_reference(rows, dt):
    batch = np.array(rows)
    assert np.allclose(turn_many(batch, dt), np.stack([_turn(row, dt) for row in batch]), atol=1e-12)
    assert np.allclose(turn_jacobians(batch, dt), np.stack([_turn_jacobian(row, dt) for row in batch]), atol=1e-6)
    straight = batch.copy()
    straight[:, 4] = 0.0
    assert np.allclose(turn_many(straight, dt), np.stack([_turn(row, dt) for row in straight]), atol=1e-12)


def test_the_assignment_is_optimal_where_nearest_first_is_wrong_and_never_takes_a_pair_beyond_the_gate():
    costs = np.array([[1.0, 2.0], [2.0, 10.0]])  # nearest first: (0, 0) then (1, 1), 11 in all; best: 4
    assert sorted(assign(costs, gate=13.8)) == [(0, 1), (1, 0)]
    beyond = np.array([[1.0, 20.0], [20.0, 30.0]])
    assert assign(beyond, gate=13.8) == [(0, 0)]
    assert assign(np.zeros((0, 3)), gate=13.8) == [] and assign(np.full((2, 2), np.inf), gate=13.8) == []


@settings(max_examples=80, deadline=None)
@given(st.integers(1, 3), st.integers(1, 3), st.data())
def test_the_assignment_matches_most_pairs_inside_the_gate_at_least_cost(rows, columns, data):
    costs = np.array(data.draw(st.lists(st.floats(0.0, 30.0), min_size=rows * columns, max_size=rows * columns)))
    costs = costs.reshape(rows, columns)
    gate = 13.8
    pairs = assign(costs, gate)
    assert all(costs[r, c] <= gate for r, c in pairs)
    assert len({r for r, _ in pairs}) == len(pairs) == len({c for _, c in pairs})
    best = (0, 0.0)  # (pairs inside the gate, minus their total cost): the brute force over every matching
    for chosen in itertools.permutations(range(max(rows, columns)), min(rows, columns)):
        matching = zip(range(rows), chosen, strict=False) if rows <= columns else zip(chosen, range(columns),
                                                                                    strict=False)
        inside = [costs[r, c] for r, c in matching if costs[r, c] <= gate]
        best = max(best, (len(inside), -sum(inside)))
    assert len(pairs) == best[0]
    assert sum(costs[r, c] for r, c in pairs) == pytest.approx(-best[1])


def test_the_tracker_gives_two_tracks_the_optimal_assignment_of_two_sightings():
    tracker = Tracker()
    still_frames(tracker, [(3.0, 0.0), (3.0, 0.4)], 10)
    first, second = track_at(tracker, (3.0, 0.0)), track_at(tracker, (3.0, 0.4))
    # the nearest pair (second, the sighting at 0.25) leaves the first with one beyond the gate: best is each
    # robot moving 0.25 m left
    tracker.step(frame(10, Sighting(3.0, 0.25, CONFIDENT, TRUTH), Sighting(3.0, 0.65, CONFIDENT, TRUTH)),
                 (0.0, 0.0), DT)
    assert first.matched and second.matched and len(tracker.all_tracks) == 2
    assert first.position()[1] > 0.05 and second.position()[1] > 0.45


def test_a_pair_costs_its_likelihood_so_a_sure_track_keeps_a_sighting_an_unsure_one_is_nearer_to_by_distance():
    """Track 0 is sure (0.05 m) and 0.05 m from the sighting, track 1 unsure (0.5 m) and 0.25 m from it: by the
    Mahalanobis distance alone the unsure track is nearer; by the likelihood the sure one takes it."""
    tracks = np.array([[2.0, 0.0], [2.3, 0.0]])
    spread = np.array([np.diag([0.05 ** 2, 1e-4]), np.diag([0.5 ** 2, 1e-2])])
    sighting, noise = np.array([[2.05, 0.0]]), np.array([np.diag([0.05 ** 2, 1e-4])])
    gated, likelihood = likelihood_costs(tracks, spread, sighting, noise)
    assert gated[1, 0] < gated[0, 0] < 13.8
    assert assign(gated, 13.8) == [(1, 0)] and assign(likelihood, 13.8, gated) == [(0, 0)]
    assert assign(likelihood, 0.1, gated) == []  # the gate stays on the distance


def test_tentative_tracks_take_only_the_confident_sightings_confirmed_tracks_left():
    one = np.array([[2.0], [1.0]])  # row 1 tentative, nearer to the one sighting than row 0 is
    assert assign_in_two_stages(one, [0], [], 13.8) == [(1, 0)]
    assert assign_in_two_stages(one, [0], [], 13.8, tentative=[1]) == [(0, 0)]
    two = np.array([[2.0, 20.0], [1.0, 3.0]])  # the tentative row takes the sighting left over
    assert sorted(assign_in_two_stages(two, [0, 1], [], 13.8, tentative=[1])) == [(0, 0), (1, 1)]
    assert assign_in_two_stages(two, [0], [1], 13.8, tentative=[1]) == [(0, 0)]  # and never a weak one
    for first, sure_takes_it in ((0, False), (1, True)):  # a robot seen 0.3 m left of a still one's track, and a
        tracker = Tracker(TrackerConfig(confirmed_first=first))  # track born 0.45 m left of it a frame before
        still_frames(tracker, [(3.0, 0.0)], 10)
        sure = track_at(tracker, (3.0, 0.0))
        tracker.step(frame(10, Sighting(3.0, 0.0, CONFIDENT, TRUTH), Sighting(3.0, 0.45, CONFIDENT, TRUTH)),
                     (0.0, 0.0), DT)
        young = next(track for track in tracker.all_tracks if not track.confirmed)
        tracker.step(frame(11, Sighting(3.0, 0.3, CONFIDENT, TRUTH)), (0.0, 0.0), DT)
        assert (sure.matched, young.matched) == (sure_takes_it, not sure_takes_it)


# identities, births, ends, coasting

def test_two_look_alikes_crossing_keep_their_identities_through_a_frame_with_no_sightings():
    tracker = Tracker()
    pose = np.zeros(3)
    start = {0: np.array([2.0, -0.9]), 1: np.array([2.0, 1.1])}  # both reach (2.5, 0) at t = 2.5 s
    velocity = {0: np.array([0.2, 0.36]), 1: np.array([0.2, -0.44])}
    identities: dict[int, int] = {}
    for k in range(60):
        sightings = [seen(pose, start[i] + velocity[i] * k * DT, identity=i) for i in (0, 1)]
        tracker.step(frame(k, *(sightings if k != 25 else ())), (0.0, 0.0), DT)
        assert tracker.target_matched == (k != 25)
        for track in tracker.all_tracks:
            assert identities.setdefault(track.id, track.last_identity) == track.last_identity
        assert tracker.target.last_identity == 0  # the target's track never took the other robot
    assert len(identities) == 2 and {t.id for t in tracker.tracks} == set(identities)
    for track in tracker.tracks:
        truth = start[track.last_identity] + velocity[track.last_identity] * 59 * DT
        assert np.allclose(track.position(), truth, atol=0.05)


def test_tracks_are_born_from_confident_sightings_confirmed_after_confirm_hits_and_end_unmatched():
    tracker = Tracker(TrackerConfig(confirm_hits=3, end_after_seconds=2.0, tentative_end_after_seconds=0.5))
    target, other, false_alarm = (3.0, 0.0), (2.0, 1.0), (1.5, -1.0)
    for k in range(40):
        sightings = [Sighting(*target, CONFIDENT, TRUTH, identity=0)]
        if 5 <= k <= 7:
            sightings.append(Sighting(*other, CONFIDENT, TRUTH, identity=1))
        if k == 10:
            sightings.append(Sighting(*false_alarm, CONFIDENT, TRUTH, identity=2))
        tracker.step(frame(k, *sightings), (0.0, 0.0), DT)
        ids = {track.last_identity for track in tracker.tracks}
        assert ids == ({0, 1} if 7 <= k <= 26 else {0}), k  # confirmed at its 3rd hit, ended 2 s after its last
        if k in (5, 6):
            assert {t.last_identity for t in tracker.all_tracks} == {0, 1}  # tentative, not yet confirmed
        assert (2 in {t.last_identity for t in tracker.all_tracks}) == (10 <= k <= 14)  # a false alarm ends soon


def test_the_targets_track_ends_after_its_own_longer_time_and_is_not_chosen_again():
    config = TrackerConfig(end_after_seconds=1.0, target_end_after_seconds=3.0)
    tracker = Tracker(config)
    still_frames(tracker, [(3.0, 0.0)], 5)
    target_id = tracker.target.id
    for k in range(5, 5 + 29):
        tracker.step(frame(k), (0.0, 0.0), DT)
        assert tracker.target is not None and tracker.target.id == target_id and not tracker.target_matched
    tracker.step(frame(34), (0.0, 0.0), DT)  # 3 s unmatched
    assert tracker.target is None and tracker.target_lost and tracker.tracks == []
    still_frames(tracker, [(3.0, 0.0)], 5, start=35)
    assert tracker.target is None and tracker.target_lost and len(tracker.tracks) == 1


def test_a_robot_hidden_for_one_and_a_half_seconds_is_coasted_and_found_again_with_its_id():
    tracker = Tracker()
    pose = np.zeros(3)
    start, velocity = np.array([3.0, -1.0]), np.array([0.0, 0.5])
    spreads = {}
    for k in range(50):
        hidden = 20 <= k < 35
        tracker.step(frame(k, *(() if hidden else (seen(pose, start + velocity * k * DT),))), (0.0, 0.0), DT)
        if k in (19, 34):
            spreads[k] = np.linalg.det(tracker.target.covariance_of_position())
        if k == 35:
            assert tracker.target_matched  # the gate finds it where the track carried it
    assert len(tracker.all_tracks) == 1 and tracker.target.id == 1
    assert spreads[34] > 10 * spreads[19]  # the spread grew while it coasted
    assert np.allclose(tracker.target.position(), start + velocity * 49 * DT, atol=0.05)


def test_a_robot_that_turns_while_hidden_is_found_by_the_gate_its_process_noise_widened():
    precise = TrackerConfig(range_m=0.02, range_fraction=0.0, bearing_deg=0.5)  # the gate is the track's spread
    tracker = Tracker(precise)
    pose, robot = np.zeros(3), np.array([3.0, -1.0, math.pi / 2])
    for k in range(40):
        turn = 0.0 if k < 20 else 0.6  # straight while seen, then a turn it begins out of view
        robot = drive_arc(robot, 0.5, turn, DT)
        sighting = seen(pose, robot[:2], heading=robot[2], velocity=(0.5, turn))
        tracker.step(frame(k, *(() if 20 <= k < 35 else (sighting,))), (0.0, 0.0), DT)
        assert tracker.target_matched == (not 20 <= k < 35), k
    assert [track.id for track in tracker.all_tracks] == [1]


def test_weak_sightings_extend_a_track_but_never_start_one():
    tracker = Tracker()
    for k in range(10):
        tracker.step(frame(k, Sighting(3.0, 0.0, WEAK, TRUTH)), (0.0, 0.0), DT)
    assert tracker.all_tracks == [] and tracker.target is None
    still_frames(tracker, [(3.0, 0.0)], 3, start=10)
    track = tracker.target
    for k in range(13, 23):
        tracker.step(frame(k, Sighting(3.0, 0.02 * (k - 12), WEAK, TRUTH, identity=5)), (0.0, 0.0), DT)
        assert tracker.target_matched
    assert tracker.all_tracks == [track] and track.hits == 13 and track.position()[1] > 0.1
    # a confident sighting takes the track first; the weak one nearer it is left, and starts nothing
    tracker.step(frame(23, Sighting(3.0, 0.3, CONFIDENT, TRUTH, identity=7), Sighting(3.0, 0.2, WEAK, TRUTH,
                                                                                       identity=8)), (0.0, 0.0), DT)
    assert track.last_identity == 7 and tracker.all_tracks == [track]


def test_sightings_below_the_low_score_are_ignored():
    tracker = Tracker(TrackerConfig(low_score=0.2))
    still_frames(tracker, [(3.0, 0.0)], 3)
    tracker.step(frame(3, Sighting(3.0, 0.0, 0.1, TRUTH)), (0.0, 0.0), DT)
    assert not tracker.target_matched


# the target's choice

THREE = [(2.0, 2.0 * math.tan(0.3)), (3.0, 3.0 * math.tan(-0.05)), (2.5, 2.5 * math.tan(0.2))]
BOXES = [(10, 10, 20, 20), (50, 10, 20, 20), (90, 10, 20, 20)]


def chosen_bearing(choice: TargetChoice | None) -> float:
    tracker = Tracker()
    tracker.reset(choice)
    tracker.step(frame(0, *(Sighting(f, lt, CONFIDENT, TRUTH, box=box) for (f, lt), box in zip(THREE, BOXES,
                                                                                             strict=True))),
                 (0.0, 0.0), DT)
    forward, left = tracker.target.position()
    assert tracker.target.confirmed and tracker.target in tracker.tracks
    return math.atan2(left, forward)


def test_the_default_target_is_the_robot_nearest_the_image_centre():
    assert chosen_bearing(None) == pytest.approx(-0.05)
    assert chosen_bearing(TargetChoice()) == pytest.approx(-0.05)


def test_a_target_chosen_by_bearing_or_by_box():
    assert chosen_bearing(TargetChoice(bearing=0.27)) == pytest.approx(0.3)
    assert chosen_bearing(TargetChoice(bearing=0.22)) == pytest.approx(0.2)
    assert chosen_bearing(TargetChoice(box=(55, 12, 20, 20))) == pytest.approx(-0.05)
    assert chosen_bearing(TargetChoice(box=(85, 5, 30, 30))) == pytest.approx(0.2)


def test_a_box_that_overlaps_no_sighting_waits_for_one_that_does():
    tracker = Tracker()
    tracker.reset(TargetChoice(box=(50, 10, 20, 20)))
    tracker.step(frame(0, Sighting(3.0, 0.0, CONFIDENT, TRUTH, box=(0, 0, 10, 10))), (0.0, 0.0), DT)
    assert tracker.target is None and not tracker.target_lost
    tracker.step(frame(1, Sighting(3.0, 0.0, CONFIDENT, TRUTH, box=(0, 0, 10, 10)),
                      Sighting(2.0, 0.5, CONFIDENT, TRUTH, box=(52, 10, 20, 20))), (0.0, 0.0), DT)
    assert tracker.target is not None and np.allclose(tracker.target.position(), (2.0, 0.5))


@pytest.mark.parametrize("choice, fragment", [
    (TargetChoice(box=(150, 10, 20, 20)), "x + width <= 160"),
    (TargetChoice(box=(-1, 10, 20, 20)), "outside the frame"),
    (TargetChoice(box=(10, 110, 20, 20)), "y + height <= 120"),
    (TargetChoice(box=(10, 10, 0, 20)), "outside the frame"),
    (TargetChoice(bearing=0.6), "0.6 rad is outside the field of view [-0.5236, 0.5236]"),
    (TargetChoice(bearing=-0.6), "-0.6 rad"),
])
def test_a_target_choice_outside_the_frame_or_the_view_is_refused(choice, fragment):
    with pytest.raises(ValueError, match=None) as refused:
        choice.check(160, 120, 60.0)
    assert fragment in str(refused.value) and "\n" not in str(refused.value)


def test_a_target_choice_inside_the_frame_and_view_passes_and_both_at_once_is_refused():
    TargetChoice(box=(140, 100, 20, 20)).check(160, 120, 60.0)
    TargetChoice(bearing=-0.5).check(160, 120, 60.0)
    TargetChoice().check(160, 120, 60.0)
    with pytest.raises(ValueError, match="a bearing or a box"):
        TargetChoice(bearing=0.1, box=(0, 0, 10, 10))
    with pytest.raises(ValueError, match="hfov_deg"):
        TargetChoice().check(160, 120, 0.0)


@pytest.mark.parametrize("changes, fragment", [
    ({"high_score": 1.5}, "high_score = 1.5"),
    ({"low_score": -0.1}, "low_score = -0.1"),
    ({"low_score": 0.6, "high_score": 0.5}, "low_score = 0.6"),
    ({"confirm_hits": 0}, "confirm_hits = 0"),
    ({"confirm_hits": 2.5}, "confirm_hits = 2.5"),
    ({"gate": 0.0}, "gate = 0.0"),
    ({"end_after_seconds": -1.0}, "end_after_seconds = -1.0"),
    ({"target_end_after_seconds": 1.0}, "target_end_after_seconds = 1.0"),
    ({"bearing_deg": float("nan")}, "bearing_deg = nan"),
    ({"turn_decay_seconds": 0.0}, "turn_decay_seconds = 0.0"),
    ({"accel": "fast"}, "accel = 'fast'"),
    ({"likelihood_cost": 2}, "likelihood_cost = 2"),
    ({"confirmed_first": 1.0}, "confirmed_first = 1.0"),
])
def test_the_config_refuses_bad_values_in_one_line_naming_the_field_and_its_range(changes, fragment):
    with pytest.raises(ValueError) as refused:
        TrackerConfig(**changes)
    message = str(refused.value)
    assert fragment in message and "allowed range" in message and "\n" not in message


# the follower's own motion, and the paths

def test_the_followers_own_motion_moves_a_still_robot_in_its_frame_and_not_in_the_world():
    tracker = Tracker()
    pose, robot = np.zeros(3), np.array([3.0, 0.0])
    for k in range(20):  # driving at 0.5 m/s toward a still robot, seeing it from where the step drove to
        pose = drive_arc(pose, 0.5, 0.0, DT)
        tracker.step(frame(k, seen(pose, robot)), (0.5, 0.0), DT)
    target = tracker.target
    assert np.allclose(target.velocity(), 0.0, atol=0.05)  # still over the ground
    assert np.allclose(target.position(), (2.0, 0.0), atol=0.02)
    for k in range(20, 30):  # turning in place for 1 s at 0.5 rad/s, seeing nothing: the robot swings right
        tracker.step(frame(k), (0.0, 0.5), DT)
    distance = 2.0
    assert np.allclose(target.position(), (distance * math.cos(0.5), -distance * math.sin(0.5)), atol=0.05)


def test_the_predicted_path_of_a_robot_driving_straight_is_a_straight_line_at_its_speed():
    tracker = Tracker()
    pose = np.zeros(3)
    start, heading, speed = np.array([2.0, 1.0]), -0.5, 0.4
    direction = np.array([math.cos(heading), math.sin(heading)])
    for k in range(15):
        pose = drive_arc(pose, 0.2, 0.3, DT)  # the follower drives on an arc meanwhile
        robot = start + direction * speed * k * DT
        tracker.step(frame(k, seen(pose, robot, heading=heading - pose[2], velocity=(speed, 0.0))), (0.2, 0.3), DT)
    paths = tracker.predict_paths(tracker.tracks, horizon_s=2.0, step_s=0.1)
    assert paths.shape == (1, 20, 2)
    ahead = start + direction * speed * 14 * DT + direction[None] * speed * DT * np.arange(1, 21)[:, None]
    expected = (ahead - pose[:2]) @ rotation(pose[2])
    assert np.allclose(paths[0], expected, atol=0.02)
    steps = np.diff(paths[0], axis=0)
    assert np.allclose(np.linalg.norm(steps, axis=1), speed * DT, atol=1e-3)
    assert np.allclose(steps, steps[0], atol=1e-4)  # straight: every step the same vector
    assert tracker.predict_paths([], 1.0, 0.1).shape == (0, 10, 2)


def test_a_predicted_turn_fades_with_turn_decay_seconds():
    turning = Sighting(2.0, 0.0, CONFIDENT, TRUTH, heading=math.pi / 2, velocity=(0.5, 1.0))
    ends = {}
    for decay in (0.5, math.inf):
        tracker = Tracker(TrackerConfig(turn_decay_seconds=decay, turn_rate_sd=0.01, speed_sd=0.01,
                                        heading_deg=1.0))
        tracker.step(frame(0, turning), (0.0, 0.0), DT)
        ends[decay] = tracker.predict_paths(tracker.tracks, horizon_s=2 * math.pi, step_s=0.05)[0, -1]
    assert np.allclose(ends[math.inf], (2.0, 0.0), atol=0.02)  # one whole circle of radius 0.5 m
    assert np.linalg.norm(ends[0.5] - (2.0, 0.0)) > 1.0  # the fading turn straightens out


def test_a_hidden_robot_s_turn_fades_as_it_coasts_and_a_seen_one_s_does_not():
    """A robot seen turning then hidden is coasted on a turn that fades (a robot seldom circles for long)."""
    config = TrackerConfig(turn_decay_seconds=1.0)
    tracker = Tracker(config)
    pose, robot = np.zeros(3), np.array([3.0, 0.0, math.pi / 2])
    for k in range(30):
        robot = drive_arc(robot, 0.4, 0.8, DT)
        tracker.step(frame(k, seen(pose, robot[:2], heading=robot[2], velocity=(0.4, 0.8))), (0.0, 0.0), DT)
    seen_rate = tracker.target.turn_rate
    assert seen_rate == pytest.approx(0.8, abs=0.05)
    for k in range(30, 50):  # 2 s hidden
        tracker.step(frame(k), (0.0, 0.0), DT)
    assert abs(tracker.target.turn_rate) < seen_rate * math.exp(-1.5)  # about exp(-2) of it
