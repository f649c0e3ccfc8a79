"""Keeping clear of walls, obstacles and other robots: how the target and the distractors drive in a drawn world.

Nothing is relocated in a drawn world, so the robots that are not the follower steer for
themselves, as people and robots with their own obstacle avoidance do: each tick the arc of
the commanded (v, w) is predicted ``HORIZON`` seconds ahead, and if it comes closer than
``CLEARANCE`` to a wall, an obstacle or another robot the turn rate nearest the commanded one
whose arc keeps clear is driven instead; with none clear the robot stops and turns towards the
most open side. The target keeps its scenario's speed wherever it can, so a drawn world
changes where it goes, not how fast.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

HORIZON = 1.5  # s of the arc that must keep clear
CLEARANCE = 0.45  # m, base centre to a wall or an obstacle's edge (the base is 0.18 m in radius)
ROBOT_CLEARANCE = 0.6  # m, base centre to another robot's base centre
TURN_CANDIDATES = np.linspace(-1.0, 1.0, 21)  # rad/s
ARC_STEP = 0.1  # s between the predicted points of an arc
FOLLOWER_CLEARANCE = 0.3  # m, what the expert follower keeps: it only has to miss, the target chooses the way
FOLLOWER_HORIZON = 1.0  # s
FOLLOWER_ROBOT_CLEARANCE = 0.45  # m: distractors make way for it
# the target keeps this share of the standoff from its follower: it does not turn back and drive at the
# robot behind it, which (backing off at 0.2 m/s at most) could not keep the distance band (lost under
# half the standoff), so a target lost that close is the follower's doing, not the scenario's
TARGET_YIELD_SHARE = 0.75


@dataclass(frozen=True)
class Room:
    """What a robot must keep clear of: the walls (a square of side 2 * half) and round obstacles."""

    half: float  # m
    obstacles: tuple[tuple[float, float, float], ...] = ()  # (x, y, radius)

    def clearance(self, x: float, y: float) -> float:
        """Free distance from (x, y) to the nearest wall or obstacle edge."""
        free = self.half - max(abs(x), abs(y))
        for ox, oy, radius in self.obstacles:
            free = min(free, math.hypot(x - ox, y - oy) - radius)
        return free

    def clearances(self, points: np.ndarray) -> np.ndarray:
        """``clearance`` of every point of ``points`` (..., 2) at once."""
        free = self.half - np.maximum(np.abs(points[..., 0]), np.abs(points[..., 1]))  # no reduce over 2 values
        for ox, oy, radius in self.obstacles:
            free = np.minimum(free, np.hypot(points[..., 0] - ox, points[..., 1] - oy) - radius)
        return free

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """The floor's lowest and highest corner (x, y each)."""
        return np.array([-self.half, -self.half]), np.array([self.half, self.half])

    def within(self, low: np.ndarray, high: np.ndarray, reach: float) -> Room:
        """The same walls with only the obstacles whose edge comes within ``reach`` of the box [low, high]
        (x, y each): what a question about points inside that box needs (the planner asks many)."""
        kept = tuple(o for o in self.obstacles if o[0] + o[2] + reach >= low[0] and o[0] - o[2] - reach <= high[0]
                     and o[1] + o[2] + reach >= low[1] and o[1] - o[2] - reach <= high[1])
        return Room(self.half, kept)

    def sight_is_clear(self, eyes: np.ndarray, points: np.ndarray, margin: float = 0.0) -> np.ndarray:
        """Whether no obstacle (grown by ``margin``) stands between each eye and its point, both (..., 2)."""
        segment = points - eyes
        length2 = np.maximum(segment[..., 0] ** 2 + segment[..., 1] ** 2, 1e-12)
        clear = np.ones(segment.shape[:-1], dtype=bool)
        for ox, oy, radius in self.obstacles:
            u = np.clip(((ox - eyes[..., 0]) * segment[..., 0] + (oy - eyes[..., 1]) * segment[..., 1]) / length2, 0, 1)
            clear &= np.hypot(eyes[..., 0] + u * segment[..., 0] - ox, eyes[..., 1] + u * segment[..., 1] - oy) \
                >= radius + margin
        return clear


def arc(pose: np.ndarray, v: float, w: float, horizon: float) -> np.ndarray:
    """Points (N, 2) a unicycle at ``pose`` passes driving (v, w) for ``horizon`` seconds."""
    return arcs(pose, v, np.array([w], dtype=np.float64), horizon)[0]


def arcs(pose: np.ndarray, v: float, turns: np.ndarray, horizon: float) -> np.ndarray:
    """``arc`` for every turn rate of ``turns`` (K,) at once: (K, N, 2)."""
    t = np.arange(ARC_STEP, horizon + 1e-9, ARC_STEP)
    points = np.empty((len(turns), len(t), 2))
    cos, sin = math.cos(pose[2]), math.sin(pose[2])
    straight = np.abs(turns) < 1e-6
    points[straight, :, 0] = pose[0] + v * t * cos
    points[straight, :, 1] = pose[1] + v * t * sin
    if not straight.all():
        w = turns[~straight][:, None]
        yaw = pose[2] + w * t
        points[~straight, :, 0] = pose[0] + v / w * (np.sin(yaw) - sin)
        points[~straight, :, 1] = pose[1] - v / w * (np.cos(yaw) - cos)
    return points


