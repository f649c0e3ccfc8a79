"""The target hint: the follower network told where the target is expected (train --target-hint)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
import torch
from typer.testing import CliRunner

from deeptrack_cli.cli.main import app
from deeptrack_cli.configs.presets import preset_config
from deeptrack_cli.model.checkpoint import load_checkpoint, model_from_checkpoint
from deeptrack_cli.model.network import POSE, POSE_SCALE, DeepTrackNet, hint_band
from deeptrack_cli.perception.record import NETWORK, Perception, Sighting
from deeptrack_cli.train.hints import KNOWN_SHARE, simulated_hints, validation_hints
from deeptrack_cli.train.task import Batch, mirror_batch
from tests.test_collect_cli import assert_one_line_error

runner = CliRunner()


def hinted_config(preset: str = "follower-tiny"):
    return dataclasses.replace(preset_config(preset, 8), target_hint=True)


def test_the_band_stands_on_the_bearings_column_and_is_empty_when_nothing_is_expected():
    hints = torch.tensor([[2.0, 0.0, 1.0], [2.0, math.radians(20), 1.0], [2.0, math.radians(-20), 1.0],
                          [2.0, 0.3, 0.0]])
    band = hint_band(hints, 5, 100, 60.0)
    assert band.shape == (4, 1, 5, 100)
    peaks = band[:, 0, 0].argmax(dim=1).tolist()
    # a pinhole camera of 60 degrees: column 50 - 50 tan(b) / tan(30)
    for peak, bearing in zip(peaks[:3], (0.0, 20.0, -20.0), strict=True):
        assert abs(peak + 0.5 - (50 - 50 * math.tan(math.radians(bearing)) / math.tan(math.radians(30)))) <= 1
    assert peaks[1] < 50 < peaks[2]  # positive bearings lie left, as the detector's do
    assert torch.all(band[3] == -1.0)
    assert torch.all(band[:, :, 0] == band[:, :, 4])  # the same on every row


def test_a_hinted_network_needs_the_hint_and_refuses_a_window():
    model = DeepTrackNet(hinted_config()).eval()
    images = torch.zeros((2, 3, 48, 48), dtype=torch.uint8)
    with pytest.raises(ValueError, match="target hint"):
        model(images, images, torch.zeros((2, 2)))
    assert model(images, images, torch.zeros((2, 2)), torch.zeros((2, 3)))[POSE].shape == (2, 3)
    with pytest.raises(ValueError, match="no window"):
        DeepTrackNet(dataclasses.replace(hinted_config("cpu"), window=0.5))


def test_simulated_hints_are_known_mostly_blurred_and_seeded():
    rng = np.random.default_rng(0)
    pose = np.column_stack([rng.uniform(1, 4, 20000), rng.uniform(-0.5, 0.5, 20000), np.zeros(20000)])
    hints = simulated_hints(pose, np.random.default_rng(1))
    known = hints[:, 2] == 1
    assert abs(known.mean() - KNOWN_SHARE) < 0.02
    assert np.all(hints[~known] == 0)
    bearing_error = np.degrees(np.abs(hints[known, 1] - pose[known, 1]))
    assert 1.0 < np.median(bearing_error) < 4.0  # about the network's own reading or wider, not wild
    ratio = hints[known, 0] / pose[known, 0]
    assert 0.75 < np.median(ratio) < 1.3 and ratio.min() > 0
    np.testing.assert_array_equal(hints, simulated_hints(pose, np.random.default_rng(1)))
    np.testing.assert_array_equal(validation_hints(pose), validation_hints(pose))


def test_the_mirror_flips_the_expected_bearing():
    images = np.zeros((2, 4, 4, 3), np.uint8)
    batch = Batch(images, images, np.zeros(2, np.int64), np.zeros((2, 2), np.float32),
                  pose=np.array([[2.0, 0.2, 0.1]] * 2, np.float32), hint=np.array([[2.1, 0.25, 1.0]] * 2, np.float32))
    mirrored = mirror_batch(batch, np.array([True, False]), [])
    np.testing.assert_allclose(mirrored.hint, [[2.1, -0.25, 1.0], [2.1, 0.25, 1.0]])
    assert batch.hint[0, 1] == pytest.approx(0.25)  # the batch itself is left as it was


@pytest.fixture(scope="module")
def hinted_follower(tiny_follower, tiny_episodes, tmp_path_factory):
    """A hinted follower-tiny started from ``tiny_follower`` and trained 2 epochs (episode 2 held out)."""
    out = tmp_path_factory.mktemp("hinted") / "run"
    result = runner.invoke(app, ["train", "--data", str(tiny_episodes), "--out", str(out), "--preset", "follower-tiny",
                                 "--epochs", "2", "--batch-size", "8", "--val-positions", "2", "--target-hint",
                                 "--init", str(tiny_follower)])
    assert result.exit_code == 0, result.output
    return out / "weights" / "last.pt"


def test_a_hinted_start_from_an_unhinted_checkpoint_answers_as_it_did(tiny_follower):
    from deeptrack_cli.train.trainer import with_hint_weights

    plain = model_from_checkpoint(load_checkpoint(tiny_follower)).eval()
    hinted = DeepTrackNet(dataclasses.replace(plain.config, target_hint=True)).eval()
    hinted.load_state_dict(with_hint_weights(plain.state_dict(), hinted))
    rng = np.random.default_rng(0)
    a, b = (torch.from_numpy(rng.integers(0, 255, (3, 3, 48, 48), dtype=np.uint8)) for _ in range(2))
    own = torch.from_numpy(rng.normal(0, 0.2, (3, 2)).astype(np.float32))
    hint = torch.tensor([[1.5, 0.2, 1.0], [3.0, -0.4, 1.0], [0.0, 0.0, 0.0]])
    with torch.no_grad():
        before, after = plain(a, b, own), hinted(a, b, own, hint)
    for name, value in before.items():
        torch.testing.assert_close(after[name], value)


def test_training_with_the_hint_makes_a_checkpoint_the_follower_feeds_its_prediction(hinted_follower, monkeypatch):
    from deeptrack_cli import Follower

    checkpoint = load_checkpoint(hinted_follower)
    assert checkpoint["model_config"]["target_hint"] is True
    assert checkpoint["model_config"]["hint_hfov_deg"] == checkpoint["collect_config"]["sim"]["camera"]["hfov_deg"]
    assert checkpoint["history"][-1]["train_loss"] < checkpoint["history"][0]["train_loss"] * 1.5
    follower = Follower.load(hinted_follower)
    given: list[np.ndarray] = []
    predictor = follower.perceiver.predictor
    answer = predictor.answer_prepared
    monkeypatch.setattr(predictor, "answer_prepared",
                        lambda a, b, own, hint=None: given.append(np.array(hint)) or answer(a, b, own, hint))
    rng = np.random.default_rng(0)
    follower.reset()
    for k in range(6):
        follower.act(rng.integers(0, 255, (48, 64, 3), dtype=np.uint8), 0.1 * k)
    assert given and np.all(given[0] == 0)  # no track yet: nothing expected
    # a track on a target standing 2 m ahead, 0.1 rad to the left: the next pair is told so
    follower.pipeline.tracker.reset()
    seen = Sighting.polar(2.0, 0.1, score=1.0, source=NETWORK)
    for _ in range(3):
        follower.pipeline.tracker.step(Perception(0.5, (seen,), None), (0.0, 0.0), 0.0)
    follower.act(rng.integers(0, 255, (48, 64, 3), dtype=np.uint8), 0.6)
    np.testing.assert_allclose(given[-1], [2.0, 0.1, 1.0], atol=1e-3)


def test_the_follower_without_association_expects_nothing(hinted_follower, monkeypatch):
    from deeptrack_cli import Follower

    follower = Follower.load(hinted_follower, associate=False)
    given: list[np.ndarray] = []
    predictor = follower.perceiver.predictor
    answer = predictor.answer_prepared
    monkeypatch.setattr(predictor, "answer_prepared",
                        lambda a, b, own, hint=None: given.append(np.array(hint)) or answer(a, b, own, hint))
    rng = np.random.default_rng(1)
    for k in range(12):
        follower.act(rng.integers(0, 255, (48, 64, 3), dtype=np.uint8), 0.1 * k)
    assert given and all(np.all(hint == 0) for hint in given)


EPOCHS = 20


def test_the_hint_tells_the_network_which_of_two_look_alikes_to_read():
    """Two identical squares in each frame; the pose to read is the one the hint points to. A hinted
    network learns it; the same network without the hint can only answer between the two."""
    rng = np.random.default_rng(0)
    count, size = 128, 48
    half = math.tan(math.radians(30))
    images = np.full((count, size, size, 3), 200, np.uint8)
    bearings = np.zeros((count, 2))
    for i in range(count):
        columns = rng.choice(np.arange(4, size - 8, 2), 2, replace=False)
        for column in columns:
            images[i, 20:30, column:column + 4] = 20
        bearings[i] = np.arctan((0.5 - (columns + 2) / size) * 2 * half)
    target = rng.integers(0, 2, count)
    pose = np.column_stack([np.full(count, 2.0), bearings[np.arange(count), target], np.zeros(count)])
    hint = np.column_stack([pose[:, :2], np.ones(count)]).astype(np.float32)

    def trained_error(hinted: bool) -> float:
        torch.manual_seed(0)
        config = dataclasses.replace(preset_config("follower-tiny", 8), heads=(POSE,), target_hint=hinted)
        model = DeepTrackNet(config)
        optimizer = torch.optim.AdamW(model.parameters(), 3e-3)
        x = torch.from_numpy(images).permute(0, 3, 1, 2).contiguous()
        own = torch.zeros((count, 2))
        h = torch.from_numpy(hint) if hinted else None
        truth = torch.from_numpy((pose[:, 1] / POSE_SCALE[1]).astype(np.float32))
        for _ in range(EPOCHS):
            for start in range(0, count, 32):
                sl = slice(start, start + 32)
                out = model(x[sl], x[sl], own[sl], None if h is None else h[sl])[POSE][:, 1]
                loss = torch.nn.functional.smooth_l1_loss(out, truth[sl], beta=0.1)
                optimizer.zero_grad()
                loss.backward()
                optimizer.step()
        model.eval()
        with torch.no_grad():
            out = model(x, x, own, h)[POSE][:, 1].numpy() * POSE_SCALE[1]
        return float(np.degrees(np.abs(out - pose[:, 1])).mean())

    spread = float(np.degrees(np.abs(bearings[:, 0] - bearings[:, 1])).mean())
    with_hint, without = trained_error(True), trained_error(False)
    print(f"bearing error with the hint {with_hint:.2f} deg, without {without:.2f}, look-alikes {spread:.2f} apart")
    assert with_hint < 0.3 * spread, (with_hint, spread)
    assert with_hint < 0.5 * without, (with_hint, without)


def test_the_hint_on_a_pair_dataset_is_refused(tiny_dataset, tmp_path):
    result = runner.invoke(app, ["train", "--data", str(tiny_dataset), "--out", str(tmp_path / "run"),
                                 "--target-hint"])
    assert_one_line_error(result, "--target-hint takes a continuous dataset")
    assert not (tmp_path / "run").exists()


def test_onnx_export_of_a_hinted_follower_takes_the_hint(hinted_follower, tmp_path):
    ort = pytest.importorskip("onnxruntime")
    from deeptrack_cli.model.export import PhysicalUnits

    out = tmp_path / "hinted.onnx"
    result = runner.invoke(app, ["export", "--model", str(hinted_follower), "--out", str(out)])
    assert result.exit_code == 0, result.output
    session = ort.InferenceSession(str(out))
    assert [i.name for i in session.get_inputs()] == ["image1", "image2", "own_velocity", "hint"]
    rng = np.random.default_rng(0)
    a, b = (rng.integers(0, 255, (2, 3, 48, 48), dtype=np.uint8) for _ in range(2))
    own = rng.normal(0, 0.2, (2, 2)).astype(np.float32)
    hint = np.array([[1.5, 0.2, 1.0], [0.0, 0.0, 0.0]], np.float32)
    answers = session.run(None, {"image1": a, "image2": b, "own_velocity": own, "hint": hint})
    model = model_from_checkpoint(load_checkpoint(hinted_follower))
    with torch.no_grad():
        expected = PhysicalUnits(model)(*(torch.from_numpy(v) for v in (a, b, own, hint)))
    for got, want in zip(answers, expected, strict=True):
        np.testing.assert_allclose(got, want.numpy(), atol=1e-4)


def test_a_pair_is_crowded_when_another_robot_stands_in_view_beside_the_target():
    from deeptrack_cli.train.pairs import crowded_pairs

    pose = np.array([[2.0, 0.0, 0.0]] * 4)
    visible = np.array([True, True, True, False])
    others = np.array([
        [[2.2, 2.2 * math.tan(math.radians(6)), 0.0]],  # 6 degrees beside it: crowded
        [[2.2, 2.2 * math.tan(math.radians(15)), 0.0]],  # 15 degrees: not
        [[-2.0, 0.0, 0.0]],  # behind the follower: not in view
        [[2.2, 0.1, 0.0]],  # beside it, but the target itself is out of view
    ])
    assert crowded_pairs(pose, visible, others).tolist() == [True, False, False, False]
    assert crowded_pairs(pose, visible, np.zeros((4, 0, 3))).tolist() == [False] * 4


def test_crowded_repeats_take_the_crowded_pairs_more_often_and_nothing_else_changes():
    from deeptrack_cli.train.trainer import epoch_entries

    class Pairs:
        crowded = np.array([False, True, False, True])

        def __len__(self) -> int:
            return 4

    assert sorted(epoch_entries(Pairs(), 3).tolist()) == [0, 1, 1, 1, 2, 3, 3, 3]
    assert epoch_entries(Pairs(), 1).tolist() == [0, 1, 2, 3]  # every pair once, as before


def test_crowded_repeats_out_of_range_are_refused(tiny_episodes, tmp_path):
    result = runner.invoke(app, ["train", "--data", str(tiny_episodes), "--out", str(tmp_path / "bad"),
                                 "--preset", "follower-tiny", "--crowded-repeats", "0"])
    assert_one_line_error(result, "--crowded-repeats 0 is outside 1..100")
    assert not (tmp_path / "bad").exists()
