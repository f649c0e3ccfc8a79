"""The robot detector: its targets decode back to the labels, two close robots stay two, the scores are
right on constructed detections, a tiny detector trains through the CLI and lowers its loss, resumes,
exports, and bad input is one line."""

from __future__ import annotations

import csv
import math

import h5py
import numpy as np
import pytest
import torch
from typer.testing import CliRunner

from deeptrack_cli.cli.main import app
from deeptrack_cli.configs.detector import FREE_FLOOR, HEADING, HEATMAP, MOTION, OFFSET, PLACE, SIZE, DetectorConfig
from deeptrack_cli.data.episodes.layout import EPISODES_GROUP, ROBOT_COUNTS, ROBOT_LABELS
from deeptrack_cli.data.robot_labels import ROBOT_COLUMNS
from deeptrack_cli.errors import UserInputError
from deeptrack_cli.model.checkpoint import load_checkpoint
from deeptrack_cli.model.detector import RobotDetector, decode, frames_input, peaks
from deeptrack_cli.model.detector_checkpoint import load_detector, load_detector_payload
from deeptrack_cli.perception.record import DETECTOR, TRUTH, Sighting
from deeptrack_cli.perception.scores import IGNORED, RIGHT, WRONG, average_precision, detection_figures, match_frame
from deeptrack_cli.train.detector_data import COLUMN, DetectionFrames, batch_targets
from tests.test_collect_cli import assert_one_line_error

runner = CliRunner()
CONFIG = DetectorConfig(width=160, height=120, channels=(8, 8, 16, 16), head_channels=8)


def label(identity, box, pixels, forward, left, heading=0.3, v=0.2, w=-0.1) -> list[float]:
    row = dict(zip(ROBOT_COLUMNS, [0.0] * len(ROBOT_COLUMNS), strict=True))
    row.update(identity=identity, box_x=box[0], box_y=box[1], box_width=box[2], box_height=box[3], pixels=pixels,
               forward=forward, left=left, heading=heading, v=v, w=w, visible_share=1.0)
    return [row[name] for name in ROBOT_COLUMNS]


def frames_of(rows_per_frame: list[list[list[float]]]) -> DetectionFrames:
    n = len(rows_per_frame)
    counts = [len(rows) for rows in rows_per_frame]
    labels = np.array([row for rows in rows_per_frame for row in rows], np.float32).reshape(-1, len(ROBOT_COLUMNS))
    return DetectionFrames(frames=np.zeros((n, 120, 160, 3), np.uint8), previous=np.arange(n),
                           label_start=np.concatenate([[0], np.cumsum(counts)]), labels=labels,
                           free_floor=np.full((n, 12), 1.5, np.float32), episode=np.zeros(n, int),
                           time=np.arange(n) * 0.1, follower_pose=np.zeros((n, 3)),
                           episodes=[(0, "0000", "empty")], files=[])


def perfect_outputs(targets, config: DetectorConfig) -> dict[str, np.ndarray]:
    """What a detector that had learned its targets exactly would answer."""
    b = len(targets.heatmap)
    rows, cols = config.cells
    heat = np.clip(targets.heatmap, 1e-6, 1 - 1e-6)
    out = {HEATMAP: np.log(heat / (1 - heat))}
    for name in (OFFSET, SIZE, PLACE, HEADING, MOTION):
        out[name] = np.zeros((b, 2, rows, cols), np.float32)
        out[name][targets.where[:, 0], :, targets.where[:, 1], targets.where[:, 2]] = getattr(targets, name)
    out[FREE_FLOOR] = targets.free_floor
    return out


@pytest.mark.parametrize("flip", [False, True])
def test_the_targets_decode_back_to_the_labels(flip):
    """Targets built from labels, answered exactly, decode to the same robots (mirrored: their mirror)."""
    robots = [label(0, (40, 50, 20, 18), 300, 2.0, 0.4, heading=0.5), label(1, (100, 52, 16, 14), 200, 2.6, -0.5)]
    data = frames_of([robots])
    targets = batch_targets(data, np.array([0]), np.array([flip]), CONFIG)
    found = decode(perfect_outputs(targets, CONFIG), CONFIG)[0]
    assert len(found) == 2
    for row in robots:
        want = Sighting(row[COLUMN["forward"]], -row[COLUMN["left"]] if flip else row[COLUMN["left"]], 1.0, TRUTH)
        got = min(found, key=lambda s: abs(s.distance - want.distance))
        assert got.distance == pytest.approx(want.distance, abs=1e-4)
        assert got.bearing == pytest.approx(want.bearing, abs=1e-4)
        heading = row[COLUMN["heading"]] * (-1 if flip else 1)
        assert got.heading == pytest.approx(heading, abs=1e-4)
        width = row[COLUMN["box_width"]]
        x = 160 - row[COLUMN["box_x"]] - width if flip else row[COLUMN["box_x"]]
        assert got.box == pytest.approx((x, row[COLUMN["box_y"]], width, row[COLUMN["box_height"]]), abs=1e-3)
        assert got.source == DETECTOR


