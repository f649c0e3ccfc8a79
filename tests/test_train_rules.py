"""Training rules that a run relies on: per-class figures, which epoch is best, where
training stops, and the bf16 path."""

from __future__ import annotations

import csv
import math

import numpy as np
import pytest
import torch

from deeptrack_cli.model.checkpoint import load_checkpoint
from deeptrack_cli.model.network import CLASS_LOGITS, DeepTrackNet, ModelConfig
from deeptrack_cli.model.runtime import bf16_supported, pick_runtime, to_input
from deeptrack_cli.train import trainer
from deeptrack_cli.train.metrics import accuracy, confusion_matrix, per_class
from deeptrack_cli.train.session import train_model
from tests.test_train import tiny_train


def results(folder) -> list[dict]:
    with open(folder / "results.csv") as handle:
        return [{k: float(v) for k, v in row.items()} for row in csv.DictReader(handle)]


# -- per-class precision, recall and F1 ----------------------------------------------------


def test_per_class_figures_of_a_hand_made_confusion_matrix():
    # rows: true class, columns: predicted. Class 2 has no support (its row is empty) yet is
    # predicted twice; class 3 is never predicted (its column is empty).
    truth = np.array([0, 0, 0, 0, 0, 1, 1, 1, 1, 1, 3, 3, 3])
    predicted = np.array([0, 0, 0, 1, 2, 0, 1, 1, 1, 1, 0, 0, 2])
    matrix = confusion_matrix(truth, predicted, 4)
    np.testing.assert_array_equal(matrix, [[3, 1, 1, 0],
                                           [1, 4, 0, 0],
                                           [0, 0, 0, 0],
                                           [2, 0, 1, 0]])
    assert accuracy(matrix) == pytest.approx(7 / 13)
    rows = per_class(matrix)
    assert [row["class"] for row in rows] == [0, 1, 2, 3]
    assert [row["support"] for row in rows] == [5, 5, 0, 3]
    # class 0: 3 right of 6 predicted, of 5 true
    assert rows[0]["precision"] == pytest.approx(3 / 6) and rows[0]["recall"] == pytest.approx(3 / 5)
    assert rows[0]["f1"] == pytest.approx(2 * 0.5 * 0.6 / (0.5 + 0.6))
    # class 1: 4 right of 5 predicted, of 5 true
    assert rows[1]["precision"] == pytest.approx(0.8) and rows[1]["recall"] == pytest.approx(0.8)
    assert rows[1]["f1"] == pytest.approx(0.8)
    # class 2: predicted twice, never right; no true pair, so no recall
    assert rows[2]["precision"] == 0.0 and math.isnan(rows[2]["recall"]) and rows[2]["f1"] == 0.0
    # class 3: never predicted, so no precision; none of its 3 pairs found
    assert math.isnan(rows[3]["precision"]) and rows[3]["recall"] == 0.0 and rows[3]["f1"] == 0.0
    for row in rows:
        assert isinstance(row["support"], int) and all(isinstance(row[k], float) for k in ("precision", "recall", "f1"))


def test_a_perfect_and_an_empty_confusion_matrix():
    perfect = per_class(confusion_matrix(np.array([0, 1, 1]), np.array([0, 1, 1]), 2))
    assert all(row["precision"] == row["recall"] == row["f1"] == 1.0 for row in perfect)
    empty = np.zeros((2, 2), dtype=np.int64)
    assert math.isnan(accuracy(empty))
    assert all(math.isnan(row["precision"]) and math.isnan(row["recall"]) and row["f1"] == 0.0
               for row in per_class(empty))


# -- which epoch becomes weights/best.pt ---------------------------------------------------


def scripted(monkeypatch, name: str, key: str, values: list[float]) -> None:
    """Replace the figure ``key`` that trainer.``name`` reports each epoch by ``values`` in turn."""
    real, queue = getattr(trainer, name), list(values)

    if name == "validate":
        def fake(*args, **kwargs):
            return {**real(*args, **kwargs), key: queue.pop(0)}
    else:  # _train_epoch -> (loss, accuracy, step)
        def fake(*args, **kwargs):
            _, acc, step = real(*args, **kwargs)
            return queue.pop(0), acc, step
    monkeypatch.setattr(trainer, name, fake)


