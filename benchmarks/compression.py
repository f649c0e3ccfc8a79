"""HDF5 filters for the images: size against write and read time, on real renders.

    python benchmarks/compression.py --data data/deeptrack.h5 --images 200

Copies images of a collected dataset (one 640x480 image per chunk, as the collector writes
them) into files with each filter and prints KB per image, ms to write and to read one.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time

import h5py
import numpy as np

FILTERS = {
    "none": {},
    "lzf": {"compression": "lzf"},
    "gzip-1": {"compression": "gzip", "compression_opts": 1},
    "gzip-4": {"compression": "gzip", "compression_opts": 4},
    "gzip-9": {"compression": "gzip", "compression_opts": 9},
}


def sample_images(path: str, count: int) -> np.ndarray:
    with h5py.File(path, "r") as handle:
        groups = [handle["positions"][name] for name in sorted(handle["positions"])]
        per_group = max(1, count // (2 * len(groups)))
        images = [g[key][i] for g in groups for key in ("image1", "image2") for i in range(per_group)]
    return np.stack(images[:count])


def measure(images: np.ndarray, options: dict) -> tuple[float, float, float]:
    _, h, w, _ = images.shape
    with tempfile.TemporaryDirectory() as folder:
        path = os.path.join(folder, "x.h5")
        with h5py.File(path, "w") as handle:
            data = handle.create_dataset("x", images.shape, "uint8", chunks=(1, h, w, 3), **options)
            start = time.perf_counter()
            for i, image in enumerate(images):
                data[i] = image
            write = (time.perf_counter() - start) / len(images)
        size = os.path.getsize(path) / len(images)
        with h5py.File(path, "r") as handle:
            data = handle["x"]
            start = time.perf_counter()
            for i in range(len(images)):
                data[i]
            read = (time.perf_counter() - start) / len(images)
    return size / 1024, 1000 * write, 1000 * read


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--data", default="data/deeptrack.h5")
    parser.add_argument("--images", type=int, default=200)
    args = parser.parse_args()
    images = sample_images(args.data, args.images)
    print(f"{len(images)} images of {images.shape[2]}x{images.shape[1]} from {args.data}")
    print(f"{'filter':<8}{'KB/image':>10}{'write ms':>10}{'read ms':>9}{'GB for 16000':>14}")
    for name, options in FILTERS.items():
        kb, write, read = measure(images, options)
        print(f"{name:<8}{kb:>10.0f}{write:>10.2f}{read:>9.2f}{kb * 16000 / 2**20:>14.2f}")


if __name__ == "__main__":
    main()
