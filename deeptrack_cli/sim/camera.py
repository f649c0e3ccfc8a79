"""The follower's forward camera: RGB plus the target's segmentation mask."""

from __future__ import annotations

import math

import numpy as np

from deeptrack_cli.configs.sim import ArenaConfig, CameraConfig
from deeptrack_cli.sim.bullet import p


class Camera:
    """Renders what the camera mounted on a planar pose sees (PyBullet's CPU renderer)."""

    def __init__(self, client: int, config: CameraConfig, arena: ArenaConfig):
        self.client = client
        self.config = config
        self.light_direction = list(arena.light_direction)
        self.projection = p.computeProjectionMatrixFOV(
            config.vfov_deg, config.width / config.height, config.near, config.far, physicsClientId=client
        )

    def view_matrix(self, pose: np.ndarray) -> list[float]:
        c, s = math.cos(pose[2]), math.sin(pose[2])
        eye = [pose[0] + c * self.config.mount_x, pose[1] + s * self.config.mount_x, self.config.mount_z]
        target = [eye[0] + c, eye[1] + s, self.config.mount_z]
        return p.computeViewMatrix(eye, target, [0, 0, 1], physicsClientId=self.client)

    def capture(self, pose: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """RGB (H, W, 3) uint8 and the per-pixel body id (H, W) int32, from ``pose``."""
        cfg = self.config
        _, _, rgba, _, seg = p.getCameraImage(
            cfg.width, cfg.height, self.view_matrix(pose), self.projection,
            renderer=p.ER_TINY_RENDERER, shadow=0, lightDirection=self.light_direction,
            physicsClientId=self.client,
        )
        rgb = np.asarray(rgba, dtype=np.uint8).reshape(cfg.height, cfg.width, 4)[:, :, :3]
        return np.ascontiguousarray(rgb), np.asarray(seg, dtype=np.int32).reshape(cfg.height, cfg.width)
