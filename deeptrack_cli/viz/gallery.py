"""Galleries of image pairs, I1 beside I2, like the paper's Figures 7 and 11: the tiles, the sheet, the PNG.

Each dataset's own gallery is drawn by its reader with these (``data/dataset.py``, ``data/episodes/reader.py``).
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from deeptrack_cli.errors import UserInputError
from deeptrack_cli.files import atomic_path

TILE_WIDTH = 320  # px of one image in a tile


def pair_tile(image1: np.ndarray, image2: np.ndarray, caption: str) -> np.ndarray:
    """I1 and I2 side by side with a caption bar above (RGB uint8)."""
    height = int(round(image1.shape[0] * TILE_WIDTH / image1.shape[1]))
    left = cv2.resize(image1, (TILE_WIDTH, height), interpolation=cv2.INTER_AREA)
    right = cv2.resize(image2, (TILE_WIDTH, height), interpolation=cv2.INTER_AREA)
    bar = np.full((26, 2 * TILE_WIDTH + 4, 3), 255, np.uint8)
    cv2.putText(bar, caption, (6, 18), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (0, 0, 0), 1, cv2.LINE_AA)
    gap = np.full((height, 4, 3), 255, np.uint8)
    return np.vstack([bar, np.hstack([left, gap, right])])


def tile_grid(tiles: list[np.ndarray], columns: int) -> np.ndarray:
    """Tiles of equal size in rows of ``columns``, with white padding."""
    if not tiles:
        return np.full((40, 400, 3), 255, np.uint8)
    h, w = tiles[0].shape[:2]
    rows = -(-len(tiles) // columns)
    sheet = np.full((rows * (h + 8), columns * (w + 8), 3), 255, np.uint8)
    for k, tile in enumerate(tiles):
        r, c = divmod(k, columns)
        sheet[r * (h + 8):r * (h + 8) + h, c * (w + 8):c * (w + 8) + w] = tile
    return sheet


def save_rgb(path: str | Path, image: np.ndarray) -> None:
    """A PNG (or any format OpenCV takes by the suffix), its folders created, written whole."""
    with atomic_path(path) as tmp:
        if not cv2.imwrite(str(tmp), cv2.cvtColor(image, cv2.COLOR_RGB2BGR)):
            raise UserInputError(f"could not write the image {path}; use a .png or .jpg name in a writable folder")