def arc_is_clear(pose: np.ndarray, v: float, w: float, room: Room, others: list[np.ndarray],
                 clearance: float = CLEARANCE, horizon: float = HORIZON,
                 robot_clearance: float | list[float] = ROBOT_CLEARANCE) -> bool:
    """The arc keeps its clearances, or, for a robot already closer than them, comes no closer.

    ``robot_clearance`` is one figure for every robot of ``others`` or one per robot."""
    turns = np.array([w], dtype=np.float64)
    return bool(clear_turns(pose, v, turns, room, others, clearance, horizon, robot_clearance)[0])


def clear_turns(pose: np.ndarray, v: float, turns: np.ndarray, room: Room, others: list[np.ndarray],
                clearance: float = CLEARANCE, horizon: float = HORIZON,
                robot_clearance: float | list[float] = ROBOT_CLEARANCE) -> np.ndarray:
    """``arc_is_clear`` for every turn rate of ``turns`` (K,) at once: (K,) bool."""
    wall_limit = min(clearance, room.clearance(pose[0], pose[1]))
    per_robot = robot_clearance if isinstance(robot_clearance, list) else [robot_clearance] * len(others)
    points = arcs(pose, v, turns, horizon)
    clear = (room.clearances(points) >= wall_limit).all(axis=1)
    for o, limit in zip(others, per_robot, strict=True):
        limit = min(limit, math.hypot(pose[0] - o[0], pose[1] - o[1]))
        clear &= (np.hypot(points[..., 0] - o[0], points[..., 1] - o[1]) >= limit).all(axis=1)
    return clear


def steer(pose: np.ndarray, v: float, w: float, room: Room, others: list[np.ndarray],
          clearance: float = CLEARANCE, horizon: float = HORIZON,
          robot_clearance: float | list[float] = ROBOT_CLEARANCE,
          prefer: Callable[[float], bool] | None = None) -> tuple[float, float]:
    """(v, w) if its arc keeps clear, else the clear turn rate nearest ``w``, else a turn on the spot.

    With ``prefer`` (a turn rate -> bool), the nearest clear turn rate it prefers comes first, then
    the nearest clear one."""
    if v == 0:
        return v, w
    fallback = None
    candidates = np.array([w, *sorted(TURN_CANDIDATES, key=lambda c: abs(c - w))], dtype=np.float64)
    clear = clear_turns(pose, v, candidates, room, others, clearance, horizon, robot_clearance)
    for candidate in candidates[clear]:
        if prefer is None or prefer(float(candidate)):
            return v, float(candidate)
        if fallback is None:
            fallback = float(candidate)
    if fallback is not None:
        return v, fallback
    return 0.0, math.copysign(1.0, _open_side(pose, room, others))


def steer_target(pose: np.ndarray, v: float, w: float, room: Room, follower: np.ndarray, robots: list[np.ndarray],
                 standoff: float) -> tuple[float, float]:
    """The target's command in a drawn world: the world drives it so, and the privileged expert predicts it so.

    It steers clear of walls, obstacles and ``robots`` (the distractors) as ``steer`` does, keeps
    ``TARGET_YIELD_SHARE`` of the standoff from its ``follower`` (its pose), and, as someone who leads
    a follower does, keeps where the follower can see it: of the clear turn rates it drives the one
    nearest its command whose arc no obstacle hides from the follower's place, and only when there is
    none (or an obstacle hides it already) the nearest clear one. Distractors still cross the view.
    """
    eye = np.asarray(follower, dtype=np.float64)[:2]
    clearances = [max(ROBOT_CLEARANCE, TARGET_YIELD_SHARE * standoff)] + [ROBOT_CLEARANCE] * len(robots)

    def in_sight(turn: float) -> bool:
        points = arc(pose, v, turn, HORIZON)
        return bool(room.sight_is_clear(np.broadcast_to(eye, points.shape), points).all())

    seen_now = bool(room.obstacles) and bool(room.sight_is_clear(eye, np.asarray(pose, dtype=np.float64)[:2]))
    return steer(pose, v, w, room, [eye, *robots], robot_clearance=clearances, prefer=in_sight if seen_now else None)


def _open_side(pose: np.ndarray, room: Room, others: list[np.ndarray]) -> float:
    """+1 when the room is more open to the left of ``pose`` than to its right."""
    def free(angle: float) -> float:
        x, y = pose[0] + math.cos(pose[2] + angle), pose[1] + math.sin(pose[2] + angle)
        robots = min((math.hypot(x - o[0], y - o[1]) for o in others), default=math.inf)
        return min(room.clearance(x, y), robots)
    return 1.0 if free(math.pi / 2) >= free(-math.pi / 2) else -1.0
