"""What a robot's driver glue needs beside the Follower: frames from a camera driver's raw buffer,
and stamps told apart when a recording is replayed.

No ROS is imported here: examples/ros2_follower.py passes a sensor_msgs/Image's fields.
"""

from __future__ import annotations

import numpy as np

# encoding -> (bytes a pixel, stored as BGR)
ENCODINGS = {"rgb8": (3, False), "bgr8": (3, True), "rgba8": (4, False), "bgra8": (4, True)}


def rgb_frame(data: bytes, height: int, width: int, step: int, encoding: str) -> np.ndarray:
    """The (height, width, 3) uint8 RGB frame in ``data``: ``height`` rows of ``step`` bytes each.

    A driver may pad each row past ``width`` pixels (``step`` is then larger than width times
    the pixel size); the padding is dropped, not read as pixels of the next row.
    """
    if encoding not in ENCODINGS:
        raise ValueError(f"image encoding {encoding!r} is not one of {', '.join(ENCODINGS)}; "
                         "set the camera driver to rgb8 or bgr8")
    channels, bgr = ENCODINGS[encoding]
    if height < 1 or width < 1 or step < width * channels:
        raise ValueError(f"image of {width}x{height} with rows of {step} bytes cannot hold {channels}-byte pixels")
    if len(data) < height * step:
        raise ValueError(f"image buffer of {len(data)} bytes is shorter than {height} rows of {step} bytes")
    rows = np.frombuffer(data, dtype=np.uint8, count=height * step).reshape(height, step)
    pixels = rows[:, :width * channels].reshape(height, width, channels)[:, :, :3]
    return np.ascontiguousarray(pixels[:, :, ::-1] if bgr else pixels)


class StreamClock:
    """Tells each frame's stamp apart: 'next' (later than the last), 'repeat' (the same frame sent
    again: skip it) or 'restart' (earlier: a recording played in a loop started over, so the
    follower must ``reset()`` before it takes the frame)."""

    def __init__(self) -> None:
        self.last: float | None = None

    def check(self, stamp: float) -> str:
        kind = "next" if self.last is None or stamp > self.last else "repeat" if stamp == self.last else "restart"
        if kind != "repeat":
            self.last = stamp
        return kind
