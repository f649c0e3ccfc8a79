"""The robot detector: every robot in a frame, as CenterNet finds objects, and the free floor ahead.

A small convolutional backbone (four stages at strides 2, 4, 8 and 16) whose two coarser
stages are brought back to stride 4 (a feature pyramid's top-down path); there, beside each
cell's place in the frame (two coordinate channels: where a robot stands on the floor says
how far it is), one shared convolution feeds the heads: a robot-centre heatmap and, per
cell, the box, [log distance, bearing] and heading of a robot centred there (with two frames,
its own velocity too). The free-floor head reads the stride-8 map whole, so each bin's range
can come from where the floor ends in its columns. ``decode`` turns the answers into the
perception record every follower reads (perception/record.py). Knows nothing of training.
"""

from __future__ import annotations

import contextlib
import math

import numpy as np
import torch
import torch.nn.functional as F
from scipy.ndimage import maximum_filter
from torch import nn

from deeptrack_cli.configs.detector import (
    BEARING_SCALE,
    FREE_FLOOR,
    HEADING,
    HEATMAP,
    MOTION,
    MOTION_SCALE,
    OFFSET,
    PLACE,
    SIZE,
    DetectorConfig,
)
from deeptrack_cli.model.runtime import Runtime
from deeptrack_cli.perception.record import DETECTOR, Sighting

HEATMAP_PRIOR = 0.05  # the heatmap starts out answering this chance of a centre everywhere
SCORE_THRESHOLD = 0.3  # a peak weaker than this is no detection
MOST_ROBOTS = 16  # peaks kept per frame
# m: two robots' centres cannot be nearer on the floor than this (a TurtleBot-2 is 0.36 m across), so of two
# detections nearer than it the weaker is the same robot seen twice (a near robot's wide heatmap has several peaks)
SAME_ROBOT_M = 0.3
FLOOR_CHANNELS = 8  # the stride-8 map is narrowed to these before the free-floor head reads it whole


def _conv(cin: int, cout: int, stride: int = 1) -> nn.Sequential:
    return nn.Sequential(nn.Conv2d(cin, cout, 3, stride=stride, padding=1, bias=False), nn.BatchNorm2d(cout),
                         nn.ReLU(inplace=True))


