"""The expert's detour: a two-command plan for when the look-ahead leaves it standing while the target walks away.

The look-ahead (``lookahead.py``) weighs one command 1.5 s ahead. Close beside an obstacle that hides
the target, every command that keeps the target in the field of view faces the obstacle, and every
way round it turns the camera away for longer than the loss rule allows; one command at a time, the
follower then turns on the spot between the two while the target walks out of the distance band.
Getting round takes two moves: backing off (or turning) while the target stays in view, then driving
past the obstacle. So, once the follower has stood still for ``STALL_SECONDS`` with its target out of
view or hidden and farther than the standoff, the expert plans both: every first command of
``FIRST`` for ``FIRST_SECONDS`` followed by every second command of ``SECOND`` for ``SECOND_SECONDS``
(the wheels ramping as in the look-ahead, the target driving its steered command, the distractors
standing). A plan must keep the tight clearances (or, from closer, come no closer), keep the target
within ``BAND_SHARE`` of a ``DISTANCE_BAND`` band and never keep it out of the field of view longer
than the look-ahead's budget; of those, it takes the one that ends with the target in sight (no
obstacle between) nearest the standoff, and drives its first command, planning again every frame
until the target is in view and in sight. A shorter stall (1 or 2 s) handed over too soon: the
look-ahead gets round on its own within a few seconds more often than not.
"""

from __future__ import annotations

from collections import deque

import numpy as np

from deeptrack_cli.control.lookahead import (
    ARC_STEP,
    TIGHT_CLEARANCE,
    TIGHT_ROBOT_CLEARANCE,
    VIEW_BUDGET,
    VIEW_EDGE,
    Drive,
    Scene2D,
    keeps_clear,
    paths,
    target_path,
)

STALL_SECONDS = 5.0  # s the follower has stood (moved under STALL_METRES) before a detour is planned
STALL_METRES = 0.15
FIRST_SECONDS, SECOND_SECONDS = 1.0, 2.0
TURNS = np.linspace(-1.0, 1.0, 9)  # rad/s
FIRST = np.array([(v, w) for v in (-0.2, -0.1, 0.0, 0.2, 0.4) for w in TURNS])
SECOND = np.array([(v, w) for v in (0.0, 0.2, 0.4, 0.6) for w in TURNS])
TARGET_CLEARANCE = 0.6  # m, base centre to the target's
HIDDEN_COST = 1.0  # for a plan whose end leaves an obstacle between the follower and the target
DISTANCE_BAND = 0.75  # of the standoff: a guard on a 3 s plan whose target holds its command (the loss
# rule's band is track's --distance-band, 0.5 by default; a 0.5 here, with other changes, measured worse)
BAND_SHARE = 0.9  # of the distance band a plan keeps the target within


def plans(drive: Drive) -> np.ndarray:
    """(F, S, T, 3) poses of every first command followed by every second one."""
    first = paths(drive, FIRST, FIRST_SECONDS)  # (F, T1, 3)
    both = []
    for command, poses in zip(FIRST, first, strict=True):
        turn_end = Drive(poses[-1], command, drive.w_max, drive.accel, drive.half_track)
        second = paths(turn_end, SECOND, SECOND_SECONDS)  # (S, T2, 3)
        both.append(np.concatenate([np.broadcast_to(poses, (len(SECOND), *poses.shape)), second], axis=1))
    return np.stack(both)


def detour(drive: Drive, scene: Scene2D, standoff: float) -> np.ndarray | None:
    """The first command of the best two-command plan (the module's docstring), or None when no plan
    keeps the target."""
    poses = plans(drive)
    shape = poses.shape[:2]
    points = poses[..., :2]
    ok = keeps_clear(points, drive.pose[:2], scene, TIGHT_CLEARANCE, TIGHT_ROBOT_CLEARANCE)
    target = target_path(scene, FIRST_SECONDS + SECOND_SECONDS)  # (T, 2)
    offset = target[None, None] - points
    distance = np.hypot(offset[..., 0], offset[..., 1])
    ok &= (distance >= TARGET_CLEARANCE).all(-1)
    ok &= (np.abs(distance - standoff) <= BAND_SHARE * DISTANCE_BAND * standoff).all(-1)
    bearing = np.arctan2(offset[..., 1], offset[..., 0]) - poses[..., 2]
    out = np.abs(np.arctan2(np.sin(bearing), np.cos(bearing))) > scene.half_fov - VIEW_EDGE
    ok &= longest_out_of_view(out, scene.out_of_view) <= VIEW_BUDGET
    if not ok.any():
        return None
    seen = scene.room.sight_is_clear(points[..., -1, :], np.broadcast_to(target[-1], (*shape, 2)))
    cost = HIDDEN_COST * ~seen + np.abs(distance[..., -1] - standoff) / standoff
    best = np.unravel_index(np.argmin(np.where(ok, cost, np.inf)), shape)
    return FIRST[best[0]].copy()


def longest_out_of_view(out: np.ndarray, already: float) -> np.ndarray:
    """(...,) the longest run of ticks out of view along the last axis of ``out``, in seconds; the first
    run goes on from the ``already`` seconds out of view before the plan."""
    run = np.full(out.shape[:-1], already)
    longest = run.copy()
    for k in range(out.shape[-1]):
        run = np.where(out[..., k], run + ARC_STEP, 0.0)
        longest = np.maximum(longest, run)
    return longest


class Stall:
    """Whether the follower has stood still for ``STALL_SECONDS`` (its last places, one a frame)."""

    def __init__(self, period: float) -> None:
        self.places: deque[np.ndarray] = deque(maxlen=int(round(STALL_SECONDS / period)) + 1)

    def add(self, place: np.ndarray) -> bool:
        """Record ``place``; True when every place of the last ``STALL_SECONDS`` is within ``STALL_METRES``."""
        self.places.append(np.asarray(place[:2], dtype=np.float64))
        if len(self.places) < self.places.maxlen:
            return False
        kept = np.array(self.places)
        return bool((np.hypot(*(kept - kept[-1]).T) <= STALL_METRES).all())
