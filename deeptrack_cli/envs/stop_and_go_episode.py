"""What a stop-and-go episode keeps, step by step."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np


@dataclass
class Episode:
    """What happened, step by step; poses in an unrolled world frame (relocations removed)."""

    placement: tuple[float, float]
    commands: list[np.ndarray] = field(default_factory=list)
    actions: list[np.ndarray] = field(default_factory=list)
    predicted: list[int | None] = field(default_factory=list)
    true_class: list[int] = field(default_factory=list)
    relative: list[np.ndarray] = field(default_factory=list)  # target seen from follower, after each step
    follower_path: list[np.ndarray] = field(default_factory=list)  # the start, then after each step
    target_path: list[np.ndarray] = field(default_factory=list)
    lost_reason: str | None = None  # 'out of view', 'distance', or None when tracked to the end
    lost_at: int | None = None  # 1-based step at which the target was lost


def bearing(rel: np.ndarray) -> float:
    """Angle of the target in the follower's frame, positive to the left (REP-103)."""
    return math.atan2(rel[1], rel[0])


def step_reward(rel: np.ndarray, start_distance: float, start_bearing: float, hfov_rad: float) -> float:
    """AD-VAT's reward, max(1 - |rho - rho*|/rho* - |theta - theta*|/(theta_max/2), -1).

    theta is measured from the start bearing, so a follower that keeps the start placement
    exactly scores 1 at every placement, including the lateral ones.
    """
    rho, theta = math.hypot(rel[0], rel[1]), bearing(rel)
    penalty = abs(rho - start_distance) / start_distance + abs(theta - start_bearing) / (hfov_rad / 2)
    return max(1.0 - penalty, -1.0)
