"""The model that ships in models/: it loads safely, rebuilds alone, evaluates and tracks."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import torch
from typer.testing import CliRunner

from deeptrack_cli.cli.main import app
from deeptrack_cli.domain.classes import PAPER_CLASSES
from deeptrack_cli.model.checkpoint import checkpoint_classes, load_checkpoint, model_from_checkpoint, write_release
from deeptrack_cli.model.network import CLASS_LOGITS

SHIPPED = Path(__file__).resolve().parent.parent / "models" / "paper-cpu.pt"


def test_the_shipped_model_rebuilds_alone_with_the_papers_classes():
    payload = load_checkpoint(SHIPPED)
    model = model_from_checkpoint(payload)
    np.testing.assert_allclose(checkpoint_classes(payload), PAPER_CLASSES)
    assert model.config.input_size == 128 and payload["preset"] == "cpu"
    assert "optimizer" not in payload  # a release carries no training state
    assert payload["train_config"]["epochs"] == 14 and payload["dataset_fingerprint"]
    x = torch.zeros(1, 3, 128, 128, dtype=torch.uint8)
    with torch.no_grad():
        assert model(x, x)[CLASS_LOGITS].shape == (1, 8)


def test_the_shipped_model_evaluates_and_tracks(tiny_dataset, tmp_path):
    runner = CliRunner()
    result = runner.invoke(app, ["evaluate", "--model", str(SHIPPED), "--data", str(tiny_dataset),
                                 "--json", str(tmp_path / "eval" / "eval.json")])
    assert result.exit_code == 0, result.output
    assert json.loads((tmp_path / "eval" / "eval.json").read_text())["pairs"] == 9
    result = runner.invoke(app, ["track", "--model", str(SHIPPED), "--data", str(tiny_dataset), "--policy", "model",
                                 "--episodes", "1", "--steps", "2", "--workers", "1", "--out", str(tmp_path / "t")])
    assert result.exit_code == 0, result.output
    assert (tmp_path / "t" / "track.json").is_file()


def test_a_release_drops_the_training_state_and_keeps_the_trace(learnable_dataset, tmp_path):
    from deeptrack_cli.train.session import train_model
    from tests.test_train import tiny_train

    train_model(tiny_train(learnable_dataset, tmp_path / "run", epochs=1))
    last = tmp_path / "run" / "weights" / "last.pt"
    release = write_release(last, tmp_path / "release.pt")
    full, slim = load_checkpoint(last), load_checkpoint(release)
    assert "optimizer" in full and "optimizer" not in slim and "scheduler" not in slim
    for key in ("train_config", "dataset_fingerprint", "collect_config", "history"):  # the history holds NaN
        assert json.dumps(slim[key], sort_keys=True) == json.dumps(full[key], sort_keys=True), key
    assert torch.equal(slim["classes"], full["classes"])
    x = torch.zeros(1, 3, 48, 48, dtype=torch.uint8)
    with torch.no_grad():
        torch.testing.assert_close(model_from_checkpoint(slim)(x, x)[CLASS_LOGITS],
                                   model_from_checkpoint(full)(x, x)[CLASS_LOGITS])


FOLLOWER = SHIPPED.parent / "follower.pt"


def test_the_shipped_follower_loads_safely_and_follows(tmp_path):
    from deeptrack_cli import Follower
    from deeptrack_cli.model.network import POSE, VELOCITY, VISIBLE_LOGIT

    payload = load_checkpoint(FOLLOWER)
    assert payload["kind"] == "follower" and "optimizer" not in payload and payload["dataset_fingerprint"]
    model = model_from_checkpoint(payload)
    assert {POSE, VELOCITY, VISIBLE_LOGIT} <= set(model.config.heads)
    follower = Follower.load(FOLLOWER)
    frames = [np.zeros((120, 160, 3), np.uint8)] * 7
    assert [follower.act(f, 0.1 * k) for k, f in enumerate(frames)][0] == (0.0, 0.0)
    result = CliRunner().invoke(app, ["track", "--mode", "continuous", "--policy", "follower", "--model",
                                      str(FOLLOWER), "--episodes", "1", "--seconds", "3", "--workers", "1",
                                      "--out", str(tmp_path / "t")])
    assert result.exit_code == 0, result.output
