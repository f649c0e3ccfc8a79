"""The target-centred window: one square for both frames, placed from I1, counted where it falls back,
carried by the checkpoint and applied by every consumer."""

from __future__ import annotations

import json

import h5py
import numpy as np
import pytest
import torch
from typer.testing import CliRunner

from deeptrack_cli.cli.main import app
from deeptrack_cli.configs.network import WindowSpec
from deeptrack_cli.configs.train import TrainConfig
from deeptrack_cli.errors import UserInputError
from deeptrack_cli.formats import STOP_AND_GO
from deeptrack_cli.model.checkpoint import load_checkpoint, model_from_checkpoint
from deeptrack_cli.model.inference import PairPredictor, predict
from deeptrack_cli.model.network import DeepTrackNet, ModelConfig
from deeptrack_cli.model.runtime import pick_runtime
from deeptrack_cli.model.window import cut_pair, mirror_views, network_pair, place_window, resize_square
from deeptrack_cli.train.pairs import load_pairs
from deeptrack_cli.train.task import Batch, mirror_batch
from tests.test_collect_cli import assert_one_line_error

HEIGHT, WIDTH = 120, 160
FAST = ["--preset", "tiny", "--batch-size", "8", "--threads", "1", "--epochs", "1"]


def frame_with_robot(x: int, y: int, w: int = 14, h: int = 18) -> np.ndarray:
    """A light room with one dark grey robot-like blob whose box is (x, y, w, h); its bottom below the horizon."""
    image = np.full((HEIGHT, WIDTH, 3), 200, np.uint8)
    image[y:y + h, x:x + w] = 40
    return image


def test_the_window_follows_the_target_in_the_first_frame():
    left = place_window(frame_with_robot(40, 50), 0.5)
    right = place_window(frame_with_robot(120, 50), 0.5)
    assert left.side == right.side == 60
    assert (left.left + left.side / 2, left.top + left.side / 2) == (47, 59)  # centred on the box (40+7, 50+9)
    assert right.left + right.side / 2 == 127
    edge = place_window(frame_with_robot(150, 90, w=8, h=12), 0.5)  # near the corner: moved inside the frame
    assert (edge.left, edge.top) == (WIDTH - 60, HEIGHT - 60)
    # sized from the target: at least fit x its height, never more than the frame's height
    assert place_window(frame_with_robot(40, 50), 0.5, fit=4).side == 72  # 4 x 18 px
    assert place_window(frame_with_robot(40, 55, h=10, w=8), 0.5, fit=4).side == 60  # the fixed side is more
    assert place_window(frame_with_robot(40, 40, h=40, w=30), 0.5, fit=4).side == HEIGHT


def test_both_frames_are_cut_with_the_window_of_the_first():
    image1, image2 = frame_with_robot(30, 50), frame_with_robot(100, 55)  # the target moved between them
    view1, view2, placed = cut_pair(image1, image2, 32, spec=WindowSpec(0.5))
    window = place_window(image1, 0.5)
    assert placed
    np.testing.assert_array_equal(view1, resize_square(window.cut(image1), 32))
    np.testing.assert_array_equal(view2, resize_square(window.cut(image2), 32))
    assert view2.min() == 200  # the target left I1's window in I2: the same square shows it gone


def test_a_pair_without_a_target_falls_back_to_the_band_and_says_so():
    empty = np.full((HEIGHT, WIDTH, 3), 200, np.uint8)
    view1, view2, placed = cut_pair(empty, empty, 32, (0.2, 0.9), WindowSpec(0.5))
    assert not placed
    np.testing.assert_array_equal(view1, resize_square(empty, 32, (0.2, 0.9)))
    floating = frame_with_robot(40, 10, h=20)  # a dark blob above the horizon is not a robot on the floor
    assert place_window(floating, 0.5) is None


