"""The network's shapes: the paper preset's 27x27x64 branches, every preset's output."""

from __future__ import annotations

import pytest
import torch

from deeptrack_cli.errors import UserInputError
from deeptrack_cli.model.network import CLASS_LOGITS, DeepTrackNet, branch_output_size
from deeptrack_cli.presets import PRESETS, preset_config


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


@pytest.mark.parametrize("name", sorted(PRESETS))
def test_every_preset_gives_one_logit_per_class(name):
    config = preset_config(name, 5)
    model = DeepTrackNet(config).eval()
    x = torch.randint(0, 255, (2, 3, config.input_size, config.input_size), dtype=torch.uint8)
    own = torch.zeros((2, 2)) if config.own_velocity_input else None
    outputs = model(x, x, own)
    assert set(outputs) == set(model.output_names)
    assert set(outputs) == ({CLASS_LOGITS} if name in ("paper", "cpu", "quick", "tiny") else set(config.heads))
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