def test_two_peaks_on_one_robot_are_one_detection_and_two_robots_side_by_side_are_two():
    """Two robots cannot stand nearer than SAME_ROBOT_M on the floor: a second peak there is the same robot."""
    robots = [label(0, (40, 50, 30, 28), 900, 1.0, 0.2), label(1, (70, 50, 30, 28), 900, 1.0, -0.2)]
    targets = batch_targets(frames_of([robots]), np.array([0]), np.array([False]), CONFIG)
    outputs = perfect_outputs(targets, CONFIG)
    assert len(decode(outputs, CONFIG)[0]) == 2  # 0.4 m apart: two robots
    b, r, c = targets.where[0]
    outputs[HEATMAP][b, 0, r, c + 3] = 3.0  # a second peak three cells beside the first robot's ...
    for name in (OFFSET, SIZE, PLACE, HEADING):
        outputs[name][b, :, r, c + 3] = outputs[name][b, :, r, c]
    outputs[PLACE][b, 1, r, c + 3] += np.radians(12 * 60 / 160) / 0.05  # ... read at the same place (12 px on)
    found = decode(outputs, CONFIG)[0]
    assert len(found) == 2


def test_a_sliver_of_a_robot_is_neither_asked_for_nor_punished():
    data = frames_of([[label(0, (0, 50, 3, 5), 12, 2.0, 1.0)]])
    targets = batch_targets(data, np.array([0]), np.array([False]), CONFIG)
    assert len(targets.where) == 0 and 0.9 < targets.heatmap.max() < 1.0


def test_two_robots_a_few_pixels_apart_are_two_peaks():
    heat = np.zeros((30, 40))
    heat[10, 10], heat[10, 12] = 0.9, 0.8  # 8 px apart at stride 4
    heat[10, 11] = 0.5
    assert peaks(heat).tolist() == [[10, 10], [10, 12]]
    heat[10, 11] = 0.95  # a stronger cell between them: one robot
    assert peaks(heat).tolist() == [[10, 11]]


def box_sighting(box, score, identity=None, pixels=None, forward=2.0, left=0.0):
    return Sighting(forward, left, score, TRUTH if identity is not None else DETECTOR, box=box, identity=identity,
                    pixels=pixels)


def test_matching_counts_right_wrong_and_ignored_detections():
    truth = (box_sighting((10, 10, 20, 20), 1.0, 0, 400), box_sighting((60, 10, 10, 10), 1.0, 1, 50))
    found = (box_sighting((11, 11, 20, 20), 0.9), box_sighting((60, 10, 10, 10), 0.8),
             box_sighting((12, 10, 20, 20), 0.7), box_sighting((120, 80, 10, 10), 0.6))
    match = match_frame(found, truth)
    assert match.outcomes.tolist() == [RIGHT, IGNORED, WRONG, WRONG]  # the second robot is too small to be asked for
    assert match.to_find == 1


def test_average_precision_on_a_constructed_ranking():
    # ranked right, wrong, right of 2 robots: precision 1 at recall 0.5, 2/3 at recall 1
    assert average_precision(np.array([0.9, 0.8, 0.7]), np.array([RIGHT, WRONG, RIGHT]), 2) == pytest.approx(
        0.5 * 1 + 0.5 * 2 / 3)
    assert average_precision(np.array([0.9]), np.array([IGNORED]), 1) == 0.0


def test_detection_figures_split_errors_by_role_and_count_false_positives():
    truth = (box_sighting((10, 10, 20, 20), 1.0, 0, 400, 2.0, 0.0), box_sighting((80, 10, 20, 20), 1.0, 1, 400, 3.0))
    found = (box_sighting((10, 10, 20, 20), 0.9, forward=2.1), box_sighting((140, 90, 10, 10), 0.4),
             box_sighting((140, 10, 10, 10), 0.1))
    figures = detection_figures([(found, truth, "single")], operating_score=0.3)
    assert figures.recall == pytest.approx(0.5) and figures.false_per_frame == pytest.approx(1.0)
    assert figures.errors["target"]["distance_mae_m"] == pytest.approx(0.1)
    assert "distractor" not in figures.errors and figures.by_world["single"]["recall"] == pytest.approx(0.5)


