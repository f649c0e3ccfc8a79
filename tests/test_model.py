"""The network's shapes: the paper preset's 27x27x64 branches, every preset's output."""

from __future__ import annotations

import pytest
import torch

from deeptrack_cli.configs.presets import PRESETS, preset_config
from deeptrack_cli.errors import UserInputError
from deeptrack_cli.model.network import CLASS_LOGITS, DeepTrackNet, branch_output_size


def test_paper_preset_shapes_layer_by_layer():
    model = DeepTrackNet(preset_config("paper", 8)).eval()
    x = torch.zeros(1, 3, 472, 472)
    sizes = []
    h = model.normalize(x)
    for layer in model.branch1:
        h = layer(h)
        if isinstance(layer, (torch.nn.Conv2d, torch.nn.MaxPool2d)):
            sizes.append(tuple(h.shape[1:]))
    assert sizes == [(32, 236, 236), (64, 236, 236), (64, 79, 79), (64, 79, 79), (64, 27, 27)]
    f1, f2 = model.features(x, x)
    assert f1.shape == f2.shape == (1, 64, 27, 27)
    assert model(x, x)[CLASS_LOGITS].shape == (1, 8)


@pytest.mark.parametrize("name", sorted(name for name in PRESETS if PRESETS[name].detector is None))
def test_every_preset_gives_one_logit_per_class(name):
    config = preset_config(name, 5)
    model = DeepTrackNet(config).eval()
    x = torch.randint(0, 255, (2, config.channels, config.input_size, config.input_size), dtype=torch.uint8)
    own = torch.zeros((2, 2)) if config.own_velocity_input else None
    outputs = model(x, x, own)
    assert set(outputs) == set(model.output_names)
    class_only = ("paper", "cpu", "cpu-window", "quick", "tiny")
    assert set(outputs) == ({CLASS_LOGITS} if name in class_only else set(config.heads))
    out = outputs[CLASS_LOGITS]
    assert out.shape == (2, 5) and torch.isfinite(out).all()


def test_branch_arithmetic():
    assert branch_output_size(472) == 27
    assert branch_output_size(128) == 8


def test_each_image_goes_through_its_own_branch():
    """Swapping I1 and I2 changes the answer: a network that mixed up or shared branches would not."""
    torch.manual_seed(0)
    model = DeepTrackNet(preset_config("tiny", 8)).eval()
    a = torch.randint(0, 255, (1, 3, 48, 48), dtype=torch.uint8)
    b = torch.randint(0, 255, (1, 3, 48, 48), dtype=torch.uint8)
    with torch.no_grad():
        f1, _ = model.features(a, b)
        g1, _ = model.features(b, a)
        swapped_f2, _ = model.features(b, b)
        assert not torch.allclose(f1, g1)
        assert not torch.allclose(model(a, b)[CLASS_LOGITS], model(b, a)[CLASS_LOGITS])
        torch.testing.assert_close(model.features(a, b)[1], model.branch2(model.normalize(b)))
        assert not torch.allclose(swapped_f2, model.branch2(model.normalize(b)))


def test_unknown_preset():
    with pytest.raises(UserInputError, match="unknown preset 'huge'"):
        preset_config("huge", 8)


def test_the_network_sees_its_band_of_rows_and_its_config_carries_it():
    """``input_rows`` crops the frame before the resize, in training's decode and in a robot's
    predictor alike; a stored config without the field loads as the whole frame."""
    import dataclasses
    import json

    import numpy as np

    from deeptrack_cli.model.inference import PairPredictor, resize_square
    from deeptrack_cli.model.network import FULL_ROWS, ModelConfig

    frame = np.zeros((40, 30, 3), np.uint8)
    frame[:10] = 255  # the top quarter white
    assert resize_square(frame, 16).mean() > 0  # the whole frame keeps the white band
    assert resize_square(frame, 16, (0.25, 1.0)).max() == 0  # the band below it has none
    assert resize_square(frame, 16, (0.0, 0.25)).min() == 255
    config = dataclasses.replace(preset_config("tiny", 8), input_rows=(0.25, 1.0))
    stored = json.loads(json.dumps(config.to_dict()))  # as a checkpoint or config.json keeps it
    assert ModelConfig.from_dict(stored) == config
    predictor = PairPredictor(DeepTrackNet(config))
    np.testing.assert_array_equal(predictor.prepare(frame), resize_square(frame, config.input_size, (0.25, 1.0)))
    del stored["input_rows"]
    assert ModelConfig.from_dict(stored).input_rows == FULL_ROWS
    with pytest.raises(ValueError, match="input rows"):
        DeepTrackNet(dataclasses.replace(config, input_rows=(0.6, 0.4)))


def test_the_model_digest_follows_the_answers_not_the_bookkeeping(tmp_path):
    """A tracking stage reruns when its model's digest changes: new weights change it, a new
    history, version or optimizer state saved beside the same weights does not."""
    from deeptrack_cli.model.checkpoint import model_digest, save_checkpoint

    torch.manual_seed(0)
    model = DeepTrackNet(preset_config("tiny", 8))
    classes = torch.rand(8, 2, dtype=torch.float64)
    save_checkpoint(tmp_path / "a.pt", model, classes=classes, history=[{"epoch": 1}])
    save_checkpoint(tmp_path / "b.pt", model, classes=classes, history=[{"epoch": 2}], package_version="9",
                    optimizer={"state": {}})
    assert model_digest(tmp_path / "a.pt") == model_digest(tmp_path / "b.pt")
    with torch.no_grad():
        next(model.parameters())[0] += 1e-3
    save_checkpoint(tmp_path / "c.pt", model, classes=classes, history=[{"epoch": 1}])
    assert model_digest(tmp_path / "c.pt") != model_digest(tmp_path / "a.pt")
    save_checkpoint(tmp_path / "d.pt", model, classes=classes + 0.01, history=[{"epoch": 1}])
    assert model_digest(tmp_path / "d.pt") != model_digest(tmp_path / "c.pt")


@pytest.mark.parametrize("name", sorted(name for name in PRESETS if PRESETS[name].detector is not None))
def test_every_detector_preset_builds_its_detector_and_no_pair_network(name):
    from deeptrack_cli.configs.presets import detector_config
    from deeptrack_cli.errors import UserInputError
    from deeptrack_cli.model.detector import RobotDetector

    config = detector_config(name)
    frames = torch.zeros((1, 3 * config.frames, config.height, config.width))
    assert set(RobotDetector(config).eval()(frames)) == set(config.outputs)
    with pytest.raises(UserInputError, match="detector preset"):
        preset_config(name, 5)
