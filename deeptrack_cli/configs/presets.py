"""Named presets, one registry: each is a network shape and the training schedule that goes with it.

'paper' is the paper's network (3x472x472 inputs, 27x27x64 per branch) and schedule (SGD,
0.01 -> 0.0001 over 30000 iterations); 'cpu' was chosen by measurement on this project's
2-core machine (README, "Presets"); 'tiny' is for tests. The network package knows nothing
of presets: a checkpoint carries the shape it was built with.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any

from deeptrack_cli.configs.detector import DetectorConfig
from deeptrack_cli.configs.network import CLASS_LOGITS, FREE_RANGE, POSE, VELOCITY, VISIBLE_LOGIT, ModelConfig
from deeptrack_cli.errors import UserInputError

FOLLOWER_HEADS = (CLASS_LOGITS, VELOCITY, POSE, VISIBLE_LOGIT, FREE_RANGE)
# short names of the network's outputs, for --heads
HEAD_NAMES = {"class": CLASS_LOGITS, "velocity": VELOCITY, "pose": POSE, "visible": VISIBLE_LOGIT,
              "free_range": FREE_RANGE}


@dataclass(frozen=True)
class Preset:
    network: dict[str, Any]  # ModelConfig fields but num_classes
    schedule: dict[str, Any] = field(default_factory=dict)  # TrainConfig fields left unset take these
    detector: dict[str, Any] | None = None  # a robot detector's preset: DetectorConfig fields (no pair network)

    def model_config(self, num_classes: int) -> ModelConfig:
        if self.detector is not None:
            raise UserInputError("a detector preset trains the robot detector, not a pair network or a follower; "
                                 "give it one or more continuous recordings with robot labels")
        return ModelConfig(num_classes=num_classes, **self.network)


CPU_NETWORK = {"input_size": 128, "branch_channels": (32, 64, 64), "merge_channels": 128, "fc_hidden": (512, 128),
               "merge_batchnorm": True, "dropout": 0.0, "input_rows": (0.2, 0.9)}
CPU_SCHEDULE = {"optimizer": "adamw", "lr_start": 1e-3, "lr_end": 1e-5, "epochs": 14, "iterations": 0,
                "weight_decay": 0.01, "label_softness": 0.1}

PRESETS: dict[str, Preset] = {
    "paper": Preset(
        network={"input_size": 472, "branch_channels": (32, 64, 64), "merge_channels": 128, "fc_hidden": (512, 128),
                 "activation": "scaled_tanh"},
        schedule={"optimizer": "sgd", "lr_start": 0.01, "lr_end": 0.0001, "epochs": 1, "iterations": 30000,
                  "weight_decay": 5e-4, "label_softness": 0.0},
    ),
    "cpu": Preset(network=CPU_NETWORK, schedule=CPU_SCHEDULE),
    # The 'cpu' network looking closer (docs/training.md, "Looking closer"): a window of half the
    # frame's height, at least 4x the target's, around the target in I1, with its frame coordinates,
    # and the rate along a cosine; the five folds read 0.936 (the 'cpu' preset 0.929), evener.
    "cpu-window": Preset(network={**CPU_NETWORK, "window": 0.5, "window_fit": 4.0, "window_coords": True},
                         schedule={**CPU_SCHEDULE, "lr_shape": "cosine"}),
    # For `deeptrack reproduce --quick`: sized by measurement so a 5-minute run on the slowest two cores
    # (AVX2 only) learns the task (docs/results.md, "The quick run"); 64 px inputs, a quarter to half the
    # cpu preset's widths.
    "quick": Preset(
        network={"input_size": 64, "branch_channels": (8, 16, 32), "merge_channels": 64, "fc_hidden": (256, 64),
                 "merge_batchnorm": True, "dropout": 0.0},
        schedule={"optimizer": "adamw", "lr_start": 3e-3, "lr_end": 3e-5, "epochs": 18, "iterations": 0,
                  "weight_decay": 0.01, "label_softness": 0.1},
    ),
    # The learned follower (continuous data): the target's velocity (class and [v, w]), its pose
    # in the second frame and whether it is there, with the follower's own velocity as an input.
    "follower": Preset(
        network={"input_size": 64, "branch_channels": (16, 32, 32), "merge_channels": 64, "fc_hidden": (256, 64),
                 "merge_batchnorm": True, "dropout": 0.0, "heads": FOLLOWER_HEADS, "own_velocity_input": True},
        schedule={"optimizer": "adamw", "lr_start": 2e-3, "lr_end": 2e-5, "epochs": 16, "iterations": 0,
                  "weight_decay": 0.01, "label_softness": 0.1},
    ),
    "follower-tiny": Preset(
        network={"input_size": 48, "branch_channels": (8, 16, 16), "merge_channels": 32, "fc_hidden": (64, 32),
                 "merge_batchnorm": True, "dropout": 0.0, "heads": FOLLOWER_HEADS, "own_velocity_input": True},
        schedule={"optimizer": "adamw", "lr_start": 3e-3, "lr_end": 3e-4, "epochs": 6, "iterations": 0,
                  "weight_decay": 0.0, "label_softness": 0.1},
    ),
    # The robot detector (configs/detector.py) on continuous recordings' robot labels, sized by
    # measurement to answer a 160x120 frame within 5 ms on one core (docs/training.md, "The detector").
    "detector": Preset(network={}, detector={"channels": (16, 32, 48, 64), "head_channels": 32},
                       schedule={"optimizer": "adamw", "lr_start": 2e-3, "lr_end": 2e-5, "lr_shape": "cosine",
                                 "epochs": 10, "iterations": 0, "weight_decay": 1e-4, "label_softness": 0.0}),
    # The same detector on two adjacent frames (the paper's two streams), with a head of each robot's own
    # velocity: measured against the tracker's own estimate from positions (docs/training.md, "The detector").
    "detector-motion": Preset(network={}, detector={"frames": 2, "channels": (16, 32, 48, 64), "head_channels": 32},
                              schedule={"optimizer": "adamw", "lr_start": 2e-3, "lr_end": 2e-5, "lr_shape": "cosine",
                                        "epochs": 10, "iterations": 0, "weight_decay": 1e-4,
                                        "label_softness": 0.0}),
    "detector-tiny": Preset(network={}, detector={"channels": (8, 8, 16, 16), "head_channels": 8},
                            schedule={"optimizer": "adamw", "lr_start": 3e-3, "lr_end": 3e-4, "epochs": 2,
                                      "iterations": 0, "weight_decay": 0.0, "label_softness": 0.0}),
    "tiny": Preset(
        network={"input_size": 48, "branch_channels": (8, 16, 16), "merge_channels": 32, "fc_hidden": (64, 32),
                 "merge_batchnorm": True, "dropout": 0.0},
        schedule={"optimizer": "sgd", "lr_start": 0.05, "lr_end": 0.005, "epochs": 20, "iterations": 0,
                  "weight_decay": 5e-4, "label_softness": 0.0},
    ),
}


def is_detector_preset(name: str | None) -> bool:
    return name is not None and name in PRESETS and PRESETS[name].detector is not None


def detector_config(name: str) -> DetectorConfig:
    """The detector preset ``name`` builds, at the default frame size (training puts the recordings' in)."""
    preset = get_preset(name)
    if preset.detector is None:
        raise UserInputError(f"preset {name!r} is not a detector's; use one of "
                             f"{', '.join(n for n in PRESETS if is_detector_preset(n))}")
    return DetectorConfig(**preset.detector)


def get_preset(name: str) -> Preset:
    if name not in PRESETS:
        raise UserInputError(f"unknown preset {name!r}; choose one of {', '.join(PRESETS)}")
    return PRESETS[name]


def preset_config(name: str, num_classes: int, heads: tuple[str, ...] = ()) -> ModelConfig:
    """The network of preset ``name`` for ``num_classes`` velocity classes; ``heads`` (short
    names of HEAD_NAMES) replaces the preset's outputs."""
    config = get_preset(name).model_config(num_classes)
    if heads:
        config = dataclasses.replace(config, heads=tuple(HEAD_NAMES[name] for name in heads))
    return config
