"""What a rollout costs: the loss rules as costs, the clearances, and the effort.

Each term is summed over the rollout's points, a point ``t`` s ahead weighted by
exp(-t / fade_seconds) times its step (so a term reads "per second", and later points, whose
predicted target is less sure, count less):

- the view: how far the target's bearing goes beyond the field of view's edge (the loss rule
  ends an episode after 2 s out of view), and the time it is hidden behind an obstacle (the
  tracker then only coasts on its prediction) or behind another robot (which takes its place in
  the frame);
- the distance: its error as a share of the standoff, and the time it is beyond the band the
  loss rule allows (by ``band_share``);
- the clearance to walls and obstacles, and to the other robots (their predicted paths), below
  which closeness costs; touching anything (the footprint plus ``collision_margin``) costs
  ``collision_cost``, more the sooner it comes;
- the effort (in ``point_costs``), and the change from the command driven now (``command_costs``).

A planner that drives the law first (``law_first``) also keeps each point's ``hazard``: the part of its cost
that comes from the map and the other robots (their clearances, touching them, the target hidden behind an
obstacle or a robot); it keeps to the law's command while the law's rollout has none.

Each rolled-out place is scored once however many sequences pass it (points.py: the lattice's
first commands, the turns on the spot), and its cost gathered into every sequence's sum.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from deeptrack_cli.planning.config import PlannerConfig
from deeptrack_cli.planning.discs import SLACK, DiscRoom, Rows, clearances, hidden, is_disc_room
from deeptrack_cli.planning.geodesic import UNREACHABLE, GeodesicField, ViewField
from deeptrack_cli.planning.points import Block, Layout, Points
from deeptrack_cli.planning.scene import PlanScene

TERMINAL_ERROR = 3.0  # standoffs: the most a rollout's end place can miss the standoff by, in the terminal cost


def command_costs(config: PlannerConfig, velocity: np.ndarray, first: np.ndarray) -> np.ndarray:
    """(N,) the cost of changing from the command driven now to each first command (N, 2)."""
    change = first - velocity
    return config.change_weight * (change[:, 0] ** 2 + change[:, 1] ** 2)


@dataclass(frozen=True)
class PointCosts:
    """Every rollout point's cost per second, and whether the follower touches anything or has the target out of
    view there (each (P,), the flat points of points.py)."""

    rate: np.ndarray
    touch: np.ndarray
    out: np.ndarray
    hazard: np.ndarray | None = None  # the part of ``rate`` from the map and the other robots (with ``law_first``)

    def hazards(self, index: np.ndarray) -> np.ndarray:
        """(N,) whether any point of each sequence whose points ``index`` (N, T) names meets a hazard (the
        module's text) or touches anything."""
        touches = self.touch[index].any(axis=1)
        return touches if self.hazard is None else touches | (self.hazard[index] > 0).any(axis=1)

    def part(self, block: Block, weights: np.ndarray, fade: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(N,) the summed cost and (N,) the collision term of each column of ``block``, each point's cost weighted
        ``weights`` (T,) (its fade times its step) and its touching ``fade`` (T,)."""
        return self.sums(self.rate[block.start:block.end].reshape(block.rows, -1).T, weights), \
            (self.touch[block.start:block.end].reshape(block.rows, -1) * fade[:, None]).max(axis=0)

    def gathered(self, index: np.ndarray, weights: np.ndarray, fade: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``part`` of the sequences whose points ``index`` (N, T) names."""
        return self.sums(self.rate[index], weights), (self.touch[index] * fade).max(axis=1)

    @staticmethod
    def sums(rates: np.ndarray, weights: np.ndarray) -> np.ndarray:
        """(N,) the weighted sums of ``rates`` (N, T), one C-ordered matrix times a vector (as BLAS sums them)."""
        return np.ascontiguousarray(rates) @ weights

    def lost(self, config: PlannerConfig, scene: PlanScene, index: np.ndarray, times: np.ndarray,
             steps: np.ndarray) -> np.ndarray | float:
        """``lost_costs`` of the sequences whose points ``index`` (N, T) names (0.0 when none starts out of view)."""
        if not self.out[index[:, 0]].any():
            return 0.0
        return lost_costs(config, scene, times, steps, self.out[index])


@dataclass(frozen=True)
class _Map:
    """The scene's map as the costs ask it: the room and its rows of points when it is a ``DiscRoom`` (discs.py),
    and ``reach``, how far from the follower's place a point can be (to cut any other map)."""

    room: DiscRoom | None
    rows: Rows | None
    reach: float


def point_costs(config: PlannerConfig, scene: PlanScene, points: Points, layout: Layout, reach: float) -> PointCosts:
    """The cost per second at every point of ``points`` against the target's and the other robots' predicted
    places at its time and against the map; ``reach`` m, how far from the follower's place a point can be.

    The terms are added at each point in one order (the effort, the target's, the map's, each robot's), so a
    point costs the same bit for bit wherever its sequence is scored."""
    rate = config.effort_weight * (points.v ** 2 + points.w ** 2)
    hazard = np.zeros_like(rate) if config.law_first else None
    touch = np.zeros(layout.size, dtype=bool)
    out = np.zeros(layout.size, dtype=bool)
    room = scene.map if is_disc_room(scene.map) else None
    floor = _Map(room, None if room is None else Rows.of(points.x, points.y, layout.row_start, layout.row_length),
               reach)
    # (K, 2, P) from each other robot's predicted place to each point, at the point's time
    apart = points.q[None, :2] - _at_points(scene.others.transpose(0, 2, 1), layout) if len(scene.others) else None
    if scene.target is not None:
        rate += _target_rate(config, scene, points, layout, floor, touch, out, apart, hazard)
    near = rate if hazard is None else hazard  # without ``law_first`` straight into the whole cost, as always
    if scene.map is not None:
        _map_rate(config, scene, points, floor, near, touch)
    if apart is not None:
        _robot_rate(config, apart, near, touch)
    if hazard is not None:
        rate += hazard
    return PointCosts(rate, touch, out, hazard)


def open_floor(scene: PlanScene, reach: float) -> bool:
    """Whether nothing of the map's or the other robots' can cost a point within ``reach`` of the follower: no
    other robot, and no map or one with nothing in it there (a room's walls always count)."""
    if len(scene.others):
        return False
    return scene.map is None or (not is_disc_room(scene.map) and not _local_map(scene, reach).obstacles)


def touches_target(config: PlannerConfig, scene: PlanScene, places: np.ndarray) -> bool:
    """Whether the follower at ``places`` (T, 2), one at each of the planner's times, would touch the target there."""
    if scene.target is None:
        return False
    gaps = np.hypot(*(scene.target - places).T)
    return bool((gaps < 2 * config.robot_radius + config.collision_margin).any())


def lost_costs(config: PlannerConfig, scene: PlanScene, times: np.ndarray, steps: np.ndarray,
               out: np.ndarray) -> np.ndarray:
    """(N,) what each rollout costs for keeping the target out of view so long, counting the time it is out
    already (``scene.out_of_view_seconds``), that the loss rule would end the episode: every point of the first
    run out of view past ``view_budget`` of ``scene.lost_seconds`` costs ``lost_weight`` a second."""
    if scene.target is None or not out[:, 0].any():  # a first run out of view starts at the first point
        return np.zeros(len(out))
    first_in = np.where(out.all(axis=1), out.shape[1], np.argmin(out, axis=1))
    still_out = np.arange(out.shape[1])[None] < first_in[:, None]
    over = still_out & (scene.out_of_view_seconds + times > config.view_budget * scene.lost_seconds)[None]
    return config.lost_weight * (over @ (np.exp(-times / config.fade_seconds) * steps))


def terminal_costs(config: PlannerConfig, scene: PlanScene, field: GeodesicField | None,
                   ends: np.ndarray, view: ViewField | None = None) -> np.ndarray:
    """(N,) the cost-to-go of each rollout's end place (N, 2): how far its floor distance to the target's
    predicted end place is from the standoff (0 without a map or a target), at most ``TERMINAL_ERROR`` standoffs;
    with a ``view``, plus the floor distance to the nearest place that sees the target, in standoffs."""
    if field is None or scene.target is None:
        return np.zeros(len(ends))
    error = np.minimum((field.distance(ends) - scene.standoff) / scene.standoff, TERMINAL_ERROR)
    if not scene.near_costs:
        error = np.maximum(error, 0.0)
    cost = config.terminal_weight * error ** 2
    if view is not None and config.view_terminal_weight > 0:
        cost += config.view_terminal_weight * np.minimum(view.distance(ends) / scene.standoff, TERMINAL_ERROR) ** 2
    return cost


def terminal_reach(scene: PlanScene) -> float:
    """m, the floor distance beyond which every place's terminal error is ``TERMINAL_ERROR`` (with a margin far
    above float64's roundings): the floor distances need not be measured farther."""
    reach = (TERMINAL_ERROR + 1.0) * scene.standoff * (1.0 + 1e-9) + 1e-6
    return reach if reach < UNREACHABLE / 2 else math.inf


def _local_map(scene: PlanScene, reach: float):
    """The map cut to what points within ``reach`` of the follower's place, and the lines of sight from them to the
    target, can meet: a box from the follower's place, with no pass over the points themselves."""
    low, high = scene.pose[:2] - reach, scene.pose[:2] + reach
    if scene.target is not None:
        low, high = np.minimum(low, scene.target.min(axis=0)), np.maximum(high, scene.target.max(axis=0))
    return scene.map.within(low, high, 1.0)


def _target_rate(config: PlannerConfig, scene: PlanScene, points: Points, layout: Layout, floor: _Map,
                 touch: np.ndarray, out_of_view: np.ndarray, apart: np.ndarray | None,
                 hazard: np.ndarray | None = None) -> np.ndarray:
    """(P,) the view's and the distance's cost per second at each point; marks in ``touch`` where the
    follower would touch the target and in ``out_of_view`` where it would not have it in its field of view, and
    adds to ``hazard`` (when given) the cost of the target hidden behind an obstacle or a robot."""
    target = _at_points(scene.target.T, layout)  # (2, P): its place at each point's time
    rel = target - points.q[:2]
    distance = np.hypot(rel[0], rel[1])
    bearing = np.abs(_wrapped(np.arctan2(rel[1], rel[0]) - points.yaw + math.pi) - math.pi)
    out = np.maximum(bearing - (scene.half_fov - math.radians(config.view_margin_deg)), 0.0)
    error = (distance - scene.standoff) / scene.standoff
    if not scene.near_costs:
        error = np.maximum(error, 0.0)
    rate = config.view_weight * (out + out ** 2) + config.bearing_weight * bearing ** 2 \
        + config.distance_weight * error ** 2
    rate += _step(config.band_weight, np.abs(error) > config.band_share * scene.distance_band)
    hiding = rate if hazard is None else hazard  # with ``law_first`` a hazard (``point_costs`` adds it to the cost)
    if scene.map is not None:
        blocked = _hidden(scene, points, layout, floor, target, rel)
        if blocked is not None:
            hiding += _step(config.hidden_weight, blocked)
    if apart is not None and config.robot_hidden_weight > 0:
        hiding += _step(config.robot_hidden_weight, _robots_hide(config, apart, rel))
    touch |= distance < 2 * config.robot_radius + config.collision_margin
    out_of_view |= bearing > scene.half_fov
    return rate


def _robots_hide(config: PlannerConfig, apart: np.ndarray, rel: np.ndarray) -> np.ndarray:
    """(P,) whether another robot (``apart`` (K, 2, P): from it to each point) stands in the line of sight from
    each point to the target (``rel`` (2, P), the segment to it): within two robots' radii of it, and nearer than
    the target by more than a robot. A look-alike in front of the target takes its place in the frame, and the
    detector reads the target half hidden behind it too near."""
    to = -apart  # from each point to each robot
    length = np.maximum(np.hypot(rel[0], rel[1]), 1e-9)
    along = (to[:, 0] * rel[0] + to[:, 1] * rel[1]) / length  # (K, P) m along the line of sight
    across = np.abs(to[:, 0] * rel[1] - to[:, 1] * rel[0]) / length
    return ((along > 0) & (along < length - 2 * config.robot_radius) & (across < 2 * config.robot_radius)).any(axis=0)


def _at_points(paths: np.ndarray, layout: Layout) -> np.ndarray:
    """(..., P) the places ``paths`` (..., T) at each point's time."""
    return np.repeat(paths[..., layout.row_time], layout.row_length, axis=-1)


def _step(weight: float, where: np.ndarray) -> np.ndarray:
    """``weight * where`` (float64) to add to a cost that is not negative: as float32 when the weight is one (the
    sum then rounds to the same float32 either way), which adds at float32's speed."""
    single = np.float32(weight)
    return where * single if float(single) == weight else weight * where


def _wrapped(turn: np.ndarray) -> np.ndarray:
    """``np.mod(turn, 2 pi)``, value for value; for float32 turns within [-2 pi, 4 pi) by one masked add or subtract
    (np.mod's remainder is exact there), several times faster."""
    period = np.float32(2 * math.pi)
    if turn.dtype != np.float32 or not len(turn) or turn.min() < -period or turn.max() >= 2 * period:
        return np.mod(turn, 2 * math.pi)
    np.subtract(turn, period, out=turn, where=turn >= period)
    np.add(turn, period, out=turn, where=turn < 0)
    return turn


def _hidden(scene: PlanScene, points: Points, layout: Layout, floor: _Map, target: np.ndarray,
            rel: np.ndarray) -> np.ndarray | None:
    """(P,) whether an obstacle hides the target from each point (None: nothing can); ``target`` (2, P) its place
    at each point's time and ``rel`` (2, P) the segment from the point to it."""
    if floor.room is not None:
        if not floor.room.obstacles:
            return None
        targets = floor.rows.with_points(scene.target[layout.row_time, 0], scene.target[layout.row_time, 1])
        return hidden(floor.room, points.x, points.y, rel, targets)
    local = _local_map(scene, floor.reach)
    if not local.obstacles:
        return None
    return ~local.sight_is_clear(points.q[:2].T, target.T)


def _map_rate(config: PlannerConfig, scene: PlanScene, points: Points, floor: _Map, rate: np.ndarray,
              touch: np.ndarray) -> None:
    """Adds each point's clearance cost to ``rate`` and marks in ``touch`` where it touches a wall or obstacle."""
    if floor.room is not None:
        index, free = clearances(floor.room, points.q, floor.rows,
                                 max(config.clearance, config.robot_radius + config.collision_margin))
    else:
        index = slice(None)
        free = _local_map(scene, floor.reach).clearances(points.q[:2].T)
    rate[index] += config.clearance_weight * np.maximum(config.clearance - free, 0.0) ** 2
    touch[index] |= free < config.robot_radius + config.collision_margin


def _robot_rate(config: PlannerConfig, apart: np.ndarray, rate: np.ndarray, touch: np.ndarray) -> None:
    """Adds each point's closeness cost to each other robot (``apart`` (K, 2, P): from its predicted place to each
    point) to ``rate``, one robot after another, and marks in ``touch`` where the follower would touch one. Only
    the points that may come within the clearance are measured (their squared distance is within float32's
    roundings of the true)."""
    keep = max(config.robot_clearance, 2 * config.robot_radius + config.collision_margin) + SLACK
    near = apart[:, 0] ** 2 + apart[:, 1] ** 2 < keep ** 2
    for k in range(len(apart)):
        index = np.flatnonzero(near[k])
        gaps = np.hypot(apart[k, 0, index], apart[k, 1, index])
        rate[index] += config.robot_weight * np.maximum(config.robot_clearance - gaps, 0.0) ** 2
        touch[index] |= gaps < 2 * config.robot_radius + config.collision_margin