def test_context_stacks_the_whole_band_beside_the_window():
    image = frame_with_robot(30, 50)
    view1, _, _ = cut_pair(image, image, 32, spec=WindowSpec(0.5, context=True))
    assert view1.shape == (32, 32, 6)
    np.testing.assert_array_equal(view1[..., 3:], resize_square(image, 32))
    model = DeepTrackNet(ModelConfig(input_size=48, num_classes=3, branch_channels=(4, 4, 4), merge_channels=4,
                                     fc_hidden=(8, 8), window=0.5, window_context=True))
    images = torch.zeros((2, 6, 48, 48), dtype=torch.uint8)
    assert model(images, images)["class_logits"].shape == (2, 3)


def test_coords_say_where_in_the_frame_each_window_pixel_lies():
    image1, image2 = frame_with_robot(100, 50), frame_with_robot(104, 50)
    view1, view2, placed = cut_pair(image1, image2, 30, spec=WindowSpec(0.5, coords=True))
    window = place_window(image1, 0.5)  # 60 px square around the box centre (107, 59)
    assert placed and view1.shape == (30, 30, 5)
    np.testing.assert_array_equal(view1[..., :3], resize_square(window.cut(image1), 30))
    np.testing.assert_array_equal(view1[..., 3:], view2[..., 3:])  # one window, one set of coordinates
    # pixel (row 0, column 0) of the 30 px view is the centre of the window's first 2 x 2 px block
    assert view1[0, 0, 3] == round((window.left + 1) / WIDTH * 255)
    assert view1[0, 0, 4] == round((window.top + 1) / HEIGHT * 255)
    assert view1[0, -1, 3] == round((window.left + window.side - 1) / WIDTH * 255)
    assert np.all(np.diff(view1[0, :, 3].astype(int)) >= 0) and np.all(view1[:, 0, 3] == view1[0, 0, 3])
    # a wider window spans more of the frame: the network is told the window's size too
    wide, _, _ = cut_pair(image1, image2, 30, spec=WindowSpec(1.0, coords=True))
    assert int(wide[0, -1, 3]) - int(wide[0, 0, 3]) > int(view1[0, -1, 3]) - int(view1[0, 0, 3])
    # no target found: the band's coordinates, the whole width
    empty = np.full((HEIGHT, WIDTH, 3), 200, np.uint8)
    band, _, found = cut_pair(empty, empty, 30, (0.25, 0.75), WindowSpec(0.5, context=True, coords=True))
    assert not found and band.shape == (30, 30, 8)
    assert band[0, 0, 3] <= 5 and band[0, -1, 3] >= 250
    assert band[0, 0, 4] == round((0.25 * HEIGHT + 1) / HEIGHT * 255)
    np.testing.assert_array_equal(band[..., 5:], band[..., :3])


def test_the_mirror_of_a_cut_pair_is_the_cut_of_the_mirrored_pair():
    image1, image2 = frame_with_robot(100, 50), frame_with_robot(96, 52)
    view1, view2, _ = cut_pair(image1, image2, 30, spec=WindowSpec(0.5, coords=True))
    mirrored1, mirrored2, _ = cut_pair(image1[:, ::-1], image2[:, ::-1], 30, spec=WindowSpec(0.5, coords=True))
    flipped = mirror_views(np.stack([view1, view2]), coords=True)
    np.testing.assert_array_equal(flipped[0, ..., :3], mirrored1[..., :3])
    np.testing.assert_array_equal(flipped[1, ..., :3], mirrored2[..., :3])
    assert np.abs(flipped[0, ..., 3:].astype(int) - mirrored1[..., 3:].astype(int)).max() <= 1  # uint8 rounding
    # training's mirror does the same to the coordinates
    batch = Batch(view1[None], view2[None], np.zeros(1, np.int64), np.array([[0.1, 0.2]], np.float32))
    trained = mirror_batch(batch, np.array([True]), [], coords=True)
    np.testing.assert_array_equal(trained.image1[0], flipped[0])
    assert trained.velocity[0, 1] == pytest.approx(-0.2)
    model = DeepTrackNet(ModelConfig(input_size=48, num_classes=3, branch_channels=(4, 4, 4), merge_channels=4,
                                     fc_hidden=(8, 8), window=0.5, window_coords=True))
    assert model.config.channels == 5
    images = torch.zeros((2, 5, 48, 48), dtype=torch.uint8)
    assert model(images, images)["class_logits"].shape == (2, 3)


