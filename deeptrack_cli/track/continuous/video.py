"""An MP4 of the follower's view at camera rate: the detection drawn, the commands printed."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from deeptrack_cli.track.continuous.frames import Frame
from deeptrack_cli.track.continuous.policies.base import ServoAction

MIN_WIDTH = 480  # px; small camera frames are enlarged so the text stays readable


class ServoVideo:
    def __init__(self, path: Path, fps: int):
        self.path, self.fps = path, fps
        self.writer: cv2.VideoWriter | None = None
        self.scale = 1

    def add(self, frame: Frame, action: ServoAction | None, target_command: np.ndarray, episode) -> None:
        image = cv2.cvtColor(frame.image, cv2.COLOR_RGB2BGR)
        if self.writer is None:
            self.scale = max(1, -(-MIN_WIDTH // image.shape[1]))
            size = (image.shape[1] * self.scale, image.shape[0] * self.scale)
            self.writer = cv2.VideoWriter(str(self.path), cv2.VideoWriter_fourcc(*"mp4v"), self.fps, size)
        image = cv2.resize(image, None, fx=self.scale, fy=self.scale, interpolation=cv2.INTER_NEAREST)
        if action is not None and action.detection is not None:
            x, y, w, h = (int(v * self.scale) for v in action.detection)
            cv2.rectangle(image, (x, y), (x + w, y + h), (0, 255, 255), 2)
        sent = "-" if action is None else f"[{action.velocity[0]:+.2f}, {action.velocity[1]:+.2f}]"
        lines = [f"t {frame.time:5.1f} s  d {episode.distance[-1]:.2f} m  (keep {episode.standoff:.2f})",
                 f"target [{target_command[0]:+.2f}, {target_command[1]:+.2f}]  sent {sent}",
                 (action.note if action is not None else f"lost: {episode.lost_reason}" if episode.lost_reason
                  else "end")]
        for k, text in enumerate(line for line in lines if line):
            y = 20 + 20 * k
            cv2.putText(image, text, (8, y), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (0, 0, 0), 3, cv2.LINE_AA)
            cv2.putText(image, text, (8, y), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (255, 255, 255), 1, cv2.LINE_AA)
        self.writer.write(image)

    def close(self) -> None:
        if self.writer is not None:
            self.writer.release()