class RobotDetector(nn.Module):
    """Frames (N, 3 x frames, H, W) float in 0..1 -> a dict of named outputs (configs/detector.py)."""

    def __init__(self, config: DetectorConfig):
        super().__init__()
        self.config = config
        c1, c2, c3, c4 = config.channels
        self.stem = _conv(3 * config.frames, c1, 2)
        self.stage2 = _conv(c1, c2, 2)
        self.stage3 = nn.Sequential(_conv(c2, c3, 2), _conv(c3, c3))
        self.stage4 = nn.Sequential(_conv(c3, c4, 2), _conv(c4, c4))
        self.lateral4 = nn.Conv2d(c4, c3, 1)
        self.lateral3 = nn.Conv2d(c3, c2, 1)
        self.shared = _conv(c2 + 2, config.head_channels)
        rows, cols = config.cells
        ys, xs = torch.meshgrid(torch.linspace(-1, 1, rows), torch.linspace(-1, 1, cols), indexing="ij")
        self.register_buffer("coords", torch.stack([xs, ys])[None], persistent=False)
        sizes = {HEATMAP: 1, OFFSET: 2, SIZE: 2, PLACE: 2, HEADING: 2, MOTION: 2}
        self.heads = nn.ModuleDict({name: nn.Conv2d(config.head_channels, sizes[name], 1)
                                    for name in config.outputs if name != FREE_FLOOR})
        nn.init.constant_(self.heads[HEATMAP].bias, math.log(HEATMAP_PRIOR / (1 - HEATMAP_PRIOR)))
        floor_in = FLOOR_CHANNELS * math.ceil(config.height / 8) * (config.width // 8)
        self.floor_narrow = nn.Conv2d(c3, FLOOR_CHANNELS, 1)
        self.floor = nn.Sequential(nn.Flatten(), nn.Linear(floor_in, 64), nn.ReLU(inplace=True),
                                   nn.Linear(64, config.free_floor_bins))

    def forward(self, frames: torch.Tensor) -> dict[str, torch.Tensor]:
        x2 = self.stage2(self.stem(frames))
        x3 = self.stage3(x2)
        x4 = self.stage4(x3)
        p3 = x3 + F.interpolate(self.lateral4(x4), size=x3.shape[-2:], mode="nearest")
        p2 = x2 + F.interpolate(self.lateral3(p3), size=x2.shape[-2:], mode="nearest")
        shared = self.shared(torch.cat([p2, self.coords.expand(p2.shape[0], -1, -1, -1)], dim=1))
        out = {name: head(shared) for name, head in self.heads.items()}
        out[FREE_FLOOR] = torch.sigmoid(self.floor(self.floor_narrow(p3)))
        return out


def frames_input(images: np.ndarray) -> torch.Tensor:
    """(N, H, W, 3 x frames) uint8 images (a two-frame detector's: each frame with the one before it stacked on
    the channels) -> the detector's input, NCHW float in 0..1."""
    return torch.from_numpy(np.ascontiguousarray(images)).permute(0, 3, 1, 2).float().div_(255.0)


def answer(model: RobotDetector, images: np.ndarray, runtime: Runtime | None = None) -> dict[str, np.ndarray]:
    """The detector's answers (numpy float32) for (N, H, W, 3 x frames) uint8 images, on ``runtime``'s device and
    precision (None: the CPU in fp32, as a robot's follower runs it)."""
    with torch.inference_mode(), (runtime.autocast() if runtime else contextlib.nullcontext()):
        frames = frames_input(images)
        if runtime is not None:
            frames = frames.to(runtime.device).contiguous(memory_format=torch.channels_last)
        out = model(frames)
    return {name: value.float().cpu().numpy() for name, value in out.items()}


def column_bearings(config: DetectorConfig, x: np.ndarray) -> np.ndarray:
    """The bearing (rad, positive left) of image column ``x`` px (the pinhole camera's)."""
    focal = (config.width / 2) / math.tan(math.radians(config.hfov_deg) / 2)
    return np.arctan((config.width / 2 - np.asarray(x, dtype=np.float64)) / focal)


def peaks(heat: np.ndarray, threshold: float = SCORE_THRESHOLD, most: int = MOST_ROBOTS) -> np.ndarray:
    """(K, 2) [row, col] of the strongest local maxima of one frame's heatmap (probabilities), strongest first:
    a cell is a peak when no cell of its 3x3 neighbourhood is stronger, so two robots two cells apart are two."""
    local = (heat == maximum_filter(heat, size=3, mode="constant", cval=-1.0)) & (heat >= threshold)
    rows, cols = np.nonzero(local)
    order = np.argsort(-heat[rows, cols], kind="stable")[:most]
    return np.stack([rows[order], cols[order]], axis=1)


def decode(outputs: dict[str, np.ndarray], config: DetectorConfig, threshold: float = SCORE_THRESHOLD,
           most: int = MOST_ROBOTS) -> list[tuple[Sighting, ...]]:
    """Every frame's robots from the detector's answers (numpy, as torch or the ONNX export gives them)."""
    heat = 1.0 / (1.0 + np.exp(-outputs[HEATMAP][:, 0].astype(np.float64)))
    return [_frame_robots(outputs, n, heat[n], config, threshold, most) for n in range(len(heat))]


def _frame_robots(outputs: dict[str, np.ndarray], n: int, heat: np.ndarray, config: DetectorConfig,
                  threshold: float, most: int) -> tuple[Sighting, ...]:
    found = peaks(heat, threshold, most)
    if not len(found):
        return ()
    rows, cols = found[:, 0], found[:, 1]
    s = config.stride
    offset = outputs[OFFSET][n][:, rows, cols].astype(np.float64)
    size = np.exp(np.clip(outputs[SIZE][n][:, rows, cols].astype(np.float64), -3, 6)) * s
    place = outputs[PLACE][n][:, rows, cols].astype(np.float64)
    heading = outputs[HEADING][n][:, rows, cols].astype(np.float64)
    motion = outputs[MOTION][n][:, rows, cols].astype(np.float64) if MOTION in outputs else None
    x, y = (cols + offset[0]) * s, (rows + offset[1]) * s
    distance = np.exp(np.clip(place[0], -3, 3))
    bearing = column_bearings(config, x) + place[1] * BEARING_SCALE
    angle = np.arctan2(heading[0], heading[1])
    robots, kept = [], []
    places = np.stack([distance * np.cos(bearing), distance * np.sin(bearing)], axis=1)
    for k in range(len(found)):  # strongest first
        if kept and np.hypot(*(places[kept] - places[k]).T).min() < SAME_ROBOT_M:
            continue
        kept.append(k)
        velocity = None if motion is None else (float(motion[0, k] * MOTION_SCALE[0]),
                                                float(motion[1, k] * MOTION_SCALE[1]))
        box = (float(x[k] - size[0, k] / 2), float(y[k] - size[1, k] / 2), float(size[0, k]), float(size[1, k]))
        robots.append(Sighting.polar(float(distance[k]), float(bearing[k]), score=float(heat[rows[k], cols[k]]),
                                     source=DETECTOR, box=box, heading=float(angle[k]), velocity=velocity))
    return tuple(robots)


def free_floor_ranges(outputs: dict[str, np.ndarray], config: DetectorConfig) -> np.ndarray:
    """(N, bins) m: how far the floor is free in each bin, left to right."""
    return outputs[FREE_FLOOR].astype(np.float64) * config.free_floor_scale


def parameter_count(model: nn.Module) -> int:
    return sum(p.numel() for p in model.parameters())
