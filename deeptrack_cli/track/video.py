"""An MP4 of the follower's view with the true and answered velocity on every frame."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from deeptrack_cli.configs.collect import CollectConfig


class EpisodeVideo:
    def __init__(self, path: Path, collect: CollectConfig, fps: float = 2.0):
        camera = collect.sim.camera
        self.writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), fps, (camera.width, camera.height))
        self.step = 0

    def add(self, image: np.ndarray, command: np.ndarray, action, true_class: int | None) -> None:
        self.step += 1
        frame = cv2.cvtColor(image, cv2.COLOR_RGB2BGR)
        answered = "lost" if action is None else f"[{action.velocity[0]:.2f}, {action.velocity[1]:+.2f}]"
        lines = [f"step {self.step}", f"true  [{command[0]:.2f}, {command[1]:+.2f}] class {true_class}",
                 f"sent  {answered}" + ("" if action is None or action.predicted_class is None
                                        else f" class {action.predicted_class}")]
        scale = max(frame.shape[1] / 640, 0.35)
        for k, text in enumerate(lines):
            y = int((22 + 22 * k) * scale)
            cv2.putText(frame, text, (8, y), cv2.FONT_HERSHEY_SIMPLEX, 0.6 * scale, (0, 0, 0), 3, cv2.LINE_AA)
            cv2.putText(frame, text, (8, y), cv2.FONT_HERSHEY_SIMPLEX, 0.6 * scale, (255, 255, 255), 1, cv2.LINE_AA)
        self.writer.write(frame)

    def close(self) -> None:
        self.writer.release()
