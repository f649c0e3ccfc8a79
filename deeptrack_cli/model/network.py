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

import torch
from torch import nn

from deeptrack_cli.configs.network import (  # noqa: F401  (the network's names, where callers look for them)
    CLASS_LOGITS,
    FREE_RANGE,
    FREE_RANGE_BINS,
    FREE_RANGE_SCALE,
    FULL_ROWS,
    HEAD_SIZES,
    HINT_SIZE,
    HINT_SPREAD_DEG,
    POSE,
    POSE_SCALE,
    VELOCITY,
    VELOCITY_SCALE,
    VISIBLE_LOGIT,
    ModelConfig,
)

Outputs = dict[str, torch.Tensor]


def pooled(size: int) -> int:
    """Side after a 3x3 max-pool with stride 3 and ceil mode."""
    return math.ceil((size - 3) / 3) + 1 if size >= 3 else 1


def branch_output_size(input_size: int) -> int:
    """472 -> 236 (conv 6x6/2, pad 2) -> 236 (conv 5x5) -> 79 (pool) -> 79 (conv) -> 27 (pool)."""
    return pooled(pooled((input_size + 4 - 6) // 2 + 1))


# the smallest input whose branches keep 3 x 3 cells (the merge stage's two pools need them)
SMALLEST_INPUT = next(size for size in range(8, 200) if branch_output_size(size) >= 3)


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
            raise ValueError(f"input size {config.input_size} is too small for the network; use at least "
                             f"{SMALLEST_INPUT}")
        top, bottom = config.input_rows
        if not 0.0 <= top < bottom <= 1.0:
            raise ValueError(f"input rows {config.input_rows} are not a band of the frame; use 0 <= top < bottom <= 1")
        if config.activation not in ACTIVATIONS:
            raise ValueError(f"unknown activation {config.activation!r}; use one of {', '.join(ACTIVATIONS)}")
        if not 0.0 <= config.window <= 1.0:
            raise ValueError(f"window {config.window} is not a fraction of the frame's height; use 0 (none) to 1")
        if (config.window_context or config.window_coords or config.window_fit or config.window_per_frame
                ) and not config.window:
            raise ValueError("window_context, window_coords, window_fit and window_per_frame need a window: set "
                             "window to a fraction of the frame's height")
        if config.window_per_frame and not config.window_coords:
            raise ValueError("window_per_frame needs window_coords: with a window per frame only the coordinates "
                             "say where each was cut")
        if config.target_hint and (config.window or not config.own_velocity_input):
            raise ValueError("target_hint is a follower's input: it needs own_velocity_input and no window")
        branch_in = config.channels + (1 if config.target_hint else 0)
        self.branch1 = Branch(config.branch_channels, config.activation, branch_in)
        self.branch2 = Branch(config.branch_channels, config.activation, branch_in)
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
        own = (2 if config.own_velocity_input else 0) + (HINT_SIZE if config.target_hint else 0)
        self.trunk = nn.Sequential(nn.Flatten(), nn.Dropout(config.dropout), nn.Linear(cm * side * side, h1),
                                   nn.ReLU(inplace=True))
        self.hidden = nn.Sequential(nn.Dropout(config.dropout), nn.Linear(h1 + own, h2), nn.ReLU(inplace=True))
        sizes = {CLASS_LOGITS: config.num_classes, **HEAD_SIZES}
        self.outputs = nn.ModuleDict({name: nn.Linear(h2, sizes[name]) for name in config.heads
                                      if name != FREE_RANGE})
        if FREE_RANGE in config.heads:
            self.free_range = FreeRangeHead(config.input_size, config.channels)

    @staticmethod
    def head_prefix(head: str) -> str:
        """The start of the names of a head's own weights in the state dict."""
        return "free_range." if head == FREE_RANGE else f"outputs.{head}."

    @property
    def paper_head(self) -> bool:
        """The paper's three fully connected layers (the layout of every class-only checkpoint)."""
        return tuple(self.config.heads) == (CLASS_LOGITS,) and not self.config.own_velocity_input

    @staticmethod
    def normalize(images: torch.Tensor) -> torch.Tensor:
        return images.float().div(127.5).sub(1.0)

    def features(self, image1: torch.Tensor, image2: torch.Tensor, hint: torch.Tensor | None = None
                 ) -> tuple[torch.Tensor, torch.Tensor]:
        """The two branch outputs (for a 472 input: N x 64 x 27 x 27 each); with a ``hint``, its
        band of columns joins each image as one more channel."""
        first, second = self.normalize(image1), self.normalize(image2)
        if hint is not None:
            band = hint_band(hint, first.shape[2], first.shape[3], self.config.hint_hfov_deg).to(first.dtype)
            first, second = torch.cat([first, band], dim=1), torch.cat([second, band], dim=1)
        return self.branch1(first), self.branch2(second)

    @property
    def output_names(self) -> tuple[str, ...]:
        return tuple(self.config.heads)

    def forward(self, image1: torch.Tensor, image2: torch.Tensor, own_velocity: torch.Tensor | None = None,
                hint: torch.Tensor | None = None) -> Outputs:
        """Named outputs; ``own_velocity`` (N, 2) [v, w] is required when the config takes it, and
        ``hint`` (N, HINT_SIZE) [distance m, bearing rad, known] when it takes the target hint (a
        row of zeros: nothing is expected)."""
        if self.config.target_hint and hint is None:
            raise ValueError("this network takes a target hint: pass hint (N, 3) [distance, bearing, known], "
                             "zeros where nothing is expected")
        hint = hint.float() if self.config.target_hint else None
        f1, f2 = self.features(image1, image2, hint)
        merged = self.merge(torch.cat([f1, f2], dim=1))
        if self.paper_head:
            return {CLASS_LOGITS: self.head(merged)}
        features = self.trunk(merged)
        if self.config.own_velocity_input:
            if own_velocity is None:
                raise ValueError("this network takes the follower's own velocity: pass own_velocity (N, 2)")
            features = torch.cat([features, own_velocity.to(features.dtype)], dim=1)
        if hint is not None:
            features = torch.cat([features, hint_features(hint).to(features.dtype)], dim=1)
        hidden = self.hidden(features)
        outputs = {name: layer(hidden) for name, layer in self.outputs.items()}
        if FREE_RANGE in self.config.heads:
            outputs[FREE_RANGE] = self.free_range(self.normalize(image2))
        if VISIBLE_LOGIT in outputs:
            outputs[VISIBLE_LOGIT] = outputs[VISIBLE_LOGIT][:, 0]
        return outputs


def hint_band(hint: torch.Tensor, height: int, width: int, hfov_deg: float) -> torch.Tensor:
    """(N, 1, height, width) in -1..1: a Gaussian band of columns at each hint's bearing (a pinhole
    camera of ``hfov_deg``; bearing positive left, column 0 on the left), -1 where nothing is expected."""
    half = math.tan(math.radians(hfov_deg) / 2)
    centre = 0.5 - 0.5 * torch.tan(hint[:, 1].clamp(-1.4, 1.4)) / half  # fraction of the width
    spread = 0.5 * math.tan(math.radians(HINT_SPREAD_DEG)) / half
    columns = (torch.arange(width, device=hint.device, dtype=torch.float32) + 0.5) / width
    profile = torch.exp(-0.5 * ((columns[None] - centre[:, None]) / spread) ** 2) * hint[:, 2:3]
    return (profile * 2 - 1)[:, None, None, :].expand(-1, 1, height, width)


def hint_features(hint: torch.Tensor) -> torch.Tensor:
    """The hint as the first FC layer takes it: in the pose head's units, zero where nothing is expected."""
    known = hint[:, 2:3]
    scale = torch.tensor(POSE_SCALE[:2], device=hint.device, dtype=torch.float32)
    return torch.cat([hint[:, :2] / scale * known, known], dim=1)


class FreeRangeHead(nn.Module):
    """How far the floor is free, bin by bin across the second frame (``FREE_RANGE``).

    A head of its own on the frame, not on the shared fully connected layers: the answer is where
    in the image things stand on the floor, which those layers (flattened, then 64 wide in the
    follower) do not keep. Three small convolutions (the last halves the rows only, so the
    columns keep their place), then two fully connected layers; about 4 M multiply-adds at 64 px.
    """

    def __init__(self, input_size: int, channels: int = 3):
        super().__init__()
        side = (input_size + 4 - 5) // 2 + 1
        side = (side + 2 - 3) // 2 + 1
        rows = (side + 2 - 3) // 2 + 1
        self.convs = nn.Sequential(
            nn.Conv2d(channels, 16, 5, stride=2, padding=2, bias=False), nn.BatchNorm2d(16), nn.ReLU(inplace=True),
            nn.Conv2d(16, 32, 3, stride=2, padding=1, bias=False), nn.BatchNorm2d(32), nn.ReLU(inplace=True),
            nn.Conv2d(32, 32, 3, stride=(2, 1), padding=1, bias=False), nn.BatchNorm2d(32), nn.ReLU(inplace=True),
        )
        self.fc = nn.Sequential(nn.Flatten(), nn.Linear(32 * rows * side, 64), nn.ReLU(inplace=True),
                                nn.Linear(64, FREE_RANGE_BINS))

    def forward(self, image: torch.Tensor) -> torch.Tensor:
        return self.fc(self.convs(image))