def test_a_window_per_frame_follows_the_target_in_each_frame():
    image1, image2 = frame_with_robot(20, 50), frame_with_robot(120, 56)  # the target moved far between them
    spec = WindowSpec(0.25, coords=True, per_frame=True)
    view1, view2, placed = cut_pair(image1, image2, 30, spec=spec)
    first, second = place_window(image1, 0.25), place_window(image2, 0.25)
    assert placed and first.left != second.left
    np.testing.assert_array_equal(view1[..., :3], resize_square(first.cut(image1), 30))
    np.testing.assert_array_equal(view2[..., :3], resize_square(second.cut(image2), 30))
    assert view2[..., :3].min() == 40  # I2's own window holds the target that left I1's
    assert view1[0, 0, 3] == round((first.left + 0.5) / WIDTH * 255)
    assert view2[0, 0, 3] == round((second.left + 0.5) / WIDTH * 255)  # each frame's own coordinates
    # a frame without a target is the band with the band's coordinates, and the pair counts as a fallback
    empty = np.full((HEIGHT, WIDTH, 3), 200, np.uint8)
    kept, band, found = cut_pair(image1, empty, 30, spec=spec)
    assert not found
    np.testing.assert_array_equal(kept, view1)
    np.testing.assert_array_equal(band[..., :3], resize_square(empty, 30))
    assert band[0, 0, 3] <= 5 and band[0, -1, 3] >= 250
    # the mirror of the cut pair is the cut of the mirrored pair, frame by frame
    mirrored1, mirrored2, _ = cut_pair(image1[:, ::-1], image2[:, ::-1], 30, spec=spec)
    flipped = mirror_views(np.stack([view1, view2]), coords=True)
    for got, want in ((flipped[0], mirrored1), (flipped[1], mirrored2)):
        np.testing.assert_array_equal(got[..., :3], want[..., :3])
        assert np.abs(got[..., 3:].astype(int) - want[..., 3:].astype(int)).max() <= 1
    with pytest.raises(ValueError, match="window_per_frame needs window_coords"):
        DeepTrackNet(ModelConfig(input_size=48, num_classes=3, window=0.5, window_per_frame=True))


def test_decoding_counts_the_fallbacks(tiny_dataset):
    with h5py.File(tiny_dataset, "r") as handle:
        names = sorted(handle["positions"])
        pairs = load_pairs(handle, names, 32, window=WindowSpec(0.5))
        whole = load_pairs(handle, names, 32)
        first = handle["positions"][names[0]]
        expected = cut_pair(first["image1"][0], first["image2"][0], 32, spec=WindowSpec(0.5))
    assert pairs.placed is not None and whole.placed is None and whole.fallbacks == 0
    assert pairs.fallbacks == int((~pairs.placed).sum()) and pairs.placed.sum() > 0
    np.testing.assert_array_equal(pairs.image1[0], expected[0])
    assert pairs.view == (32, (0.0, 1.0), WindowSpec(0.5))