def assert_best_is(folder, key: str, pick) -> int:
    rows = results(folder)
    expected = int(rows[int(pick([row[key] for row in rows]))]["epoch"])
    best, last = load_checkpoint(folder / "weights" / "best.pt"), load_checkpoint(folder / "weights" / "last.pt")
    assert best["epoch"] == expected, (best["epoch"], rows)
    assert len(best["history"]) == expected and best["history"][-1]["epoch"] == expected
    assert last["epoch"] == len(rows)
    if expected != len(rows):  # the best weights are those of that epoch, not the last ones
        assert any(not torch.equal(best["state_dict"][k], last["state_dict"][k]) for k in best["state_dict"])
    return expected


def test_best_is_the_epoch_of_the_highest_held_out_accuracy(learnable_dataset, tmp_path, monkeypatch):
    scripted(monkeypatch, "validate", "val_accuracy", [0.25, 0.75, 0.5, 0.7])
    train_model(tiny_train(learnable_dataset, tmp_path / "run", epochs=4, val_positions=("03",)))
    assert [row["val_accuracy"] for row in results(tmp_path / "run")] == [0.25, 0.75, 0.5, 0.7]
    assert assert_best_is(tmp_path / "run", "val_accuracy", np.argmax) == 2


def test_best_is_the_epoch_of_the_lowest_training_loss_without_a_held_out_set(learnable_dataset, tmp_path,
                                                                               monkeypatch):
    scripted(monkeypatch, "_train_epoch", "train_loss", [1.0, 0.4, 0.6, 0.5])
    train_model(tiny_train(learnable_dataset, tmp_path / "run", epochs=4))
    rows = results(tmp_path / "run")
    assert all(math.isnan(row["val_accuracy"]) for row in rows)
    assert assert_best_is(tmp_path / "run", "train_loss", np.argmin) == 2


def test_best_of_a_real_run_matches_its_results(learnable_dataset, tmp_path):
    """Unscripted: whatever the figures, best.pt holds an epoch of the best held-out accuracy."""
    train_model(tiny_train(learnable_dataset, tmp_path / "run", epochs=4, val_positions=("01",)))
    rows = results(tmp_path / "run")
    best = load_checkpoint(tmp_path / "run" / "weights" / "best.pt")["epoch"]
    assert rows[best - 1]["val_accuracy"] == max(row["val_accuracy"] for row in rows)


# -- training stops at --iterations --------------------------------------------------------


@pytest.mark.parametrize("iterations", [3, 9])
def test_training_stops_at_the_iteration_count(learnable_dataset, tmp_path, iterations):
    # 48 pairs in batches of 8: 6 steps an epoch; --epochs 5 would be 30 steps
    seen = []
    config = tiny_train(learnable_dataset, tmp_path / "run", epochs=5, iterations=iterations, optimizer="adamw",
                        lr_start=1e-3, lr_end=1e-4)
    result = train_model(config, on_progress=lambda done, total, **_: seen.append((done, total)))
    assert seen[-1] == (iterations, iterations) and max(done for done, _ in seen) == iterations
    assert len(result.history) == math.ceil(iterations / 6)
    rows = results(tmp_path / "run")
    assert len(rows) == len(result.history)
    last = load_checkpoint(tmp_path / "run" / "weights" / "last.pt")
    assert last["scheduler"]["last_epoch"] == iterations  # one scheduler step per optimizer step
    steps = {float(state["step"]) for state in last["optimizer"]["state"].values()}
    assert steps == {float(iterations)}  # AdamW counts its steps per parameter
    # the log-linear decay reaches lr_end at the last step, the first epoch ends part-way
    assert rows[-1]["lr"] == pytest.approx(1e-4, rel=1e-6)
    if len(rows) > 1:
        assert rows[0]["lr"] == pytest.approx(1e-3 * 0.1 ** (6 / (iterations - 1)), rel=1e-6)


