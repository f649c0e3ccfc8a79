"""A room drawn per episode: its textures and palettes, its light, and how the camera exposes it.

The empty world keeps one fixed room (``ArenaConfig.texture_seed``). A drawn room takes its
look from the episode's room stream, so a benchmark's rooms are never a training run's.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from deeptrack_cli.configs.sim import ArenaConfig


@dataclass(frozen=True)
class RoomLook:
    texture_seed: int  # wall and floor textures and palettes
    light_direction: tuple[float, float, float]
    exposure: float  # gain on every pixel (1: as rendered)
    noise_std: float  # grey levels of Gaussian sensor noise

    @classmethod
    def of_arena(cls, arena: ArenaConfig) -> RoomLook:
        """The fixed room's look: the arena's own textures and light, the frame as rendered."""
        return cls(arena.texture_seed, tuple(arena.light_direction), 1.0, 0.0)

    @property
    def plain(self) -> bool:
        """The camera gives the frame as rendered: no gain, no noise."""
        return self.exposure == 1.0 and self.noise_std == 0.0

    def arena(self, arena: ArenaConfig) -> ArenaConfig:
        return dataclasses.replace(arena, texture_seed=self.texture_seed, light_direction=self.light_direction)

    def expose(self, rgb: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """The camera's frame of ``rgb``: exposure gain and sensor noise, rounded back to uint8.

        Drawn in float32 and in place: this runs on every frame of a drawn world (half the time of
        float64 noise at 160x120)."""
        if self.plain:
            return rgb
        image = rgb.astype(np.float32)
        image *= np.float32(self.exposure)
        if self.noise_std > 0:
            noise = rng.standard_normal(rgb.shape, dtype=np.float32)
            noise *= np.float32(self.noise_std)
            image += noise
        np.rint(image, out=image)
        np.clip(image, 0, 255, out=image)
        return image.astype(np.uint8)


def draw_room(rng: np.random.Generator) -> RoomLook:
    """A room's look: light from any side and height, exposure 0.7-1.3, noise 0-6 grey levels."""
    azimuth, elevation = rng.uniform(-math.pi, math.pi), rng.uniform(0.4, 1.3)
    light = (math.cos(azimuth) * math.cos(elevation), math.sin(azimuth) * math.cos(elevation), math.sin(elevation))
    return RoomLook(int(rng.integers(0, 2**31 - 1)), tuple(float(x) for x in light),
                    float(rng.uniform(0.7, 1.3)), float(rng.uniform(0.0, 6.0)))