@pytest.mark.parametrize("per_frame", [False, True])
def test_a_checkpoint_carries_its_window_and_every_consumer_applies_it(tiny_dataset, tmp_path, per_frame):
    out = tmp_path / "run"
    with h5py.File(tiny_dataset, "r") as handle:
        held_out = sorted(handle["positions"])[-1]
        frame1, frame2 = handle["positions"][held_out]["image1"][0], handle["positions"][held_out]["image2"][0]
    result = CliRunner().invoke(app, ["train", "--data", str(tiny_dataset), *FAST, "--window", "0.5",
                                      "--window-coords", *(["--window-per-frame"] if per_frame else []),
                                      "--val-positions", held_out, "--out", str(out)])
    assert result.exit_code == 0, result.output
    checkpoint = load_checkpoint(out / "weights" / "best.pt")
    model = model_from_checkpoint(checkpoint)
    assert model.config.window == 0.5 and not model.config.window_context and model.config.window_coords
    assert model.config.window_per_frame == per_frame
    window = json.loads((out / "config.json").read_text())["window"]
    assert window["fraction"] == 0.5 and window["coords"] and 0 <= window["fallback_pairs"] <= window["pairs"]
    assert window["per_frame"] == per_frame
    # the closed loop's predictor cuts the pair as training did
    predictor = PairPredictor(model, pick_runtime("fp32", 1))
    image1, image2, _ = network_pair(frame1, frame2, model.config)
    expected = predict(predictor.model, image1[None], image2[None], predictor.runtime)
    answered = predictor(frame1, frame2)
    np.testing.assert_allclose(answered["class_logits"], expected["class_logits"][0], rtol=1e-5, atol=1e-5)
    with pytest.raises(ValueError, match="prepare_pair"):
        predictor.prepare(frame1)  # one frame alone cannot be windowed
    # evaluate decodes the held-out pairs with the checkpoint's window
    evaluated = CliRunner().invoke(app, ["evaluate", "--model", str(out / "weights" / "best.pt"),
                                         "--data", str(tiny_dataset), "--positions", held_out,
                                         "--json", str(tmp_path / "eval.json")])
    assert evaluated.exit_code == 0, evaluated.output


def test_bad_window_options_are_one_line(tiny_dataset, tiny_episodes, tmp_path):
    out = tmp_path / "run"
    too_wide = CliRunner().invoke(app, ["train", "--data", str(tiny_dataset), *FAST, "--window", "1.5",
                                        "--out", str(out)])
    assert_one_line_error(too_wide, "--window 1.5", "0 (no window) to 1")
    alone = CliRunner().invoke(app, ["train", "--data", str(tiny_dataset), *FAST, "--window-context",
                                     "--out", str(out)])
    assert_one_line_error(alone, "--window-context needs a window")
    coords = CliRunner().invoke(app, ["train", "--data", str(tiny_dataset), *FAST, "--window-coords",
                                      "--out", str(out)])
    assert_one_line_error(coords, "--window-coords needs a window")
    fit = CliRunner().invoke(app, ["train", "--data", str(tiny_dataset), *FAST, "--window-fit", "3",
                                   "--out", str(out)])
    assert_one_line_error(fit, "--window-fit needs a window")
    per_frame = CliRunner().invoke(app, ["train", "--data", str(tiny_dataset), *FAST, "--window-per-frame",
                                         "--out", str(out)])
    assert_one_line_error(per_frame, "--window-per-frame needs a window")
    blind = CliRunner().invoke(app, ["train", "--data", str(tiny_dataset), *FAST, "--window", "0.5",
                                     "--window-per-frame", "--out", str(out)])
    assert_one_line_error(blind, "--window-per-frame needs --window-coords")
    negative = CliRunner().invoke(app, ["train", "--data", str(tiny_dataset), *FAST, "--window", "0.5",
                                        "--window-fit", "-1", "--out", str(out)])
    assert_one_line_error(negative, "--window-fit -1", "0..20")
    hinted = CliRunner().invoke(app, ["train", "--data", str(tiny_episodes), "--preset", "follower-tiny",
                                      "--window", "0.5", "--window-coords", "--target-hint", "--out", str(out)])
    assert_one_line_error(hinted, "--target-hint and --window 0.5", "leave one out")
    assert not out.exists()
    with pytest.raises(UserInputError, match="needs a window"):
        TrainConfig(data=str(tiny_dataset), window_context=True).network_config(4, STOP_AND_GO)


