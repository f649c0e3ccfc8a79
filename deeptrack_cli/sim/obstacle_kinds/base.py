"""What an obstacle kind is, the obstacle every kind draws, and the registry of kinds by name.

A kind is one module of this folder that says four things of its obstacles: how one is drawn
from the world's stream (``draw``), the circle that holds what a robot driving the floor can
hit (``footprint``: the room's checks, the robots' steering and the planners see obstacles as
these circles), where a ray along the floor first meets that (``floor_hit``: the free-floor
scan) and its PyBullet body (``build``). ``sim/obstacle_kinds/__init__.py`` registers each;
nothing else in the package knows one kind from another.

No simulator here: an ``Obstacle`` answers ``radius`` and ``floor_hit`` wherever it is handed,
the follower's scans included.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from deeptrack_cli.errors import UserInputError

PALETTE = ((0.75, 0.2, 0.15), (0.15, 0.45, 0.75), (0.85, 0.7, 0.2), (0.3, 0.6, 0.3), (0.6, 0.6, 0.62),
           (0.55, 0.35, 0.2), (0.8, 0.8, 0.78), (0.45, 0.25, 0.55))
HEIGHTS = (0.4, 1.2)  # m, the range a standing obstacle's (a box's, a pillar's) height is drawn from

# reach (m, the circle that holds all of the obstacle) -> its centre (x, y) in its layout cell, from the stream
Place = Callable[[float], tuple[float, float]]


@dataclass(frozen=True)
class Obstacle:
    shape: str  # the name of its kind (``KINDS``): 'box', 'pillar', ...
    x: float  # m, centre
    y: float
    yaw: float  # rad
    half: tuple[float, float]  # m, half extents in its own frame (of what, its kind says: a pillar's radius twice)
    height: float  # m, its top above the floor
    color: tuple[float, float, float]

    @property
    def radius(self) -> float:
        """The circle that holds what a robot driving the floor can hit of it, for room checks."""
        return kind_of(self.shape).footprint(self)

    def floor_hit(self, origin: np.ndarray, direction: np.ndarray) -> np.ndarray:
        """(N,) m along each ray from ``origin`` (x, y) in ``direction`` (N, 2) to what a robot can hit of it."""
        return kind_of(self.shape).floor_hit(self, origin, direction)


class ObstacleKind(Protocol):
    """One kind of obstacle; a module of this folder makes one and ``__init__.py`` registers it."""

    name: str  # what ``--obstacle-kinds`` calls it

    def draw(self, rng: np.random.Generator, place: Place) -> Obstacle:
        """One obstacle from ``rng``, centred where ``place`` puts it."""

    def footprint(self, obstacle: Obstacle) -> float:
        """The radius of the circle round its centre that holds what a robot driving the floor can hit."""

    def floor_hit(self, obstacle: Obstacle, origin: np.ndarray, direction: np.ndarray) -> np.ndarray:
        """(N,) m along each ray to what a robot driving the floor can hit (``sim/rays.py``'s shapes)."""

    def build(self, client: int, obstacle: Obstacle) -> int:
        """Its static PyBullet body in ``client`` (every call with ``physicsClientId``); the body's id."""


KINDS: dict[str, ObstacleKind] = {}


def register(kind: ObstacleKind) -> None:
    """Make ``kind`` known by its name to the layout, the scan, the room checks and the scene."""
    if kind.name in KINDS:
        raise ValueError(f"an obstacle kind named {kind.name!r} is registered already")
    KINDS[kind.name] = kind


def kind_of(name: str) -> ObstacleKind:
    if name not in KINDS:
        raise UserInputError(f"--obstacle-kinds {name!r} is unknown; use some of {', '.join(KINDS)}")
    return KINDS[name]


def kinds_named(names: Sequence[str]) -> tuple[ObstacleKind, ...]:
    """The registered kinds of ``names``, in their order; an unknown name is a one-line error."""
    return tuple(kind_of(name) for name in names)


def draw_height(rng: np.random.Generator) -> float:
    return float(rng.uniform(*HEIGHTS))


def draw_color(rng: np.random.Generator) -> tuple[float, float, float]:
    return PALETTE[int(rng.integers(len(PALETTE)))]
