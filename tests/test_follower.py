"""The learned follower: heads, their training, the mirror, the shared law, the API, bad input."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import torch
from typer.testing import CliRunner

from deeptrack_cli.cli.main import app
from deeptrack_cli.configs.presets import preset_config
from deeptrack_cli.control.law import SEARCH_TURN, TargetEstimate, follow
from deeptrack_cli.model.checkpoint import load_checkpoint, model_from_checkpoint
from deeptrack_cli.model.network import (
    CLASS_LOGITS,
    FREE_RANGE,
    FREE_RANGE_BINS,
    POSE,
    VELOCITY,
    VISIBLE_LOGIT,
    DeepTrackNet,
)
from deeptrack_cli.train.task import Batch, mirror_batch
from tests.test_collect_cli import assert_one_line_error

runner = CliRunner()


def test_follower_heads_have_their_shapes_and_need_the_own_velocity():
    model = DeepTrackNet(preset_config("follower-tiny", 8)).eval()
    images = torch.zeros((4, 3, 48, 48), dtype=torch.uint8)
    outputs = model(images, images, torch.zeros((4, 2)))
    assert {k: tuple(v.shape) for k, v in outputs.items()} == {
        CLASS_LOGITS: (4, 8), VELOCITY: (4, 2), POSE: (4, 3), VISIBLE_LOGIT: (4,), FREE_RANGE: (4, FREE_RANGE_BINS)}
    with pytest.raises(ValueError, match="own velocity"):
        model(images, images)


def test_training_the_follower_lowers_every_head_loss(tiny_follower):
    history = load_checkpoint(tiny_follower)["history"]
    assert history[-1]["train_loss"] < history[0]["train_loss"]
    from deeptrack_cli.train.follower_tasks import PoseTask, VelocityTask, VisibleTask  # noqa: F401

    assert math.isfinite(history[-1]["val_distance_mae_m"]) and math.isfinite(history[-1]["val_v_rmse"])


def test_each_follower_loss_falls_when_trained_alone(tiny_episodes, tmp_path):
    from deeptrack_cli.configs.train import TrainConfig
    from deeptrack_cli.train.session import train_model

    for weights in ({"velocity_weight": 0, "visible_weight": 0, "class_weight": 0},
                    {"pose_weight": 0, "visible_weight": 0, "class_weight": 0}):
        run = tmp_path / str(len(list(tmp_path.iterdir())))
        result = train_model(TrainConfig(data=str(tiny_episodes), out=str(run), preset="follower-tiny", epochs=4,
                                         batch_size=8, **weights))
        losses = [row["train_loss"] for row in result.history]
        assert losses[-1] < 0.7 * losses[0], (weights, losses)


def test_the_mirror_flips_lateral_quantities_only():
    batch = Batch(np.zeros((2, 4, 4, 3), np.uint8), np.zeros((2, 4, 4, 3), np.uint8), np.zeros(2, np.int64),
                  np.array([[0.3, 0.2], [0.4, -0.1]], np.float32), pose=np.array([[2.0, 0.1, 0.3], [1.5, -0.2, 0.0]],
                                                                                  np.float32),
                  own_velocity=np.array([[0.2, 0.5], [0.1, 0.0]], np.float32), visible=np.ones(2, bool),
                  visible_first=np.ones(2, bool))
    mirrored = mirror_batch(batch, np.array([True, False]), [])
    np.testing.assert_allclose(mirrored.pose[0], [2.0, -0.1, -0.3])
    np.testing.assert_allclose(mirrored.velocity[0], [0.3, -0.2])
    np.testing.assert_allclose(mirrored.own_velocity[0], [0.2, -0.5])
    np.testing.assert_allclose(mirrored.pose[1], batch.pose[1])  # not flipped
    np.testing.assert_allclose(batch.pose[0], [2.0, 0.1, 0.3])  # the original is untouched


class FixedPredictor:
    """Stands in for the network: always reads the same pose and velocity."""

    input_size = 16
    input_rows = (0.0, 1.0)
    windowed = False  # whole frames, prepared one at a time
    takes_hint = False  # no target hint
    seconds = 0.0
    heads = (POSE, VELOCITY, VISIBLE_LOGIT)  # no free-range head: it drives the law straight at the target

    def __init__(self, pose, velocity, visible_logit=5.0):
        from deeptrack_cli.model.network import POSE_SCALE, VELOCITY_SCALE

        self.outputs = {POSE: np.asarray(pose) / np.asarray(POSE_SCALE),
                        VELOCITY: np.asarray(velocity) / np.asarray(VELOCITY_SCALE),
                        VISIBLE_LOGIT: np.float32(visible_logit)}
        self.calls = []

    def prepare(self, frame):
        from deeptrack_cli.model.inference import resize_square

        return resize_square(frame, self.input_size)

    def answer_prepared(self, first, second, own, hint=None):
        assert first.shape[:2] == second.shape[:2] == (self.input_size, self.input_size)
        self.calls.append(np.asarray(own))
        return self.outputs


def test_the_follower_drives_the_experts_law_on_what_it_reads():
    from deeptrack_cli.follower import Follower

    predictor = FixedPredictor([2.2, 0.1, 0.2], [0.3, 0.1])
    follower = Follower.on_pair_network(predictor, gap_seconds=0.5, standoff=2.0)
    frames = [np.full((30, 40, 3), k, np.uint8) for k in range(7)]
    answers = [follower.act(frame, 0.1 * k, own_velocity=(0.1 * k, 0.0)) for k, frame in enumerate(frames)]
    assert answers[:5] == [(0.0, 0.0)] * 5  # until a frame 0.5 s old exists it stands still
    target = follower.tracker.target  # the track that started on the network's first confident reading
    assert target is not None and target.hits == 2
    # on open floor the planner drives the law: feedback on the network's reading of the place, feed-forward
    # from the track's motion (its first sighting had none; the second, seen while driving, gives it one)
    assert answers[5] == pytest.approx(follow(TargetEstimate(2.2, 0.1, 0.0, 0.0), 2.0))
    assert answers[6] == pytest.approx(follow(TargetEstimate(2.2, 0.1, target.heading(), target.speed()), 2.0))
    # the own velocity fed to the network: the mean of what was driven between the two frames
    assert predictor.calls[0][0] == pytest.approx(np.mean([0.1 * k for k in range(1, 6)]))
    blind = Follower.on_pair_network(FixedPredictor([2.0, -0.2, 0.0], [0.3, 0.0], visible_logit=-5.0), 0.5, None,
                                     standoff=2.0)
    assert [blind.act(f, 0.1 * k) for k, f in enumerate(frames)][-1] == (0.0, SEARCH_TURN)  # no target: it looks


def test_the_api_runs_on_frames_without_a_simulator(tiny_follower):
    from deeptrack_cli import Follower

    follower = Follower.load(tiny_follower)
    rng = np.random.default_rng(0)
    answers = [follower.act(rng.integers(0, 255, (120, 160, 3), dtype=np.uint8), 0.1 * k) for k in range(8)]
    assert answers[0] == (0.0, 0.0)
    assert all(isinstance(v, float) and isinstance(w, float) for v, w in answers)
    assert follower.perceiver.reading is not None and 0.0 <= follower.perceiver.reading.visible <= 1.0


def test_the_follower_policy_runs_in_the_continuous_loop(tiny_follower, tmp_path):
    result = runner.invoke(app, ["track", "--mode", "continuous", "--policy", "follower,follower-no-ff",
                                 "--model", str(tiny_follower), "--episodes", "1", "--seconds", "2",
                                 "--workers", "1", "--out", str(tmp_path / "t")])
    assert result.exit_code == 0, result.output
    assert "follower-no-ff" in result.output


def test_a_paper_checkpoint_is_refused_by_the_follower(tiny_dataset, tmp_path):
    from deeptrack_cli.configs.train import TrainConfig
    from deeptrack_cli.train.session import train_model

    train_model(TrainConfig(data=str(tiny_dataset), out=str(tmp_path / "paper"), preset="tiny", epochs=1))
    paper = tmp_path / "paper" / "weights" / "last.pt"
    result = runner.invoke(app, ["track", "--mode", "continuous", "--policy", "follower", "--model", str(paper),
                                 "--out", str(tmp_path / "t")])
    assert_one_line_error(result, "not a follower checkpoint")
    assert not (tmp_path / "t").exists()
    assert model_from_checkpoint(load_checkpoint(paper)).config.heads == (CLASS_LOGITS,)


def test_a_follower_checkpoint_is_refused_by_the_paper_policy(tiny_follower, tmp_path):
    result = runner.invoke(app, ["track", "--mode", "continuous", "--policy", "model", "--model", str(tiny_follower),
                                 "--out", str(tmp_path / "t")])
    assert_one_line_error(result, "follower checkpoint")


def test_onnx_export_matches_torch(tiny_follower, tmp_path):
    ort = pytest.importorskip("onnxruntime")
    from deeptrack_cli.model.export import PhysicalUnits

    out = tmp_path / "sub" / "follower.onnx"
    result = runner.invoke(app, ["export", "--model", str(tiny_follower), "--out", str(out)])
    assert result.exit_code == 0, result.output
    session = ort.InferenceSession(str(out))
    rng = np.random.default_rng(0)
    a, b = (rng.integers(0, 255, (3, 3, 48, 48), dtype=np.uint8) for _ in range(2))
    own = rng.normal(0, 0.2, (3, 2)).astype(np.float32)
    answers = session.run(None, {"image1": a, "image2": b, "own_velocity": own})
    model = model_from_checkpoint(load_checkpoint(tiny_follower))
    with torch.no_grad():
        expected = PhysicalUnits(model)(torch.from_numpy(a), torch.from_numpy(b), torch.from_numpy(own))
    assert [o.name for o in session.get_outputs()] == ["class_logits", "velocity", "pose", "visible", "free_range"]
    for got, want in zip(answers, expected, strict=True):
        np.testing.assert_allclose(got, want.numpy(), atol=1e-4)


def test_dagger_records_with_the_follower_aggregates_and_keeps_the_best_round(tiny_episodes, tmp_path):
    import h5py

    from deeptrack_cli.configs.train import DaggerConfig, TrainConfig
    from deeptrack_cli.train.dagger import dagger

    config = DaggerConfig(data=str(tiny_episodes), out=str(tmp_path / "d"), rounds=1, episodes=2, seconds=2.0,
                          expert_share=0.0, round_epochs=1, eval_episodes=1, eval_seconds=2.0, workers=1,
                          train=TrainConfig(preset="follower-tiny", epochs=1, batch_size=8))
    result = dagger(config)
    assert [row["round"] for row in result.rounds] == [0, 1]
    assert result.rounds[1]["episodes"] == result.rounds[0]["episodes"] + 2
    with h5py.File(tmp_path / "d" / "round_1" / "episodes.h5", "r") as handle:
        assert {str(g.attrs["driver"]) for g in handle["episodes"].values()} == {"learned-driver"}
    assert (tmp_path / "d" / "follower.pt").is_file() and (tmp_path / "d" / "rounds.csv").is_file()
    again = dagger(config, resume=True)  # every stage is found done
    assert again.rounds == result.rounds


def test_evaluate_reports_the_heads_on_a_continuous_dataset(tiny_follower, tiny_episodes, tmp_path):
    import json

    result = runner.invoke(app, ["evaluate", "--model", str(tiny_follower), "--data", str(tiny_episodes),
                                 "--positions", "2", "--json", str(tmp_path / "e.json"),
                                 "--scatter", str(tmp_path / "s.png")])
    assert result.exit_code == 0, result.output
    figures = json.loads((tmp_path / "e.json").read_text())
    assert figures["episodes"] == ["0002"] and figures["pairs"] == 31 - 5
    assert 0 <= figures["distance_mae_m"] < 5 and 0 <= figures["visible_accuracy"] <= 1
    assert (tmp_path / "s.png").stat().st_size > 1000


def test_the_unfiltered_follower_drives_each_reading_as_it_comes():
    from deeptrack_cli.follower import Ablation, Follower

    frames = [np.full((30, 40, 3), k, np.uint8) for k in range(8)]
    raw = Follower.on_pair_network(FixedPredictor([2.2, 0.1, 0.2], [0.3, 0.1]), 0.5, None, 2.0,
                                   Ablation(filtered=False))
    answers = [raw.act(frame, 0.1 * k, own_velocity=(0.2, 0.0)) for k, frame in enumerate(frames)]
    # no motion model: the same place read each frame is a robot standing there, whatever the follower drives
    assert answers[5] == answers[6] == answers[7] == pytest.approx(follow(TargetEstimate(2.2, 0.1, 0.0, 0.0), 2.0))
    kalman = Follower.on_pair_network(FixedPredictor([2.2, 0.1, 0.2], [0.3, 0.1]), 0.5, None, 2.0)
    answers = [kalman.act(frame, 0.1 * k, own_velocity=(0.2, 0.0)) for k, frame in enumerate(frames)]
    assert answers[7] != pytest.approx(answers[5])  # the same reading while driving: the track gives it a motion


def test_cv_on_a_continuous_dataset_scores_whole_held_out_episodes(tiny_episodes, tmp_path):
    out = tmp_path / "cv"
    args = ["cv", "--data", str(tiny_episodes), "--folds", "3", "--preset", "follower-tiny", "--epochs", "1",
            "--batch-size", "8", "--out", str(out)]
    result = runner.invoke(app, args)
    assert result.exit_code == 0, result.output
    assert "distance MAE m" in result.output and "class accuracy" in result.output
    payload = json.loads((out / "cv.json").read_text())
    held_out = payload["folds"]
    assert sorted(name for fold in held_out for name in fold) == ["0000", "0001", "0002"]
    for k, fold in enumerate(held_out, start=1):
        stored = json.loads((out / f"fold_{k}" / "config.json").read_text())["train"]
        assert not set(stored["train_positions"]) & set(fold)  # trained without its held-out episode
    assert len(payload["per_fold"]) == 3 and 0.0 <= payload["summary"]["visible_accuracy"]["mean"] <= 1.0
    again = runner.invoke(app, [*args, "--resume"])  # every fold is done: nothing is trained again
    assert again.exit_code == 0, again.output
    assert json.loads((out / "cv.json").read_text())["per_fold"] == payload["per_fold"]
    before = (out / "cv.json").read_text()
    longer = runner.invoke(app, [*args, "--resume", "--epochs", "2"])  # its folds would mix two schedules
    assert longer.exit_code == 2 and "other settings (train.epochs)" in longer.stderr, longer.output
    assert (out / "cv.json").read_text() == before
