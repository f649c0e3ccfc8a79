"""The two-stream Deep-Track CNN (the paper's Figure 8 and section 2.2).

Stage one: one branch per image, conv 6x6 stride 2 -> conv 5x5 -> max-pool 3x3 -> conv 5x5
-> max-pool 3x3, each conv with batch norm and an activation (ReLU, or the paper's scaled
tanh). Stage two: the two branch outputs concatenated,
then conv 5x5 -> max-pool 3x3 -> conv 5x5 -> max-pool 3x3 -> conv 5x5, and three fully
connected layers (the paper's text says three, its caption four; this follows the text),
the last with one unit per velocity class. Softmax is left to the loss and the caller.

The network answers named outputs (a dict of tensors), so a new head is a new entry here
and a new task in training, and no caller indexes a bare tensor.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import torch
from torch import nn

CLASS_LOGITS = "class_logits"  # (N, K): one logit per velocity class
VELOCITY = "velocity"  # (N, 2): the target's [v, w], scaled by VELOCITY_SCALE
POSE = "pose"  # (N, 3): the target's [distance, bearing, heading] in the second frame, scaled by POSE_SCALE
VISIBLE_LOGIT = "visible_logit"  # (N,): the target is in the second frame
HEAD_SIZES = {VELOCITY: 2, POSE: 3, VISIBLE_LOGIT: 1}  # besides the class head, whose size is num_classes
# The regression heads answer in these units (m/s, rad/s; m, rad, rad), so every target is of order 1.
VELOCITY_SCALE = (0.25, 0.15)
POSE_SCALE = (1.0, 0.25, 0.5)

Outputs = dict[str, torch.Tensor]
FULL_ROWS = (0.0, 1.0)  # the whole frame


@dataclass(frozen=True)
class ModelConfig:
    """Everything that rebuilds the network; stored in every checkpoint as a plain dict."""

    input_size: int  # square input side in px (the paper: 472)
    num_classes: int  # rows of the dataset's class table
    branch_channels: tuple[int, int, int] = (32, 64, 64)  # the three convs of a branch
    merge_channels: int = 128  # the three convs of stage two
    fc_hidden: tuple[int, int] = (512, 128)  # the first two fully connected layers
    merge_batchnorm: bool = False  # the paper puts batch norm in stage one only
    dropout: float = 0.5  # before each hidden fully connected layer
    # The outputs: the paper's class head alone, or any of CLASS_LOGITS, VELOCITY, POSE, VISIBLE_LOGIT
    heads: tuple[str, ...] = (CLASS_LOGITS,)
    own_velocity_input: bool = False  # the follower's own [v, w] between the frames joins the first FC layer
    # of every convolution: 'relu', or 'scaled_tanh', the paper's 1.7159 tanh(2x/3) (its section 2.2)
    activation: str = "relu"
    # the band of frame rows the network sees, as fractions of the height from the top; the band
    # is resized to input_size x input_size (the paper: the whole frame)
    input_rows: tuple[float, float] = FULL_ROWS
    # a square window cut from both frames around the target in I1 (model/window.py), its side a
    # fraction of the frame's height, resized to input_size; 0: no window, the band of rows resized
    window: float = 0.0
    window_context: bool = False  # with a window: the whole band too, stacked as three more channels

    @property
    def channels(self) -> int:
        """Channels of each image the network takes: RGB, or RGB twice (the window and the whole band)."""
        return 6 if self.window and self.window_context else 3

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict) -> ModelConfig:
        from deeptrack_cli.configs.loader import config_from_dict

        return config_from_dict(cls, data, "model_config")


def pooled(size: int) -> int:
    """Side after a 3x3 max-pool with stride 3 and ceil mode."""
    return math.ceil((size - 3) / 3) + 1 if size >= 3 else 1


def branch_output_size(input_size: int) -> int:
    """472 -> 236 (conv 6x6/2, pad 2) -> 236 (conv 5x5) -> 79 (pool) -> 79 (conv) -> 27 (pool)."""
    return pooled(pooled((input_size + 4 - 6) // 2 + 1))


def merge_output_size(input_size: int) -> int:
    return pooled(pooled(branch_output_size(input_size)))


class ScaledTanh(nn.Module):
    """LeCun's scaled hyperbolic tangent, 1.7159 tanh(2x/3): about 1 at 1, and unit gain near 0."""

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return 1.7159 * torch.tanh(x * (2.0 / 3.0))


ACTIVATIONS = {"relu": lambda: nn.ReLU(inplace=True), "scaled_tanh": ScaledTanh}


def _conv(cin: int, cout: int, kernel: int, stride: int = 1, batchnorm: bool = True,
          activation: str = "relu") -> list[nn.Module]:
    layers: list[nn.Module] = [nn.Conv2d(cin, cout, kernel, stride=stride, padding=2, bias=not batchnorm)]
    if batchnorm:
        layers.append(nn.BatchNorm2d(cout))
    layers.append(ACTIVATIONS[activation]())
    return layers


def _pool() -> nn.MaxPool2d:
    return nn.MaxPool2d(3, stride=3, ceil_mode=True)


