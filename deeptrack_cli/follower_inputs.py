"""What a follower on a robot is given each call, checked: one ``ValueError`` naming the problem and the fix.

The follower of the API (``follower.py``), on a pair network or a robot detector alike, takes
these frames, times, own velocities, scans and standoff, and refuses the bad ones in these words
before anything it keeps is touched.
"""

from __future__ import annotations

import math
import numbers

import numpy as np

from deeptrack_cli.configs.network import FREE_RANGE_BINS

# |v| m/s and |w| rad/s an own velocity may have: well past any ground robot's, short of the
# magnitudes at which the network's float32 input or the filter's odometry would overflow
OWN_VELOCITY_LIMIT = (20.0, 50.0)
STANDOFF_RANGE = (0.5, 5.0)  # m, the distance ``Follower.load`` may be told to keep (track's --standoff)


def checked_rgb(frame) -> np.ndarray:
    """A numpy uint8 RGB frame (H, W, 3), or a ``ValueError`` saying what it is instead."""
    if not isinstance(frame, np.ndarray):
        raise ValueError(f"expected a numpy uint8 RGB frame (H, W, 3), got {type(frame).__name__}")
    if frame.ndim != 3 or frame.shape[2] != 3:
        raise ValueError(f"expected an RGB frame (H, W, 3), got shape {frame.shape}")
    if frame.dtype != np.uint8:
        raise ValueError(f"expected a uint8 frame (0..255), got {frame.dtype}; convert it, e.g. "
                         "(frame * 255).round().astype(np.uint8) for a float frame in 0..1")
    return frame


def checked_time(t, last_time: float | None) -> float:
    """``t`` as finite seconds after ``last_time`` (the previous call's, None for the first)."""
    if isinstance(t, bool) or not isinstance(t, numbers.Real):
        raise ValueError(f"t must be a number of seconds, got {type(t).__name__}")
    try:
        t = float(t)
    except OverflowError:
        raise ValueError("t must be finite, got a number too large for a float") from None
    if not math.isfinite(t):
        raise ValueError(f"t must be finite, got {t}")
    if last_time is not None and t <= last_time:
        raise ValueError(f"t={t} is not after the previous frame's t={last_time}; "
                         "call reset() first for a new episode (a replayed recording restarts its clock)")
    return t


def checked_standoff(standoff) -> float | None:
    """None (keep the distance the target is first seen at), or a distance in ``STANDOFF_RANGE`` m."""
    if standoff is None:
        return None
    if isinstance(standoff, bool) or not isinstance(standoff, numbers.Real):
        raise ValueError(f"standoff must be a distance in m (or None), got {type(standoff).__name__}")
    low, high = STANDOFF_RANGE
    try:
        distance = float(standoff)
    except OverflowError:
        raise ValueError(f"standoff is too large for a float; give a distance from {low} to {high} m") from None
    if not low <= distance <= high:  # NaN fails it too
        raise ValueError(f"standoff {distance} m is outside {low}..{high} (None: keep the distance the target "
                         "is first seen at)")
    return distance


def _floats(value, name: str, wanted: str) -> np.ndarray:
    """``value`` as a float64 array, or a ``ValueError`` saying ``name`` must be ``wanted``."""
    try:
        return np.asarray(value, dtype=np.float64)
    except OverflowError:
        raise ValueError(f"{name} must be finite, got a number too large for a float") from None
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be {wanted}, got {value!r:.80}") from None


def checked_free_range(free_range, bins: int = FREE_RANGE_BINS) -> np.ndarray:
    """``bins`` ranges in m, left to right, finite and not negative."""
    scan = _floats(free_range, "free_range", f"{bins} numbers (m)")
    if scan.shape != (bins,):
        raise ValueError(f"free_range must be {bins} ranges in m, left to right, got shape {scan.shape}")
    if not np.isfinite(scan).all() or (scan < 0).any():
        raise ValueError(f"free_range must be finite and not negative, got {scan.tolist()}")
    return scan


def checked_own_velocity(own_velocity) -> np.ndarray:
    own = _floats(own_velocity, "own_velocity", "two numbers [v, w]")
    if own.shape != (2,):
        raise ValueError(f"own_velocity must be two numbers [v m/s, w rad/s], got shape {own.shape}")
    if not np.isfinite(own).all():
        raise ValueError(f"own_velocity must be finite, got {own.tolist()}")
    if abs(own[0]) > OWN_VELOCITY_LIMIT[0] or abs(own[1]) > OWN_VELOCITY_LIMIT[1]:
        raise ValueError(f"own_velocity {own.tolist()} is beyond |v| <= {OWN_VELOCITY_LIMIT[0]} m/s, "
                         f"|w| <= {OWN_VELOCITY_LIMIT[1]} rad/s; send the odometry in m/s and rad/s")
    return own