def test_a_detector_checkpoint_is_refused_where_a_network_is_wanted(tmp_path):
    from deeptrack_cli.model.detector_checkpoint import save_detector

    path = tmp_path / "d.pt"
    save_detector(path, RobotDetector(CONFIG))
    assert load_detector(path)[0].config == CONFIG
    with pytest.raises(UserInputError, match="is a robot detector"):
        load_checkpoint(path)
    state = torch.load(path, weights_only=True)
    state["state_dict"].pop("stem.0.weight")
    torch.save(state, tmp_path / "broken.pt")
    with pytest.raises(UserInputError, match="do not fit"):
        load_detector_payload(tmp_path / "broken.pt")


def results(folder) -> list[dict]:
    with open(folder / "results.csv") as handle:
        return list(csv.DictReader(handle))


@pytest.fixture(scope="module")
def tiny_detector(tiny_episodes, tmp_path_factory):
    out = tmp_path_factory.mktemp("detector") / "run"
    result = runner.invoke(app, ["train", "--preset", "detector-tiny", "--data", str(tiny_episodes), "--out",
                                 str(out), "--epochs", "4", "--batch-size", "8", "--val-positions", "2",
                                 "--threads", "1"])
    assert result.exit_code == 0, result.output
    return out


def test_a_tiny_detector_trains_through_the_cli_and_lowers_its_loss(tiny_detector):
    rows = results(tiny_detector)
    assert len(rows) == 4 and float(rows[-1]["train_loss"]) < float(rows[0]["train_loss"])
    assert (tiny_detector / "weights" / "best.pt").is_file() and (tiny_detector / "curves.png").is_file()
    model, payload = load_detector(tiny_detector / "weights" / "last.pt")
    assert (model.config.width, model.config.height) == (64, 48) and payload["preset"] == "detector-tiny"
    from deeptrack_cli.configs.pipeline import pipeline_settings
    _, best = load_detector(tiny_detector / "weights" / "best.pt")
    assert best["pipeline"] == pipeline_settings()  # the follower it makes runs with today's planner and tracker


class Interrupted(Exception):
    pass


def test_a_resumed_detector_training_equals_an_uninterrupted_one(tiny_episodes, tmp_path):
    from deeptrack_cli.configs.train import TrainConfig
    from deeptrack_cli.train.detector import train_detector

    def config(out):
        return TrainConfig(data=str(tiny_episodes), out=str(out), preset="detector-tiny", epochs=3, batch_size=8,
                           threads=1)

    whole = train_detector(config(tmp_path / "whole"))
    steps = math.ceil(93 / 8)  # the steps of one epoch: 3 episodes of 31 frames, batches of 8

    def stop_in_the_second_epoch(step, total, **_):
        if step > steps + 2:
            raise Interrupted

    with pytest.raises(Interrupted):
        train_detector(config(tmp_path / "cut"), on_progress=stop_in_the_second_epoch)
    assert len(results(tmp_path / "cut")) == 1  # the first epoch was kept
    resumed = train_detector(config(tmp_path / "cut"), resume=True)
    assert [r["train_loss"] for r in resumed.history] == [r["train_loss"] for r in whole.history]
    a = load_detector(tmp_path / "whole" / "weights" / "last.pt")[0].state_dict()
    b = load_detector(tmp_path / "cut" / "weights" / "last.pt")[0].state_dict()
    assert all(torch.equal(a[k], b[k]) for k in a)


def test_resume_continues_from_last_and_refuses_other_settings(tiny_episodes, tiny_detector, tmp_path):
    import shutil

    run = tmp_path / "run"
    shutil.copytree(tiny_detector, run)
    refused = runner.invoke(app, ["train", "--preset", "detector-tiny", "--data", str(tiny_episodes), "--out",
                                  str(run), "--epochs", "4", "--batch-size", "16", "--val-positions", "2",
                                  "--threads", "1", "--resume"])
    assert_one_line_error(refused, "other settings")
    assert len(results(run)) == 4  # nothing written


