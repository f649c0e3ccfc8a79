"""What every follow environment shares: the episode's seed and index, a fresh scene per episode, action checks."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from deeptrack_cli.configs.sim import SimConfig
from deeptrack_cli.sim.scene import Layout, Scene


class SceneEnv(gym.Env):
    """A gymnasium environment whose every episode runs in a fresh PyBullet scene."""

    scene: Scene | None = None

    def __init__(self, render_mode: str | None = None):
        if render_mode not in (None, *self.metadata["render_modes"]):
            raise ValueError(f"render_mode {render_mode!r} is not supported; use 'rgb_array' or None")
        self.render_mode = render_mode

    def next_episode(self, seed: int | None, options: dict[str, Any] | None, default_seed: int) -> int:
        """The episode ``reset`` starts: ``options["episode"]``, else 0 of a new seed, else the next one."""
        if not hasattr(self, "seed_value"):
            self.seed_value, self.index = default_seed, -1
        if seed is not None:
            self.seed_value, self.index = int(seed), -1
        self.index = int((options or {}).get("episode", self.index + 1))
        return self.index

    def open_scene(self, sim: SimConfig, layout: Layout | None = None) -> Scene:
        """A fresh scene for the new episode (the previous one closed), so it depends on nothing before it;
        ``layout``: a drawn world's room, obstacles and other robots."""
        self.close_scene()
        self.scene = Scene(sim, layout)
        return self.scene

    def close_scene(self) -> None:
        if self.scene is not None:
            self.scene.close()
            self.scene = None

    @staticmethod
    def checked_action(action) -> np.ndarray:
        """The action as a float64 (v, w); a ValueError names anything else."""
        velocity = np.asarray(action, dtype=np.float64).reshape(-1)
        if velocity.shape != (2,) or not np.all(np.isfinite(velocity)):
            raise ValueError(f"an action is a finite (v, w), got {action!r}")
        return velocity

    def close(self) -> None:
        self.close_scene()
        super().close()
