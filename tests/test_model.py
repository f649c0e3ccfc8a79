"""The network's shapes: the paper preset's 27x27x64 branches, every preset's output."""

from __future__ import annotations

import pytest
import torch

from deeptrack_cli.errors import UserInputError
from deeptrack_cli.model.network import DeepTrackNet, branch_output_size
from deeptrack_cli.model.presets import PRESETS, preset_config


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
    assert model(x, x).shape == (1, 8)


@pytest.mark.parametrize("name", sorted(PRESETS))
def test_every_preset_gives_one_logit_per_class(name):
    config = preset_config(name, 5)
    model = DeepTrackNet(config).eval()
    x = torch.randint(0, 255, (2, 3, config.input_size, config.input_size), dtype=torch.uint8)
    out = model(x, x)
    assert out.shape == (2, 5) and torch.isfinite(out).all()


def test_branch_arithmetic():
    assert branch_output_size(472) == 27
    assert branch_output_size(128) == 8


def test_the_two_branches_do_not_share_weights():
    model = DeepTrackNet(preset_config("tiny", 8))
    assert model.branch1[0].weight.data_ptr() != model.branch2[0].weight.data_ptr()


def test_unknown_preset():
    with pytest.raises(UserInputError, match="unknown preset 'huge'"):
        preset_config("huge", 8)
