"""The follower's association, now the tracker's gate: a look-alike's reading far from the target's track is not
the target's, and without association (the gate opened) it is; and every robot the OpenCV detector finds."""

from __future__ import annotations

import numpy as np

from deeptrack_cli.configs.sim import CameraConfig
from deeptrack_cli.follower import Ablation, Follower
from deeptrack_cli.perception.record import OPENCV
from deeptrack_cli.vision.detection import OPENCV_SCORE, every_robot
from tests.test_follower import FixedPredictor


def test_the_detector_finds_every_robot_with_its_box_and_bearing():
    camera = CameraConfig(width=160, height=120)
    image = np.full((120, 160, 3), 200, np.uint8)
    image[50:90, 30:62] = 40  # a robot left of centre, nearer (lower in the frame)
    image[55:75, 110:126] = 40  # one right of centre, farther
    found = every_robot(image, camera)
    assert [s.box for s in found] == [(30.0, 50.0, 32.0, 40.0), (110.0, 55.0, 16.0, 20.0)]
    assert found[0].bearing > 0 > found[1].bearing and found[0].distance < found[1].distance
    assert all(s.score == OPENCV_SCORE and s.source == OPENCV for s in found)  # weak: they start no track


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


def test_the_follower_keeps_its_target_s_track_past_a_look_alike_the_follower_without_association_takes():
    ticks = 5 + 10 + 10
    kept_follower = Follower.on_pair_network(ScriptedPredictor(switch=10), 0.5, standoff=2.0)
    kept = drive(kept_follower, ticks)
    misled_follower = Follower.on_pair_network(ScriptedPredictor(switch=10), 0.5, standoff=2.0,
                                               parts=Ablation(associate=False))
    misled = drive(misled_follower, ticks)
    assert kept[:15] == misled[:15]  # the same readings of the target: the same answers
    jump = 15  # the first frame of the look-alike
    assert misled[jump][1] > 0.3 and misled[jump][0] < 0  # it turns to the look-alike and backs off
    assert all(abs(v) < 0.05 and abs(w) < 0.05 for v, w in kept[jump:])  # it stays on where the target should be
    target = kept_follower.tracker.target
    assert not target.matched and target.since_matched > 0.9  # the target's track coasts, unmatched
    place = np.hypot(*target.position())
    assert abs(place - 2.0) < 0.05
    assert np.hypot(*misled_follower.tracker.target.position()) < 1.8  # the misled track took the look-alike
