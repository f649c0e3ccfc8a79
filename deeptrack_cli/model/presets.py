"""Named network presets: 'paper' (the paper's 472x472 input) and 'cpu' (chosen by measurement)."""

from __future__ import annotations

from deeptrack_cli.errors import UserInputError
from deeptrack_cli.model.network import ModelConfig

PRESETS: dict[str, dict] = {
    # The paper: 3x472x472 inputs, each branch gives 27x27x64.
    "paper": {"input_size": 472, "branch_channels": (32, 64, 64), "merge_channels": 128, "fc_hidden": (512, 128)},
    # Same topology, smaller input and width: see README "Presets" for the measurements.
    "cpu": {"input_size": 128, "branch_channels": (32, 64, 64), "merge_channels": 128, "fc_hidden": (512, 128),
            "merge_batchnorm": True, "dropout": 0.0},
    # For tests and the quick reproduction: seconds per epoch on a laptop, not for accuracy.
    "tiny": {"input_size": 48, "branch_channels": (8, 16, 16), "merge_channels": 32, "fc_hidden": (64, 32),
             "merge_batchnorm": True, "dropout": 0.0},
}


def preset_config(name: str, num_classes: int) -> ModelConfig:
    if name not in PRESETS:
        raise UserInputError(f"unknown preset {name!r}; choose one of {', '.join(PRESETS)}")
    return ModelConfig(num_classes=num_classes, **PRESETS[name])
