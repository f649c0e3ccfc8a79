"""The pair network as a perceiver (pair_perception.py) and the network follower on the pipeline."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from typer.testing import CliRunner

from deeptrack_cli.cli.main import app
from deeptrack_cli.configs.sim import CameraConfig
from deeptrack_cli.envs.free_range import bin_bearings
from deeptrack_cli.pair_perception import PairPerceiver
from deeptrack_cli.perception.record import NETWORK, OPENCV
from tests.test_follower import FixedPredictor

runner = CliRunner()
BEARINGS = bin_bearings(60.0, 12)


def grey_frame(seed: int = 0) -> np.ndarray:
    return np.random.default_rng(seed).integers(0, 255, (120, 160, 3), dtype=np.uint8)


def test_no_record_until_the_pair_is_there_then_the_networks_one_robot_and_its_spread():
    predictor = FixedPredictor([2.2, 0.1, 0.3], [0.3, 0.1], visible_logit=2.0)
    perceiver = PairPerceiver(predictor, gap_seconds=0.5, camera=None, bearings=BEARINGS)
    answers = [perceiver.perceive(grey_frame(k), 0.1 * k, np.array([0.2, 0.0])) for k in range(7)]
    assert answers[:5] == [None] * 5  # 0.0 .. 0.4 s: not yet 0.9 of the gap apart
    record = answers[5]
    assert record.time == pytest.approx(0.5) and record.free_floor is None
    (robot,) = record.robots  # no camera: no OpenCV sightings
    assert robot.source == NETWORK and robot.score == pytest.approx(1 / (1 + math.exp(-2.0)))
    assert (robot.distance, robot.bearing) == pytest.approx((2.2, 0.1))
    assert robot.heading is None and robot.velocity is None  # the tracker reads the motion from the places
    assert perceiver.reading.heading == pytest.approx(0.3) and perceiver.reading.speed == pytest.approx(0.3)
    np.testing.assert_allclose(predictor.calls[-1], [0.2, 0.0])  # what the robot drove between the frames


def test_a_given_scan_is_the_records_free_floor_and_opencv_blobs_come_as_weak_sightings():
    from deeptrack_cli.vision.detection import OPENCV_SCORE

    frame = np.full((120, 160, 3), 200, np.uint8)
    frame[50:90, 30:62] = 40  # two dark grey robots (tests/test_association.py's frame)
    frame[55:75, 110:126] = 40
    perceiver = PairPerceiver(FixedPredictor([2.0, 0.0, 0.0], [0.0, 0.0]), 0.1, CameraConfig(width=160, height=120),
                              BEARINGS)
    perceiver.perceive(frame, 0.0, np.zeros(2))
    scan = np.linspace(1.0, 2.0, 12)
    record = perceiver.perceive(frame, 0.1, np.zeros(2), scan=scan)
    np.testing.assert_array_equal(record.free_floor.ranges, scan)
    blobs = [s for s in record.robots if s.source == OPENCV]
    assert [s.box for s in blobs] == [(30, 50, 32, 40), (110, 55, 16, 20)]
    assert all(s.score == OPENCV_SCORE for s in blobs) and blobs[0].bearing > 0 > blobs[1].bearing


def test_a_non_finite_reading_is_refused_and_leaves_the_buffer_as_it_was():
    predictor = FixedPredictor([2.0, 0.0, 0.0], [0.0, 0.0])
    perceiver = PairPerceiver(predictor, 0.1, None, BEARINGS)
    perceiver.perceive(grey_frame(), 0.0, np.zeros(2))
    kept = [entry[0] for entry in perceiver.frames]
    predictor.outputs = {**predictor.outputs, "pose": np.array([math.nan, 0.0, 0.0])}
    with pytest.raises(ValueError, match="non-finite reading"):
        perceiver.perceive(grey_frame(1), 0.1, np.zeros(2))
    assert [entry[0] for entry in perceiver.frames] == kept


def test_the_follower_s_old_name_runs_the_follower_in_the_continuous_loop(tiny_follower, tmp_path):
    result = runner.invoke(app, ["track", "--mode", "continuous", "--policy", "network-follower", "--model",
                                 str(tiny_follower), "--episodes", "1", "--seconds", "3", "--workers", "1",
                                 "--out", str(tmp_path / "t")])
    assert result.exit_code == 0, result.output
    (row,) = json.loads((tmp_path / "t" / "track.json").read_text())["episodes"]["follower"]  # its name now
    assert row["time_tracked_s"] > 0


def test_the_network_follower_without_a_model_is_one_line(tmp_path):
    result = runner.invoke(app, ["track", "--mode", "continuous", "--policy", "network-follower", "--episodes", "1",
                                 "--seconds", "2", "--out", str(tmp_path / "t")])
    assert result.exit_code == 2 and "needs --model with a follower checkpoint" in result.output
    assert not (tmp_path / "t").exists()