class Branch(nn.Sequential):
    """Stage one for one image."""

    def __init__(self, channels: tuple[int, int, int], activation: str = "relu", in_channels: int = 3):
        c1, c2, c3 = channels
        act = {"activation": activation}
        super().__init__(*_conv(in_channels, c1, 6, stride=2, **act), *_conv(c1, c2, 5, **act), _pool(),
                         *_conv(c2, c3, 5, **act), _pool())


class DeepTrackNet(nn.Module):
    """Two images in (uint8 or float in 0..255, NCHW; ``config.channels`` channels each), named
    outputs out (``CLASS_LOGITS``)."""

    def __init__(self, config: ModelConfig):
        super().__init__()
        self.config = config
        if branch_output_size(config.input_size) < 3:
            raise ValueError(f"input size {config.input_size} is too small for the network; use at least 24")
        top, bottom = config.input_rows
        if not 0.0 <= top < bottom <= 1.0:
            raise ValueError(f"input rows {config.input_rows} are not a band of the frame; use 0 <= top < bottom <= 1")
        if config.activation not in ACTIVATIONS:
            raise ValueError(f"unknown activation {config.activation!r}; use one of {', '.join(ACTIVATIONS)}")
        if not 0.0 <= config.window <= 1.0:
            raise ValueError(f"window {config.window} is not a fraction of the frame's height; use 0 (none) to 1")
        if config.window_context and not config.window:
            raise ValueError("window_context needs a window: set window to a fraction of the frame's height")
        self.branch1 = Branch(config.branch_channels, config.activation, config.channels)
        self.branch2 = Branch(config.branch_channels, config.activation, config.channels)
        cin, cm = 2 * config.branch_channels[2], config.merge_channels
        conv = {"batchnorm": config.merge_batchnorm, "activation": config.activation}
        self.merge = nn.Sequential(*_conv(cin, cm, 5, **conv), _pool(), *_conv(cm, cm, 5, **conv),
                                   _pool(), *_conv(cm, cm, 5, **conv))
        side = merge_output_size(config.input_size)
        h1, h2 = config.fc_hidden
        unknown = set(config.heads) - {CLASS_LOGITS, *HEAD_SIZES}
        if unknown or not config.heads:
            raise ValueError(f"unknown heads {sorted(unknown)}; use some of {[CLASS_LOGITS, *HEAD_SIZES]}")
        if self.paper_head:
            self.head = nn.Sequential(
                nn.Flatten(), nn.Dropout(config.dropout), nn.Linear(cm * side * side, h1), nn.ReLU(inplace=True),
                nn.Dropout(config.dropout), nn.Linear(h1, h2), nn.ReLU(inplace=True),
                nn.Linear(h2, config.num_classes),
            )
            return
        own = 2 if config.own_velocity_input else 0
        self.trunk = nn.Sequential(nn.Flatten(), nn.Dropout(config.dropout), nn.Linear(cm * side * side, h1),
                                   nn.ReLU(inplace=True))
        self.hidden = nn.Sequential(nn.Dropout(config.dropout), nn.Linear(h1 + own, h2), nn.ReLU(inplace=True))
        sizes = {CLASS_LOGITS: config.num_classes, **HEAD_SIZES}
        self.outputs = nn.ModuleDict({name: nn.Linear(h2, sizes[name]) for name in config.heads})

    @property
    def paper_head(self) -> bool:
        """The paper's three fully connected layers (the layout of every class-only checkpoint)."""
        return tuple(self.config.heads) == (CLASS_LOGITS,) and not self.config.own_velocity_input

    @staticmethod
    def normalize(images: torch.Tensor) -> torch.Tensor:
        return images.float().div(127.5).sub(1.0)

    def features(self, image1: torch.Tensor, image2: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """The two branch outputs (for a 472 input: N x 64 x 27 x 27 each)."""
        return self.branch1(self.normalize(image1)), self.branch2(self.normalize(image2))

    @property
    def output_names(self) -> tuple[str, ...]:
        return tuple(self.config.heads)

    def forward(self, image1: torch.Tensor, image2: torch.Tensor, own_velocity: torch.Tensor | None = None
                ) -> Outputs:
        """Named outputs; ``own_velocity`` (N, 2) [v, w] is required when the config takes it."""
        f1, f2 = self.features(image1, image2)
        merged = self.merge(torch.cat([f1, f2], dim=1))
        if self.paper_head:
            return {CLASS_LOGITS: self.head(merged)}
        features = self.trunk(merged)
        if self.config.own_velocity_input:
            if own_velocity is None:
                raise ValueError("this network takes the follower's own velocity: pass own_velocity (N, 2)")
            features = torch.cat([features, own_velocity.to(features.dtype)], dim=1)
        hidden = self.hidden(features)
        outputs = {name: layer(hidden) for name, layer in self.outputs.items()}
        if VISIBLE_LOGIT in outputs:
            outputs[VISIBLE_LOGIT] = outputs[VISIBLE_LOGIT][:, 0]
        return outputs
