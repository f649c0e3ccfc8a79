"""How the target moves in continuous mode: piecewise-constant (v, w) over time.

Random scenarios hold each drawn velocity for a random 1-4 s; scripted paths are built from
the velocity ranges so they stay within what the dataset shows the network; a file gives
timestamped ``t, v, w`` lines. docs/protocol.md §12 lists every shape.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from deeptrack_cli.domain.velocities import class_velocity, uniform_velocity
from deeptrack_cli.domain.vw_lines import parse_number_lines
from deeptrack_cli.errors import UserInputError

RANDOM = ("uniform", "classes")
SCRIPTED = ("circle", "figure8", "zigzag", "stop-go")
ZIGZAG_LEG = 3.0  # s, each leg of the zigzag
STOP_GO = (4.0, 2.0)  # s moving, s standing


@dataclass(frozen=True)
class TargetMotion:
    """Velocity ``velocities[i]`` from ``starts[i]`` until the next start (the last holds on)."""

    starts: np.ndarray  # (N,) s, increasing, starts[0] == 0
    velocities: np.ndarray  # (N, 2) [v, w]

    def at(self, t: float) -> np.ndarray:
        return self.velocities[int(np.searchsorted(self.starts, t + 1e-9, side="right")) - 1]


def _repeat(pattern: list[tuple[float, float, float]], seconds: float,
            lead: tuple[tuple[float, float, float], ...] = ()) -> TargetMotion:
    """``lead`` once, then ``(duration, v, w)`` segments repeated until ``seconds``."""
    starts, velocities, t = [], [], 0.0
    for duration, v, w in lead:
        starts.append(t)
        velocities.append((v, w))
        t += duration
    while t < seconds:
        for duration, v, w in pattern:
            starts.append(t)
            velocities.append((v, w))
            t += duration
    return TargetMotion(np.asarray(starts), np.asarray(velocities, dtype=np.float64))


def scripted_motion(name: str, seconds: float, v_range, w_range) -> TargetMotion:
    """A scripted path from the ranges: speed 60 % of the top speed, turn rate the top one."""
    v, w = 0.6 * v_range[1], min(abs(w_range[0]), abs(w_range[1]))
    if w <= 0:
        raise UserInputError(f"--scenario {name} needs a turn: the w range {w_range} has no turn rate both ways")
    loop = 2 * math.pi / w  # s, one full circle
    if name == "circle":
        return _repeat([(loop, v, w)], seconds)
    if name == "figure8":
        return _repeat([(loop, v, w), (loop, v, -w)], seconds)
    if name == "zigzag":  # half a leg first, so the zigzag runs along the start heading
        return _repeat([(ZIGZAG_LEG, v, -w), (ZIGZAG_LEG, v, w)], seconds, lead=((ZIGZAG_LEG / 2, v, w),))
    if name == "stop-go":
        moving, standing = STOP_GO
        return _repeat([(moving, v, w / 2), (standing, 0.0, 0.0), (moving, v, -w / 2), (standing, 0.0, 0.0)],
                       seconds)
    raise UserInputError(f"unknown scripted path {name!r}; known: {', '.join(SCRIPTED)}")


def random_motion(rng: np.random.Generator, seconds: float, hold: tuple[float, float], draw) -> TargetMotion:
    """Velocities from ``draw(rng)``, each held for a uniform random time in ``hold``."""
    starts, velocities, t = [], [], 0.0
    while t < seconds:
        starts.append(t)
        velocities.append(draw(rng))
        t += float(rng.uniform(*hold))
    return TargetMotion(np.asarray(starts), np.asarray(velocities, dtype=np.float64))


def uniform_draw(v_range, w_range):
    """v in (v_lo, v_hi] (the low end excluded, as in collection), w in [w_lo, w_hi]."""
    return lambda r: uniform_velocity(r, v_range, w_range)


def class_draw(classes: np.ndarray):
    return lambda r: class_velocity(r, classes)


def load_motion_file(path: str | Path, v_range, w_range) -> TargetMotion:
    """Timestamped 't, v, w' lines: t from 0, increasing; v in [0, v_hi] (0 stops), w within range."""
    (v_lo, v_hi), (w_lo, w_hi) = v_range, w_range
    last = [-math.inf]

    def check(t: float, v: float, w: float) -> str | None:
        if t <= last[0]:
            return f"time {t} s does not come after the line before ({last[0]} s); times must increase"
        if last[0] == -math.inf and t != 0:
            return f"the first time is {t} s; the first line must be at t = 0"
        last[0] = t
        if not (min(v_lo, 0.0) <= v <= v_hi and w_lo <= w <= w_hi):
            return f"[{v}, {w}] is outside v in [0, {v_hi}], w in [{w_lo}, {w_hi}]"
        return None

    rows = parse_number_lines(path, "scenario file", ("t", "v", "w"), check=check)
    if not len(rows):
        raise UserInputError(f"scenario file {path} has no 't, v, w' lines")
    return TargetMotion(rows[:, 0].copy(), rows[:, 1:].copy())
