"""What the network sees of a pair: the band of rows resized, or a window around the target.

Resized whole, a 640x480 frame shrinks about 5x into a 128 px input, and a target 3-5 m away,
some 50 px wide in the frame, is 10 px wide in what the network sees. With a window
(``ModelConfig.window``, the window's side as a fraction of the frame's height) both frames
of a pair are cut with the same square, placed around where the target stands in I1, and
only that square is resized: the target keeps more of the camera's own pixels. The same
square for both frames keeps the target's motion between them in the picture, as the whole
frame does. The window is placed by the project's detector (vision/detection.py), never by a
stored pose, so the network can be run on any camera's frames. Where the detector finds no
robot standing on the floor in I1, the pair falls back to the whole band (``placed`` False).

``window_context`` gives the network both views: the window's three channels and the whole
band's three, stacked into a six-channel image per frame.

``window_coords`` adds two channels after the window's RGB (CoordConv, Liu et al. 2018): where in
the frame each of the view's pixels lies, x and y as fractions of the frame's width and height
(times 255, as uint8 like the pixels). Cut from a window, the same shift in pixels means a
different motion at a different bearing, distance or window size; the coordinates give the
network the window's place and size, pixel by pixel, without a separate input. A pair that falls
back to the band gets the band's coordinates. The horizontal mirror flips the x channel's values
too (``mirror_views``), as a mirrored frame's coordinates run the other way.

``window_per_frame`` cuts each frame with a window of its own, placed around the target in that
frame. The one square of I1 must keep the target's whole step, which at 3 m is some 260 px of
the frame (docs/training.md), so it can look at most about 1.8x closer; a window per frame only
has to hold the target, and a far one is seen at the camera's own resolution in both frames. The
motion is then in the coordinates, not in a shift of pixels, so it needs ``window_coords``. A
frame whose target the detector misses is the band, with the band's coordinates.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from deeptrack_cli.configs.network import COORD_CHANNELS, FULL_ROWS, NO_WINDOW, ModelConfig, WindowSpec
from deeptrack_cli.vision.detection import FLOOR_ROWS, MIN_ASPECT, MIN_FILL, find_boxes


@dataclass(frozen=True)
class Window:
    """A square of a frame, px."""

    left: int
    top: int
    side: int

    def cut(self, image: np.ndarray) -> np.ndarray:
        return image[self.top:self.top + self.side, self.left:self.left + self.side]


def resize_square(image: np.ndarray, size: int, rows: tuple[float, float] = FULL_ROWS) -> np.ndarray:
    """A frame as the network sees it without a window: the band ``rows`` of it (the paper: the
    whole frame) resized to size x size with an area filter."""
    if tuple(rows) != FULL_ROWS:
        height = image.shape[0]
        image = image[round(rows[0] * height):round(rows[1] * height)]
    elif image.shape[:2] == (size, size):
        return image
    return cv2.resize(image, (size, size), interpolation=cv2.INTER_AREA)


def place_window(image: np.ndarray, fraction: float, fit: float = 0.0) -> Window | None:
    """The square of side ``fraction`` x the frame's height (or ``fit`` x the robot's height where
    that is more, up to the frame's height) centred on the largest robot standing on the floor in
    ``image``, moved inside the frame where it would cross an edge; None where there is no such
    robot."""
    height, width = image.shape[:2]
    horizon = height / 2  # a level camera's
    boxes = [box for box in find_boxes(image, None, MIN_ASPECT, MIN_FILL)
             if box[1] + box[3] - horizon >= FLOOR_ROWS]
    if not boxes:
        return None
    x, y, w, h = boxes[0]
    side = max(1, min(max(round(fraction * height), round(fit * h)), height, width))
    left = int(np.clip(round(x + w / 2 - side / 2), 0, width - side))
    top = int(np.clip(round(y + h / 2 - side / 2), 0, height - side))
    return Window(left, top, side)


def network_pair(image1: np.ndarray, image2: np.ndarray, config: ModelConfig
                 ) -> tuple[np.ndarray, np.ndarray, bool]:
    """Both frames of a pair as ``config``'s network takes them, and whether a window was placed."""
    return cut_pair(image1, image2, config.input_size, config.input_rows, config.window_spec)


def cut_pair(image1: np.ndarray, image2: np.ndarray, size: int, rows: tuple[float, float] = FULL_ROWS,
             spec: WindowSpec = NO_WINDOW) -> tuple[np.ndarray, np.ndarray, bool]:
    """Both frames at ``size`` px, cut as ``spec`` says: with the window placed from ``image1`` (or,
    ``per_frame``, each frame's own), with its frame coordinates where ``coords`` and the whole band
    stacked beside it where ``context``; without a window, or where none is placed, the band
    ``rows`` resized. ``placed``: every window asked for was placed (else the pair fell back, for
    ``per_frame`` in at least one of its frames)."""
    if not spec.fraction:
        return resize_square(image1, size, rows), resize_square(image2, size, rows), False
    first = place_window(image1, spec.fraction, spec.fit)
    second = place_window(image2, spec.fraction, spec.fit) if spec.per_frame else first
    view1 = _frame_view(image1, first, size, rows, spec)
    view2 = _frame_view(image2, second, size, rows, spec)
    return view1, view2, first is not None and second is not None


def _frame_view(image: np.ndarray, window: Window | None, size: int, rows: tuple[float, float],
                spec: WindowSpec) -> np.ndarray:
    """One frame as ``spec`` cuts it with ``window`` (None: the band), channels stacked."""
    whole = resize_square(image, size, rows) if window is None or spec.context else None
    view = whole if window is None else resize_square(window.cut(image), size)
    parts = [view]
    if spec.coords:
        height, width = image.shape[:2]
        box = ((window.left, window.top, window.side, window.side) if window is not None
               else (0, rows[0] * height, width, (rows[1] - rows[0]) * height))
        parts.append(coordinate_channels(box, width, height, size))
    if spec.context:  # the band beside the window (the band twice where none was placed)
        parts.append(whole)
    return parts[0] if len(parts) == 1 else np.concatenate(parts, axis=2)


def coordinate_channels(box: tuple[float, float, float, float], width: int, height: int, size: int) -> np.ndarray:
    """(size, size, 2) uint8: the frame x and y (fractions x 255) of each pixel's centre when the
    frame's rectangle ``box`` (left, top, box width, box height, px) is resized to size x size."""
    left, top, box_width, box_height = box
    centres = (np.arange(size) + 0.5) / size
    x = (left + centres * box_width) / width
    y = (top + centres * box_height) / height
    grid = np.empty((size, size, 2), np.uint8)
    grid[..., 0] = np.round(np.clip(x, 0, 1) * 255)[None, :]
    grid[..., 1] = np.round(np.clip(y, 0, 1) * 255)[:, None]
    return grid


def mirror_views(images: np.ndarray, coords: bool) -> np.ndarray:
    """The horizontal mirror of images (N, H, W, C) as the network takes them: columns reversed,
    and with ``coords`` the x coordinate channel's values too (a mirrored frame's x runs from the
    other side)."""
    mirrored = images[:, :, ::-1].copy()
    if coords:
        mirrored[..., COORD_CHANNELS[0]] = 255 - mirrored[..., COORD_CHANNELS[0]]
    return mirrored
