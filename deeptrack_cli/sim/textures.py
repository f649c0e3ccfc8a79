"""Procedural textures for the arena: made from a seed, so no image files ship or download."""

from __future__ import annotations

import os
import tempfile

import cv2
import numpy as np


def floor_texture(rng: np.random.Generator, size: int = 256, tiles: int = 4) -> np.ndarray:
    """Square floor tiles of slightly different tones with dark grout (RGB uint8)."""
    img = np.zeros((size, size, 3), np.uint8)
    step = size // tiles
    base = np.array([168, 150, 122])
    for i in range(tiles):
        for j in range(tiles):
            tone = np.clip(base + rng.integers(-28, 28, 3), 0, 255)
            img[i * step:(i + 1) * step, j * step:(j + 1) * step] = tone
    noise = rng.integers(-10, 10, (size, size, 1))
    img = np.clip(img.astype(int) + noise, 0, 255).astype(np.uint8)
    for k in range(0, size, step):
        img[k:k + 3, :] = (70, 62, 55)
        img[:, k:k + 3] = (70, 62, 55)
    return img


def wall_texture(rng: np.random.Generator, size: int = 256) -> np.ndarray:
    """A wall panel: a painted colour, a skirting board, and a few posters or doors."""
    paint = rng.integers(120, 220, 3)
    img = np.empty((size, size, 3), np.uint8)
    img[:] = paint
    img[int(size * 0.9):, :] = (60, 50, 45)
    for _ in range(int(rng.integers(1, 4))):
        w, h = (int(v) for v in rng.integers(size // 8, size // 3, 2))
        x, y = int(rng.integers(0, size - w)), int(rng.integers(size // 10, int(size * 0.85) - h))
        color = tuple(int(c) for c in rng.integers(20, 235, 3))
        cv2.rectangle(img, (x, y), (x + w, y + h), color, thickness=-1)
        cv2.rectangle(img, (x, y), (x + w, y + h), (30, 30, 30), thickness=2)
    return img


def write_png(image: np.ndarray, folder: str, name: str) -> str:
    path = os.path.join(folder, name)
    cv2.imwrite(path, cv2.cvtColor(image, cv2.COLOR_RGB2BGR))
    return path


def texture_folder() -> str:
    """A private folder for this process's texture files."""
    return tempfile.mkdtemp(prefix="deeptrack-textures-")
