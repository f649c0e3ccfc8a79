"""The follower's recent frames, each with its timestamp: what a policy may look back on."""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Frame:
    time: float  # s, simulated time at capture
    image: np.ndarray  # (H, W, 3) uint8, the follower's view


class FrameBuffer:
    """A ring of the last ``capacity`` frames; ``back(k)`` is the frame k camera periods ago.

    A network that compares frames 0.5-1 s apart while acting at 10 Hz asks for k = 5-10.
    """

    def __init__(self, capacity: int):
        if capacity < 1:
            raise ValueError("a frame buffer holds at least one frame")
        self.frames: deque[Frame] = deque(maxlen=capacity)

    def push(self, frame: Frame) -> None:
        self.frames.append(frame)

    def back(self, k: int = 0) -> Frame | None:
        """The frame ``k`` periods before the newest (0: the newest); None before there were that many."""
        if not 0 <= k < len(self.frames):
            return None
        return self.frames[-1 - k]

    def oldest_within(self, k: int) -> Frame:
        """The frame ``k`` periods back, or the oldest there is (at the start of an episode)."""
        return self.frames[-1 - min(k, len(self.frames) - 1)]

    def __len__(self) -> int:
        return len(self.frames)

    def clear(self) -> None:
        self.frames.clear()
