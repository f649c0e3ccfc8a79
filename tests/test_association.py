"""The follower's association: the gate on the filter's prediction, the choice among a frame's readings,
coasting, every robot the detector finds, and the follower with and without it (no simulator)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from deeptrack_cli.configs.sim import CameraConfig
from deeptrack_cli.control.association import DETECTOR, NETWORK, Candidate, Prediction, associate
from deeptrack_cli.control.law import TargetEstimate, follow
from deeptrack_cli.control.target_filter import TargetFilter
from deeptrack_cli.follower import COAST_SECONDS, Follower
from deeptrack_cli.vision.detection import every_robot
from tests.test_follower import FixedPredictor

SURE = Prediction(2.0, 0.0, np.diag([0.05 ** 2, math.radians(2.0) ** 2]))


def test_the_gate_takes_a_reading_where_the_target_should_be_and_refuses_a_look_alike_far_from_it():
    near = Candidate(2.1, math.radians(2.0), NETWORK)
    taken = associate(SURE, near, [])
    assert taken.chosen == near and taken.scores[0] < 3.0
    look_alike = Candidate(1.2, math.radians(20.0), NETWORK)
    refused = associate(SURE, look_alike, [])
    assert refused.chosen is None and refused.scores[0] > 30.0


def test_of_two_robots_in_the_gate_the_one_nearest_the_prediction_wins_whatever_their_order():
    wide = Prediction(2.0, 0.0, np.diag([0.3 ** 2, math.radians(8.0) ** 2]))
    target = Candidate(2.05, math.radians(1.0), DETECTOR, (70, 40, 20, 30))
    other = Candidate(2.4, math.radians(-9.0), DETECTOR, (20, 40, 20, 30))
    for detections in ([target, other], [other, target]):
        result = associate(wide, None, detections)
        assert all(score < 13.8 for score in result.scores)  # both inside the gate
        assert result.chosen == target and result.box == target.box


def test_the_networks_reading_inside_the_gate_is_preferred_and_one_outside_falls_to_the_detector():
    network = Candidate(2.1, 0.0, NETWORK)
    detected = Candidate(2.0, 0.0, DETECTOR, (70, 40, 20, 30))
    both = associate(SURE, network, [detected])
    assert both.chosen == network and both.box == detected.box  # the box under the network's reading
    misled = associate(SURE, Candidate(1.1, 0.4, NETWORK), [detected, Candidate(1.1, 0.4, DETECTOR, (0, 40, 20, 30))])
    assert misled.chosen == detected


def test_with_nothing_in_the_gate_it_coasts():
    result = associate(SURE, Candidate(3.5, 0.3, NETWORK), [Candidate(1.0, -0.4, DETECTOR, (0, 40, 20, 30))])
    assert result.chosen is None and result.box is None and len(result.candidates) == 2
    assert associate(SURE, None, []).chosen is None


def test_the_filters_predicted_position_is_its_estimate_and_spreads_while_it_coasts():
    kalman = TargetFilter()
    kalman.update(TargetEstimate(2.0, 0.2, 0.0, 0.3), turn_rate=0.0)
    distance, bearing, covariance = kalman.predicted_position()
    estimate = kalman.estimate()
    assert (distance, bearing) == pytest.approx((estimate.distance, estimate.bearing))
    assert math.sqrt(covariance[0, 0]) == pytest.approx(0.07, rel=0.05)  # the reading's range spread
    assert math.sqrt(covariance[1, 1]) == pytest.approx(math.radians(1.0), rel=0.05)  # and its bearing spread
    for _ in range(10):
        kalman.predict(np.array([0.2, 0.1]), 0.1)
    assert np.all(np.diag(kalman.predicted_position()[2]) > np.diag(covariance))
    kalman.update_position(2.0, 0.0, 0.15, 2.0)  # a detector's reading narrows it again
    assert kalman.predicted_position()[2][0, 0] < 0.15 ** 2


def test_the_detector_finds_every_robot_with_its_box_and_bearing():
    camera = CameraConfig(width=160, height=120)
    image = np.full((120, 160, 3), 200, np.uint8)
    image[50:90, 30:62] = 40  # a robot left of centre, nearer (lower in the frame)
    image[55:75, 110:126] = 40  # one right of centre, farther
    found = every_robot(image, camera)
    assert [s.box for s in found] == [(30, 50, 32, 40), (110, 55, 16, 20)]
    assert found[0].bearing > 0 > found[1].bearing and found[0].distance < found[1].distance


class ScriptedPredictor(FixedPredictor):
    """The network reads the target at 2 m ahead, then (after ``switch`` calls) a look-alike off to the left."""

    def __init__(self, switch: int):
        super().__init__([2.0, 0.0, 0.0], [0.0, 0.0])
        self.target, self.switch = dict(self.outputs), switch
        self.look_alike = FixedPredictor([1.3, 0.35, 0.0], [0.0, 0.0]).outputs

    def answer_prepared(self, first, second, own, hint=None):
        super().answer_prepared(first, second, own)
        return self.target if len(self.calls) <= self.switch else self.look_alike


def drive(follower: Follower, ticks: int) -> list[tuple[float, float]]:
    frames = [np.full((30, 40, 3), k, np.uint8) for k in range(ticks)]
    return [follower.act(frame, 0.1 * k) for k, frame in enumerate(frames)]


def test_the_follower_coasts_past_a_look_alike_that_the_follower_without_association_turns_to():
    ticks = 5 + 10 + int(COAST_SECONDS * 10) + 3
    kept = drive(Follower(ScriptedPredictor(switch=10), 0.5, standoff=2.0), ticks)
    misled = drive(Follower(ScriptedPredictor(switch=10), 0.5, standoff=2.0, associate=False), ticks)
    assert kept[:15] == misled[:15]  # the same readings of the target: the same answers
    jump = 15  # the first frame of the look-alike
    assert misled[jump][1] > 0.3 and misled[jump][0] < 0  # it turns to the look-alike and backs off
    coasting = jump + int(COAST_SECONDS * 10)
    assert all(abs(v) < 0.05 and abs(w) < 0.05 for v, w in kept[jump:coasting])  # on where the target should be
    assert kept[coasting] == (0.0, pytest.approx(0.4))  # after the coast: the track dropped, the search turn
    fresh = drive(Follower(FixedPredictor([1.3, 0.35, 0.0], [0.0, 0.0]), 0.5, standoff=2.0), 6)[-1]
    assert kept[coasting + 1] == pytest.approx(fresh)  # then the next reading starts a new track


def test_the_follower_without_association_keeps_no_association_and_answers_as_it_always_did():
    """Every reading taken: the law on each reading as the filter ran before association existed."""
    plain = Follower(ScriptedPredictor(switch=10), 0.5, standoff=2.0, associate=False)
    answers = drive(plain, 20)
    assert plain.last_association is None
    kalman = TargetFilter()
    for k, answer in enumerate(answers[5:], start=5):
        if k > 5:
            kalman.predict(np.zeros(2), 0.1)  # the robot was not moved: its own velocity stays zero
        reading = TargetEstimate(2.0, 0.0, 0.0, 0.0) if k < 15 else TargetEstimate(1.3, 0.35, 0.0, 0.0)
        kalman.update(reading, 0.0)
        moving = kalman.estimate()
        v, w = follow(TargetEstimate(reading.distance, reading.bearing, moving.heading, moving.speed), 2.0)
        assert answer == pytest.approx((min(max(v, -0.2), 0.7), min(max(w, -1.0), 1.0)))


def test_the_follower_without_association_drives_the_pinned_run_of_the_follower_before_it(tmp_path):
    """The ablation is the follower as it was: in the empty world its run equals the pin made before association."""
    from tests.pins import pins
    from tests.test_fingerprints_continuous import MODELS, PIN_FILE, RUNS, follower_run, run_hash

    policies, model = RUNS["track_follower"]
    ablation = tuple("follower-no-association" if name == "follower" else name for name in policies)
    folder = follower_run(tmp_path / "run", ablation, str(MODELS / model))
    assert run_hash(folder, ablation, 2) == pins(PIN_FILE)["track_follower"]


def test_the_followers_video_marks_draw_the_associated_robot_thick_and_the_others_thin():
    from deeptrack_cli.control.association import Association
    from deeptrack_cli.policies.follower import FollowerPolicy

    target = Candidate(2.0, 0.0, DETECTOR, (70, 50, 12, 16))
    other = Candidate(2.5, 0.4, DETECTOR, (20, 52, 10, 14))
    prediction = Prediction(2.0, 0.0, np.eye(2) * 0.01)
    policy = FollowerPolicy.__new__(FollowerPolicy)  # the marks need only the follower's last association
    policy.follower = type("Stub", (), {"last_association": Association(target, (target, other), (0.0, 9.0),
                                                                        prediction)})()
    marks = policy.video_marks()
    assert [(m.box, m.label, m.followed) for m in marks] == [((70, 50, 12, 16), "target", True),
                                                             ((20, 52, 10, 14), "other", False)]
    policy.follower.last_association = None
    assert policy.video_marks() == ()
