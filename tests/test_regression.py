"""The velocity regression head on the paper's dataset, and the paper's scaled tanh."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import torch
from typer.testing import CliRunner

from deeptrack_cli.cli.main import app
from deeptrack_cli.configs.presets import preset_config
from deeptrack_cli.domain.classes import PAPER_CLASSES, nearest_class
from deeptrack_cli.model.inference import answer_classes, answer_velocities
from deeptrack_cli.model.network import CLASS_LOGITS, VELOCITY, VELOCITY_SCALE, DeepTrackNet, ModelConfig, ScaledTanh
from deeptrack_cli.train.follower_tasks import VelocityTask
from deeptrack_cli.train.task import Batch, mirror_batch
from tests.test_collect_cli import assert_one_line_error

runner = CliRunner()
CLASSES = np.asarray(PAPER_CLASSES)


def _pairs_batch(velocity) -> Batch:
    velocity = np.asarray(velocity, dtype=np.float32)
    images = np.zeros((len(velocity), 8, 8, 3), np.uint8)
    return Batch(images, images.copy(), nearest_class(CLASSES, velocity), velocity)


def test_regression_targets_are_the_commanded_velocity_and_the_loss_is_zero_on_them():
    batch = _pairs_batch([[0.31, 0.12], [0.05, -0.29]])
    task = VelocityTask(1.0, CLASSES)
    targets = task.targets(batch, torch.device("cpu"))
    scale = np.asarray(VELOCITY_SCALE)
    np.testing.assert_allclose(targets[:, :2].numpy(), batch.velocity / scale, rtol=1e-6)
    assert targets[:, 2].tolist() == [1.0, 1.0]  # a stop-and-go dataset has no visibility per frame: every pair counts
    exact = {VELOCITY: targets[:, :2].clone()}
    assert float(task.loss(exact, targets)) == 0.0
    assert float(task.loss({VELOCITY: exact[VELOCITY] + 0.5}, targets)) > 0.0


def test_the_mirror_negates_w_in_the_regression_target():
    batch = _pairs_batch([[0.3, 0.2], [0.4, -0.1]])
    task = VelocityTask(1.0, CLASSES)
    mirrored = mirror_batch(batch, np.array([True, False]), [task])
    before, after = (task.targets(b, torch.device("cpu"))[:, :2].numpy() for b in (batch, mirrored))
    np.testing.assert_allclose(after[0], [before[0, 0], -before[0, 1]])
    np.testing.assert_allclose(after[1], before[1])
    # the mirrored pair's class is that of (v, -w): a velocity-only network's running accuracy
    assert mirrored.label.tolist() == [nearest_class(CLASSES, np.array([[0.3, -0.2]]))[0], batch.label[1]]
    assert batch.label.tolist() == nearest_class(CLASSES, batch.velocity).tolist()  # the original is untouched


def test_the_regression_heads_class_is_the_nearest_class_of_its_answer():
    answers = np.array([[0.21, 0.19], [0.49, -0.01], [0.38, -0.27], [0.1, 0.3]], dtype=np.float32)
    outputs = {VELOCITY: answers / np.asarray(VELOCITY_SCALE, dtype=np.float32)}
    np.testing.assert_array_equal(answer_classes(outputs, CLASSES), nearest_class(CLASSES, answers))
    np.testing.assert_allclose(answer_velocities(outputs, CLASSES), answers, rtol=1e-6)
    logits = np.zeros((4, 8), np.float32)
    logits[np.arange(4), [7, 0, 3, 5]] = 5.0
    both = {CLASS_LOGITS: logits, **outputs}
    assert answer_classes(both, CLASSES).tolist() == [7, 0, 3, 5]  # beside a class head, the class head's class
    np.testing.assert_allclose(answer_velocities({CLASS_LOGITS: logits}, CLASSES), CLASSES[[7, 0, 3, 5]])


def test_training_the_velocity_head_lowers_its_loss_and_reports_rmse(learnable_dataset, tmp_path):
    from deeptrack_cli.configs.train import TrainConfig
    from deeptrack_cli.train.session import train_model

    result = train_model(TrainConfig(data=str(learnable_dataset), out=str(tmp_path / "run"), preset="tiny",
                                     heads=("velocity",), epochs=6, batch_size=8, val_positions=("3",)))
    losses = [row["train_loss"] for row in result.history]
    assert losses[-1] < losses[0]
    last = result.final
    assert math.isfinite(last["val_v_rmse"]) and math.isfinite(last["val_w_rmse"]) and 0 <= last["val_accuracy"] <= 1
    assert result.model.config.heads == (VELOCITY,)
    assert (tmp_path / "run" / "velocity_scatter.png").is_file()  # train plots its held-out positions' answers
    scatter = tmp_path / "scatter.png"
    evaluated = runner.invoke(app, ["evaluate", "--model", str(tmp_path / "run" / "weights" / "last.pt"),
                                    "--data", str(learnable_dataset), "--scatter", str(scatter), "--no-test-mirror",
                                    "--json", str(tmp_path / "e.json")])
    assert evaluated.exit_code == 0, evaluated.output
    assert "RMSE v" in evaluated.output and scatter.is_file()
    payload = json.loads((tmp_path / "e.json").read_text())
    assert payload["v_rmse"] >= 0 and payload["w_rmse"] >= 0
    # the default, --test-mirror, scores the answers averaged with the mirrored pairs' (it reaches the prediction)
    from deeptrack_cli.data.dataset import open_pairs
    from deeptrack_cli.model.inference import predict_mirror_averaged
    from deeptrack_cli.model.runtime import pick_runtime
    from deeptrack_cli.train.pairs import load_pairs

    mirrored = runner.invoke(app, ["evaluate", "--model", str(tmp_path / "run" / "weights" / "last.pt"),
                                   "--data", str(learnable_dataset), "--test-mirror",
                                   "--json", str(tmp_path / "m.json")])
    assert mirrored.exit_code == 0, mirrored.output
    with open_pairs(learnable_dataset) as handle:
        pairs = load_pairs(handle, sorted(handle["positions"]), result.model.config.input_size)
    model = result.model.eval()
    answer = answer_velocities(predict_mirror_averaged(model, pairs.image1, pairs.image2, pick_runtime(), CLASSES),
                               CLASSES)
    expected = float(np.sqrt(((answer[:, 1] - pairs.velocity[:, 1]) ** 2).mean()))
    assert json.loads((tmp_path / "m.json").read_text())["w_rmse"] == pytest.approx(expected, rel=1e-3)
    assert expected != pytest.approx(payload["w_rmse"], rel=1e-3)  # and they differ from the plain answers'


def test_cv_with_both_heads_reports_rmse_per_fold(tiny_dataset, tmp_path):
    out = tmp_path / "cv"
    result = runner.invoke(app, ["cv", "--data", str(tiny_dataset), "--folds", "3", "--preset", "tiny",
                                 "--heads", "class,velocity", "--epochs", "1", "--batch-size", "4", "--out", str(out)])
    assert result.exit_code == 0, result.output
    assert "RMSE" in result.output and (out / "velocity_scatter.png").is_file()
    payload = json.loads((out / "cv.json").read_text())
    assert len(payload["v_rmse_per_fold"]) == 3 and all(v >= 0 for v in payload["w_rmse_per_fold"])
    stored = json.loads((out / "fold_1" / "fold_result.json").read_text())
    assert len(stored["velocity"]) == len(stored["predicted"])  # the velocity head's answers, kept per pair


def test_a_pair_dataset_refuses_heads_it_has_no_truth_for(tiny_dataset, tmp_path):
    result = runner.invoke(app, ["train", "--data", str(tiny_dataset), "--preset", "tiny", "--heads", "pose",
                                 "--epochs", "1", "--out", str(tmp_path / "t")])
    assert_one_line_error(result, "--heads")
    result = runner.invoke(app, ["train", "--data", str(tiny_dataset), "--heads", "speed",
                                 "--out", str(tmp_path / "u")])
    assert_one_line_error(result, "speed")


def test_the_paper_preset_uses_the_scaled_tanh_of_its_text():
    assert float(ScaledTanh()(torch.tensor(1.0))) == pytest.approx(1.0, abs=2e-4)  # LeCun: f(1) = 1
    assert float(ScaledTanh()(torch.tensor(100.0))) == pytest.approx(1.7159, abs=1e-4)
    paper = DeepTrackNet(preset_config("paper", 8))
    assert paper.config.activation == "scaled_tanh"
    assert any(isinstance(layer, ScaledTanh) for layer in paper.branch1)
    assert not any(isinstance(layer, torch.nn.ReLU) for layer in [*paper.branch1, *paper.merge])
    assert preset_config("cpu", 8).activation == "relu"
    with pytest.raises(ValueError, match="activation"):
        DeepTrackNet(ModelConfig(input_size=64, num_classes=8, activation="sigmoid"))


def test_test_time_mirror_averaging_answers_a_mirrored_pair_with_the_mirrored_answer():
    """Averaging with the mirror makes the network exactly equivariant: the mirrored pair gets
    the mirror of the pair's answer (w negated, each class moved to its mirror class)."""
    from deeptrack_cli.model.inference import mirror_class_index, predict_mirror_averaged, unmirror
    from deeptrack_cli.model.runtime import pick_runtime

    torch.manual_seed(0)
    model = DeepTrackNet(ModelConfig(input_size=48, num_classes=8, branch_channels=(8, 8, 8), merge_channels=16,
                                     fc_hidden=(16, 16), heads=(CLASS_LOGITS, VELOCITY)))
    rng = np.random.default_rng(0)
    image1, image2 = (rng.integers(0, 255, (3, 48, 48, 3), dtype=np.uint8) for _ in range(2))
    runtime = pick_runtime("fp32", 1)
    answer = predict_mirror_averaged(model, image1, image2, runtime, CLASSES)
    mirrored = predict_mirror_averaged(model, np.ascontiguousarray(image1[:, :, ::-1]),
                                       np.ascontiguousarray(image2[:, :, ::-1]), runtime, CLASSES)
    expected = unmirror(answer, CLASSES)
    np.testing.assert_allclose(mirrored[VELOCITY], expected[VELOCITY], atol=1e-5)
    np.testing.assert_allclose(np.exp(mirrored[CLASS_LOGITS]), np.exp(expected[CLASS_LOGITS]), atol=1e-5)
    # the paper's table is symmetric in w: class [0.2, -0.2] and [0.2, 0.2] swap, [0.2, 0] stays
    assert mirror_class_index(CLASSES).tolist() == [2, 1, 0, 4, 3, 7, 6, 5]
