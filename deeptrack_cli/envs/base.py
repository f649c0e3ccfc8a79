"""What every follow environment shares: the episode's seed and index, a fresh scene per episode, action checks."""

from __future__ import annotations

import numbers
import reprlib
from collections.abc import Mapping
from typing import Any

import gymnasium as gym
import numpy as np

from deeptrack_cli.configs.checks import SEED_MAX
from deeptrack_cli.configs.sim import SimConfig
from deeptrack_cli.sim.scene import Layout, Scene


def _shown(value: object) -> str:
    return reprlib.repr(value)


def _whole(value: object, low: int, high: int) -> bool:
    return isinstance(value, numbers.Integral) and not isinstance(value, bool) and low <= value <= high


class SceneEnv(gym.Env):
    """A gymnasium environment whose every episode runs in a fresh PyBullet scene."""

    scene: Scene | None = None
    reset_options: tuple[str, ...] = ("episode",)  # the keys ``reset``'s options may hold

    def checked_reset(self, seed: object, options: object) -> int | None:
        """Refuse a bad ``seed`` or ``options`` before ``reset`` changes anything: a ValueError naming it.
        Returns the seed as a plain int (a numpy integer is taken, as gymnasium's seeding does not).

        A seed is a whole number from 0 to 2**63 - 1 (as every stage's ``--seed``); options are a dict
        of ``reset_options``, whose ``episode`` is a whole number from 0 to 2**63 - 1.
        """
        if seed is not None and not _whole(seed, 0, SEED_MAX):
            raise ValueError(f"seed {_shown(seed)} is not a seed; give a whole number from 0 to {SEED_MAX} "
                             "(2**63 - 1), or None")
        seed = None if seed is None else int(seed)
        if options is None:
            return seed
        if not isinstance(options, Mapping):
            raise ValueError(f"options must be a dict (e.g. {{'episode': 3}}) or None, got {type(options).__name__} "
                             f"{_shown(options)}")
        unknown = [key for key in options if key not in self.reset_options]
        if unknown:
            raise ValueError(f"options key {_shown(unknown[0])} is unknown; known: {', '.join(self.reset_options)}")
        if "episode" in options and not _whole(options["episode"], 0, SEED_MAX):
            raise ValueError(f"options['episode'] {_shown(options['episode'])} is not an episode; give a whole "
                             f"number from 0 to {SEED_MAX}")
        return seed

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
        """The action as a float64 (v, w); a ValueError names anything else (text, complex or bool
        values, a dict, a number too large for a float)."""
        wrong = ValueError(f"an action is a finite (v, w) of two real numbers, got {_shown(action)}")
        try:  # an array as it is; anything else item by item (a bool or a text beside a number would be cast)
            raw = action if isinstance(action, np.ndarray) else np.asarray(action, dtype=object)
        except (TypeError, ValueError, OverflowError):  # ragged nesting
            raise wrong from None
        if raw.dtype.kind == "O":  # python ints too large for int64, or things that are no numbers
            items = raw.reshape(-1).tolist()
            if not all(isinstance(x, numbers.Real) and not isinstance(x, bool) for x in items):
                raise wrong
        elif raw.dtype.kind not in "iuf":
            raise wrong
        try:
            velocity = raw.astype(np.float64).reshape(-1)
        except (TypeError, ValueError, OverflowError):
            raise wrong from None
        if velocity.shape != (2,) or not np.all(np.isfinite(velocity)):
            raise wrong
        return velocity

    def close(self) -> None:
        self.close_scene()
        super().close()