def test_a_follower_trains_on_windowed_pairs_and_the_follower_applies_its_window(tiny_episodes, tmp_path):
    from deeptrack_cli.follower import Follower
    from deeptrack_cli.train.pairs import load_episode_pairs

    spec, gap = WindowSpec(0.5, coords=True), 2
    with h5py.File(tiny_episodes, "r") as handle:
        names = sorted(handle["episodes"])
        classes = np.asarray(handle.attrs["classes"])
        pairs = load_episode_pairs(handle, names, 32, gap, classes, window=spec)
        whole = load_episode_pairs(handle, names, 32, gap, classes)
        raw = handle["episodes"][names[0]]["frames"][()]
    # the same pairs, with the same truth; each pair's two images cut with the window of its first frame
    assert len(pairs) == len(whole) and np.array_equal(pairs.pose, whole.pose)
    assert pairs.view == (32, (0.0, 1.0), spec) and whole.placed is None and whole.fallbacks == 0
    assert pairs.placed.sum() > 0 and pairs.fallbacks == int((~pairs.placed).sum())
    for k in (0, 5):
        expected1, expected2, placed = cut_pair(raw[k], raw[k + gap], 32, spec=spec)
        batch = pairs.batch(np.array([k]))
        np.testing.assert_array_equal(batch.image1[0], expected1)
        np.testing.assert_array_equal(batch.image2[0], expected2)
        assert pairs.placed[k] == placed
    assert pairs.where(pairs.episode == names[1]).fallbacks == int((~pairs.placed[pairs.episode == names[1]]).sum())

    out = tmp_path / "run"
    result = CliRunner().invoke(app, ["train", "--data", str(tiny_episodes), "--preset", "follower-tiny",
                                      "--batch-size", "8", "--threads", "1", "--epochs", "1", "--window", "0.5",
                                      "--window-coords", "--val-positions", names[-1], "--out", str(out)])
    assert result.exit_code == 0, result.output
    window = json.loads((out / "config.json").read_text())["window"]
    assert window["fraction"] == 0.5 and window["coords"] and 0 <= window["fallback_pairs"] <= window["pairs"]
    model = model_from_checkpoint(load_checkpoint(out / "weights" / "best.pt"))
    assert model.config.window == 0.5 and model.config.window_coords and model.config.own_velocity_input
    # the closed loop's follower cuts the frames as training did: its first reading is the network's
    # answer to the pair cut by the window of the first frame
    follower = Follower.load(out / "weights" / "best.pt", standoff=1.5)
    follower.act(raw[0], 0.0, (0.0, 0.0))
    follower.act(raw[1], 0.5, (0.0, 0.0))
    image1, image2, _ = network_pair(raw[0], raw[1], model.config)
    predictor = follower.perceiver.predictor
    expected = predict(predictor.model, image1[None], image2[None], predictor.runtime,
                       own_velocity=np.zeros((1, 2), np.float32))
    reading = follower.perceiver.reading
    assert reading is not None
    assert reading.distance == pytest.approx(float(expected["pose"][0, 0]), rel=1e-4)


def test_the_cpu_window_preset_looks_closer_with_the_measured_recipe(tiny_dataset):
    config = TrainConfig(data=str(tiny_dataset), preset="cpu-window")
    network = config.network_config(8, STOP_AND_GO)
    window = (network.window, network.window_fit, network.window_coords, network.window_context)
    assert window == (0.5, 4.0, True, False)
    assert network.input_size == 128 and network.channels == 5
    resolved = config.resolved()
    assert resolved.lr_shape == "cosine" and resolved.epochs == 14 and resolved.optimizer == "adamw"
    # its options still override it
    assert TrainConfig(data=str(tiny_dataset), preset="cpu-window", window=0.0, window_fit=0.0,
                       window_coords=False).network_config(8, STOP_AND_GO).window == 0.0