@pytest.mark.parametrize("shape", ["log-linear", "cosine"])
def test_both_rate_shapes_run_from_lr_start_to_lr_end(shape):
    total = 101
    factors = [trainer.lr_factor(step, total, 1e-3, 1e-5, shape) for step in range(total + 5)]
    assert factors[0] == pytest.approx(1.0) and factors[total - 1] == pytest.approx(1e-2)
    assert factors[total:] == [factors[total - 1]] * 5  # past the end the rate stays at lr_end
    assert all(a >= b for a, b in zip(factors[:-1], factors[1:], strict=True))


def test_the_cosine_shape_stays_high_longer_than_the_log_linear_one():
    half = [trainer.lr_factor(50, 101, 1e-3, 1e-5, shape) for shape in ("log-linear", "cosine")]
    assert half[0] == pytest.approx(0.1)  # a constant factor a step: halfway is the geometric mean
    assert half[1] == pytest.approx((1e-5 + 0.5 * (1e-3 - 1e-5)) / 1e-3)  # halfway down the cosine


def test_a_config_that_names_no_shape_decays_log_linearly():
    from deeptrack_cli.configs.train import TrainConfig
    from deeptrack_cli.errors import UserInputError

    assert TrainConfig(preset="cpu").resolved("pairs").lr_shape == "log-linear"
    assert TrainConfig(preset="cpu", lr_shape="cosine").resolved("pairs").lr_shape == "cosine"
    with pytest.raises(UserInputError, match="--lr-shape"):
        TrainConfig(lr_shape="linear")


# -- the bf16 path -------------------------------------------------------------------------


def test_bf16_trains_a_tiny_model_with_a_finite_loss(learnable_dataset, tmp_path):
    if not bf16_supported(torch.device("cpu")):
        pytest.skip("this CPU has no bf16 support (neither AVX512-BF16 nor AMX)")
    from deeptrack_cli.train.task import Batch, ClassTask

    runtime = pick_runtime("bf16", threads=1)
    assert runtime.bf16 and "bf16" in runtime.describe()
    torch.manual_seed(0)
    config = ModelConfig(input_size=48, num_classes=2, branch_channels=(8, 16, 16), merge_channels=32,
                         fc_hidden=(64, 32), merge_batchnorm=True, dropout=0.0)
    model = DeepTrackNet(config).to(runtime.device, memory_format=torch.channels_last)
    optimizer = torch.optim.SGD(model.parameters(), lr=0.01, momentum=0.9)
    rng = np.random.default_rng(0)
    images = rng.integers(0, 255, (2, 8, 48, 48, 3), dtype=np.uint8)
    labels = np.array([0, 1] * 4)
    batch = Batch(images[0], images[1], labels, np.where(labels[:, None] == 0, [0.2, 0.0], [0.5, 0.0]))
    tasks = [ClassTask(np.array([[0.2, 0.0], [0.5, 0.0]]), 0.0)]
    with torch.no_grad(), runtime.autocast():
        logits = model(to_input(batch.image1, runtime), to_input(batch.image2, runtime))[CLASS_LOGITS]
    assert logits.dtype == torch.bfloat16  # autocast really runs the network in bf16
    model.train()
    losses = [float(trainer.train_step(model, optimizer, tasks, batch, runtime)[0].detach()) for _ in range(4)]
    assert all(math.isfinite(loss) for loss in losses), losses
    assert all(p.dtype == torch.float32 and torch.isfinite(p).all() for p in model.parameters())
    # and the whole `train` path with --precision bf16
    result = train_model(tiny_train(learnable_dataset, tmp_path / "run", epochs=1, iterations=4, precision="bf16"))
    assert "bf16" in result.runtime
    assert all(math.isfinite(row["train_loss"]) for row in result.history)