def test_evaluate_scores_the_detector_beside_opencv_and_the_truth(tiny_detector, tiny_episodes, tmp_path):
    out = tmp_path / "eval.json"
    result = runner.invoke(app, ["evaluate", "--model", str(tiny_detector / "weights" / "best.pt"), "--data",
                                 str(tiny_episodes), "--json", str(out)])
    assert result.exit_code == 0, result.output
    assert "AP50" in result.output and "through the tracker" in result.output
    import json

    payload = json.loads(out.read_text())
    assert set(payload["sources"]) == {"detector", "opencv", "truth"}
    assert payload["sources"]["truth"]["identities"]["idf1"] == pytest.approx(1.0)
    assert 0.0 <= payload["sources"]["detector"]["recall"] <= 1.0
    own = payload["sources"]["detector"]["identities"]["target_track"]
    assert own["episodes"] == 3 and own["frames_misled"] == 0  # the empty world has no distractor to take


def test_the_export_answers_as_torch_does(tiny_detector, tmp_path):
    pytest.importorskip("onnxruntime")
    out = tmp_path / "detector.onnx"
    result = runner.invoke(app, ["export", "--model", str(tiny_detector / "weights" / "best.pt"), "--out", str(out)])
    assert result.exit_code == 0, result.output
    import onnxruntime

    model, _ = load_detector(tiny_detector / "weights" / "best.pt")
    frames = np.random.default_rng(0).integers(0, 255, (2, 48, 64, 3), dtype=np.uint8)
    with torch.inference_mode():
        want = model(frames_input(frames))
    session = onnxruntime.InferenceSession(str(out), providers=["CPUExecutionProvider"])
    got = session.run(None, {"frames": frames})
    names = [o.name for o in session.get_outputs()]
    for name, value in zip(names, got, strict=True):
        assert np.allclose(value, want[name].numpy(), atol=1e-4), name


def test_a_recording_without_labels_is_refused_in_one_line(tiny_episodes, tmp_path):
    import shutil

    old = tmp_path / "old.h5"
    shutil.copy(tiny_episodes, old)
    with h5py.File(old, "a") as handle:
        for name in handle[EPISODES_GROUP]:
            del handle[EPISODES_GROUP][name][ROBOT_LABELS], handle[EPISODES_GROUP][name][ROBOT_COUNTS]
    result = runner.invoke(app, ["train", "--preset", "detector-tiny", "--data", str(old), "--out",
                                 str(tmp_path / "run")])
    assert_one_line_error(result, "keeps no robot labels")
    assert not (tmp_path / "run").exists()


def test_a_frame_size_the_detector_cannot_read_is_refused(tiny_episodes, tmp_path):
    from deeptrack_cli.model.detector_checkpoint import save_detector

    other = tmp_path / "other.pt"
    save_detector(other, RobotDetector(CONFIG))  # reads 160x120; the recording is 64x48
    out = tmp_path / "eval.json"
    result = runner.invoke(app, ["evaluate", "--model", str(other), "--data", str(tiny_episodes), "--json", str(out)])
    assert_one_line_error(result, "the detector reads 160x120")
    assert not out.exists()


def test_a_detector_preset_refuses_data_parallel_training_in_one_line(tiny_episodes, tmp_path):
    result = runner.invoke(app, ["train", "--preset", "detector-tiny", "--data", str(tiny_episodes), "--out",
                                 str(tmp_path / "run"), "--nproc", "2"])
    assert_one_line_error(result, "--nproc applies to")
    assert not (tmp_path / "run").exists()


def test_a_detector_preset_refuses_a_pair_dataset(tiny_dataset, tmp_path):
    result = runner.invoke(app, ["train", "--preset", "detector-tiny", "--data", str(tiny_dataset), "--out",
                                 str(tmp_path / "run")])
    assert_one_line_error(result, "not a continuous")
    assert not (tmp_path / "run").exists()


def test_the_detector_answers_every_head_at_its_size():
    model = RobotDetector(DetectorConfig(frames=2, channels=(8, 8, 16, 16), head_channels=8)).eval()
    frames = np.zeros((3, 120, 160, 3), np.uint8)
    with torch.inference_mode():
        out = model(frames_input(np.concatenate([frames, frames], axis=3)))
    assert out[HEATMAP].shape == (3, 1, 30, 40) and out[MOTION].shape == (3, 2, 30, 40)
    assert out[FREE_FLOOR].shape == (3, 12) and math.isclose(float(torch.sigmoid(out[HEATMAP]).mean()), 0.05,
                                                              rel_tol=0.2)
