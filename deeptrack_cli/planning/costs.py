"""What a rollout costs: the loss rules as costs, the clearances, and the effort.

Each term is summed over the rollout's points, a point ``t`` s ahead weighted by
exp(-t / fade_seconds) times its step (so a term reads "per second", and later points, whose
predicted target is less sure, count less):

- the view: how far the target's bearing goes beyond the field of view's edge (the loss rule
  ends an episode after 2 s out of view), and the time it is hidden behind an obstacle (the
  tracker then only coasts on its prediction);
- the distance: its error as a share of the standoff, and the time it is beyond the band the
  loss rule allows (by ``band_share``);
- the clearance to walls and obstacles, and to the other robots (their predicted paths), below
  which closeness costs; touching anything (the footprint plus ``collision_margin``) costs
  ``collision_cost``, more the sooner it comes;
- the effort (in ``path_costs``), and the change from the command driven now (``command_costs``).

A rollout is scored in parts (its first command's points, then its second's), so the planner
scores each first command once however many second commands follow it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from deeptrack_cli.planning.config import PlannerConfig
from deeptrack_cli.planning.geodesic import GeodesicField
from deeptrack_cli.planning.scene import PlanScene


@dataclass(frozen=True)
class PartCost:
    """The cost of some points of each rollout: the sum of the per-second terms, and the collision term."""

    total: np.ndarray  # (N,)
    collision: np.ndarray  # (N,) max over the points of touching x fade (0: touches nothing)
    out: np.ndarray  # (N, T) whether the target is outside the field of view at each point (all False without one)

    def __add__(self, other: PartCost) -> PartCost:
        """The cost of these points followed by ``other``'s."""
        return PartCost(self.total + other.total, np.maximum(self.collision, other.collision),
                        np.concatenate([self.out, other.out], axis=1))

    def take(self, index: np.ndarray) -> PartCost:
        return PartCost(self.total[index], self.collision[index], self.out[index])

    def value(self, config: PlannerConfig) -> np.ndarray:
        return self.total + config.collision_cost * self.collision


def command_costs(config: PlannerConfig, velocity: np.ndarray, first: np.ndarray) -> np.ndarray:
    """(N,) the cost of changing from the command driven now to each first command (N, 2)."""
    change = first - velocity
    return config.change_weight * (change[:, 0] ** 2 + change[:, 1] ** 2)


def path_costs(config: PlannerConfig, scene: PlanScene, times: np.ndarray, steps: np.ndarray, poses: np.ndarray,
               velocities: np.ndarray, target: np.ndarray | None, others: np.ndarray, speed: float) -> PartCost:
    """The cost of rollout points ``poses`` (N, T, 3) at ``times`` (T,), each ``steps`` (T,) s long, against the
    target's and the other robots' predicted places at the same times (``target`` (T, 2), ``others`` (K, T, 2));
    ``speed`` m/s, the fastest the follower drives (so how far from its place the points can be).

    Every term is added into one (N, T) array of costs per second, summed once (the planner's time is in
    array passes, not arithmetic)."""
    fade = np.exp(-times / config.fade_seconds)
    xy = poses[..., :2]
    rate = config.effort_weight * (velocities[..., 0] ** 2 + velocities[..., 1] ** 2)  # (N, T) cost per second
    touch = np.zeros(xy.shape[:2], dtype=bool)
    out = np.zeros(xy.shape[:2], dtype=bool)
    local = _local_map(scene, speed * float(times[-1]) + 0.1, target)
    if target is not None:
        rate += _target_rate(config, scene, xy, poses[..., 2], target, local, touch, out)
    if local is not None:
        free = local.clearances(xy)  # (N, T)
        rate += config.clearance_weight * np.maximum(config.clearance - free, 0.0) ** 2
        touch |= free < config.robot_radius + config.collision_margin
    for other in others:
        gaps = np.hypot(xy[..., 0] - other[:, 0], xy[..., 1] - other[:, 1])
        rate += config.robot_weight * np.maximum(config.robot_clearance - gaps, 0.0) ** 2
        touch |= gaps < 2 * config.robot_radius + config.collision_margin
    return PartCost(rate @ (fade * steps), (touch * fade).max(axis=1), out)


def lost_costs(config: PlannerConfig, scene: PlanScene, times: np.ndarray, steps: np.ndarray,
               out: np.ndarray) -> np.ndarray:
    """(N,) what each rollout costs for keeping the target out of view so long, counting the time it is out
    already (``scene.out_of_view_seconds``), that the loss rule would end the episode: every point of the first
    run out of view past ``view_budget`` of ``scene.lost_seconds`` costs ``lost_weight`` a second."""
    if scene.target is None or not out.any():
        return np.zeros(len(out))
    first_in = np.where(out.all(axis=1), out.shape[1], np.argmin(out, axis=1))
    still_out = np.arange(out.shape[1])[None] < first_in[:, None]
    over = still_out & (scene.out_of_view_seconds + times > config.view_budget * scene.lost_seconds)[None]
    return config.lost_weight * (over @ (np.exp(-times / config.fade_seconds) * steps))


def terminal_costs(config: PlannerConfig, scene: PlanScene, field: GeodesicField | None,
                   ends: np.ndarray) -> np.ndarray:
    """(N,) the cost-to-go of each rollout's end place (N, 2): how far its floor distance to the target's
    predicted end place is from the standoff (0 without a map or a target)."""
    if field is None or scene.target is None:
        return np.zeros(len(ends))
    error = np.minimum((field.distance(ends) - scene.standoff) / scene.standoff, 3.0)
    return config.terminal_weight * error ** 2


def _local_map(scene: PlanScene, reach: float, target: np.ndarray | None):
    """The map cut to what points within ``reach`` of the follower's place, and the lines of sight from them to the
    target, can meet: a box from the follower's place, with no pass over the points themselves."""
    if scene.map is None:
        return None
    low, high = scene.pose[:2] - reach, scene.pose[:2] + reach
    if target is not None:
        low, high = np.minimum(low, target.min(axis=0)), np.maximum(high, target.max(axis=0))
    return scene.map.within(low, high, 1.0)


def _target_rate(config: PlannerConfig, scene: PlanScene, xy: np.ndarray, yaw: np.ndarray, target: np.ndarray,
                 local, touch: np.ndarray, out_of_view: np.ndarray) -> np.ndarray:
    """(N, T) the view's and the distance's cost per second at each point; marks in ``touch`` where the
    follower would touch the target and in ``out_of_view`` where it would not have it in its field of view."""
    rel = target[None] - xy  # (N, T, 2)
    distance = np.hypot(rel[..., 0], rel[..., 1])
    bearing = np.abs(np.mod(np.arctan2(rel[..., 1], rel[..., 0]) - yaw + math.pi, 2 * math.pi) - math.pi)
    out = np.maximum(bearing - (scene.half_fov - math.radians(config.view_margin_deg)), 0.0)
    error = (distance - scene.standoff) / scene.standoff
    rate = config.view_weight * (out + out ** 2) + config.bearing_weight * bearing ** 2 \
        + config.distance_weight * error ** 2
    rate += config.band_weight * (np.abs(error) > config.band_share * scene.distance_band)
    if local is not None and local.obstacles:
        rate += config.hidden_weight * ~local.sight_is_clear(xy, np.broadcast_to(target, xy.shape))
    touch |= distance < 2 * config.robot_radius + config.collision_margin
    out_of_view |= bearing > scene.half_fov
    return rate
