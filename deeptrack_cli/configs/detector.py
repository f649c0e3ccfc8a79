"""What rebuilds the robot detector, without torch: its outputs' names and units and ``DetectorConfig``.

The detector (``model/detector.py``) reads one frame, or two adjacent frames stacked as the
paper's two streams, and answers, in the style of CenterNet, a heatmap of robot centres at a
quarter of the frame's resolution and, at every cell, the box, the place and the heading of a
robot centred there; beside them, how far the floor is free bin by bin (the scan of
``envs/free_range.py``). Every checkpoint of a detector carries this config as a plain dict.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

from deeptrack_cli.configs.checks import require
from deeptrack_cli.configs.loader import config_from_dict
from deeptrack_cli.configs.network import FREE_RANGE_BINS, FREE_RANGE_SCALE

HEATMAP = "heatmap"  # (N, 1, H/s, W/s) logits: a robot's box centre falls in this cell
OFFSET = "offset"  # (N, 2, ...) where in the cell the centre lies, [x, y] in cells (0..1)
SIZE = "size"  # (N, 2, ...) log of the box's [width, height] in cells
PLACE = "place"  # (N, 2, ...) [log distance m, bearing's difference from the cell's column bearing / BEARING_SCALE]
HEADING = "heading"  # (N, 2, ...) [sin, cos] of the robot's heading relative to the follower
MOTION = "motion"  # (N, 2, ...) two frames only: the robot's own [v, w] / MOTION_SCALE
FREE_FLOOR = "free_floor"  # (N, bins): the free range of each bin / FREE_RANGE_SCALE (sigmoid)
BEARING_SCALE = 0.05  # rad: the bearing head answers the difference to the cell's column in these units
MOTION_SCALE = (0.25, 0.3)  # m/s, rad/s
DETECTOR_FRAMES = (1, 2)


@dataclass(frozen=True)
class DetectorConfig:
    """Everything that rebuilds the detector; stored in every detector checkpoint."""

    width: int = 160  # px of the frames it reads (the recording's camera)
    height: int = 120
    hfov_deg: float = 60.0  # the camera's horizontal field of view: a column's bearing
    frames: int = 1  # 1: one frame; 2: the frame and the one before it, stacked (then a motion head too)
    # channels of the four stages, at strides 2, 4, 8 and 16; the heads read stride 4
    channels: tuple[int, int, int, int] = (16, 24, 48, 64)
    head_channels: int = 24  # of the shared 3x3 convolution before the heads
    free_floor_bins: int = FREE_RANGE_BINS
    free_floor_scale: float = FREE_RANGE_SCALE  # m, the farthest range the free-floor head answers

    def __post_init__(self) -> None:
        require(self.width % 16 == 0 and self.height % 8 == 0 and 32 <= self.width <= 1280
                and 32 <= self.height <= 960,
                f"detector frame size {self.width}x{self.height} must be a multiple of 16 wide and 8 high, "
                "32..1280 x 32..960 px")
        require(self.frames in DETECTOR_FRAMES, f"detector frames {self.frames} must be 1 or 2")
        require(all(1 <= c <= 512 for c in (*self.channels, self.head_channels)),
                "detector channels must be 1..512")
        require(1 <= self.free_floor_bins <= 64, f"free-floor bins {self.free_floor_bins} must be 1..64")
        require(10.0 <= self.hfov_deg <= 150.0, f"detector field of view {self.hfov_deg} deg is outside 10..150")

    @property
    def stride(self) -> int:
        """px of the frame per cell of the heads."""
        return 4

    @property
    def cells(self) -> tuple[int, int]:
        """(rows, columns) of the heads' maps."""
        return self.height // self.stride, self.width // self.stride

    @property
    def outputs(self) -> tuple[str, ...]:
        return (HEATMAP, OFFSET, SIZE, PLACE, HEADING, *((MOTION,) if self.frames == 2 else ()), FREE_FLOOR)

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict) -> DetectorConfig:
        return config_from_dict(cls, data, "detector_config")
