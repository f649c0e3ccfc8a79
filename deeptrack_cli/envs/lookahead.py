"""The expert's look-ahead in a drawn world: keep clear as the target does, but never at the cost of the view.

The expert keeps clear of walls, obstacles and distractors by the rule the target and the
distractors steer by (``steering.steer``, at the follower's closer margins): the law's command
when its arc keeps clear, else the clear turn rate nearest the law's. Beside an obstacle the
target went round more tightly, that nearest clear turn can swing the camera off the target for
longer than the loss rule allows. So the expert predicts ``VIEW_HORIZON`` seconds of that answer
(its wheels ramping to it within their acceleration limit, as the robot's do, and the target
driving its steered command) and, when the target would be out of the field of view for longer
than ``VIEW_BUDGET`` (the time it is already out, the predicted ticks out, and the turn back at
the horizon's end), it drives instead the clear command — any share of the law's speed down to
a turn on the spot, or, near the standoff, backing off slowly, at any turn rate — with the least
cost: the time out of view beyond the budget first, then the change from the law's command
(``choose`` says which commands come first). A round base turning on the spot sweeps nothing, so
a stopped follower always has an answer that keeps the target in view.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from deeptrack_cli.envs.steering import (
    ARC_STEP,
    FOLLOWER_CLEARANCE,
    FOLLOWER_HORIZON,
    FOLLOWER_ROBOT_CLEARANCE,
    Room,
    steer,
)

VIEW_HORIZON = 1.5  # s of predicted motion for the view
SPEED_SHARES = (1.0, 0.75, 0.5, 0.25, 0.0)  # of the law's forward speed, tried when the view is at stake
TURNS = np.linspace(-1.0, 1.0, 21)  # rad/s
VIEW_EDGE = math.radians(2.0)  # out of view is counted this far inside the field of view's edge
VIEW_BUDGET = 1.8  # s out of view a plan may spend (the default loss rule allows 2 s)
LOSS_AFTER = 2.0  # s out of view that lose the target under the default loss rule
RESCUE_AFTER = 0.5  # s out of view before the steering rule's answer is second-guessed
BUDGET_WEIGHT = 20.0  # per second out of view beyond the budget
CHANGE_WEIGHT = 1.0  # per m/s or rad/s of change from the law's command
# the clearances of the last resort before a turn on the spot, m, base centre to an obstacle's edge and to
# another robot's centre: the base is 0.18 m in radius, so 6 cm and 4 cm to spare
TIGHT_CLEARANCE = 0.24
TIGHT_ROBOT_CLEARANCE = 0.40
WAY_ON_SPEED = 0.1  # m/s, of the forward arcs that show a rescue's end pose still has a way on
BACK_SPEEDS = (-0.1, -0.2)  # m/s, the rescue's backing-off commands
BACK_BELOW = 0.3  # m/s: backing off is tried only when the law's own speed is under this (near the standoff)


@dataclass(frozen=True)
class Drive:
    """What the follower knows of itself: its pose, the velocity it drives, its limits."""

    pose: np.ndarray  # [x, y, yaw] in the room
    velocity: np.ndarray  # [v, w] it was last sent (its wheels ramp towards it)
    w_max: float  # rad/s
    accel: float  # m/s^2, per wheel rim
    half_track: float  # m, half the wheel separation


@dataclass(frozen=True)
class Scene2D:
    """What the follower keeps clear of and whom it follows, in the room's frame."""

    room: Room
    robots: list[np.ndarray]  # (2,) each, the distractors' places
    target: np.ndarray  # [x, y, yaw]
    target_velocity: tuple[float, float]  # the target's (steered) command, held over the horizon
    half_fov: float  # rad
    out_of_view: float = 0.0  # s the target has been out of the field of view until now


def paths(drive: Drive, commands: np.ndarray, horizon: float, ramp: bool = True) -> np.ndarray:
    """(C, T, 3) poses driving each command of ``commands`` (C, 2) from ``drive``'s pose.

    With ``ramp`` both wheels ramp linearly from their speeds to the command's over the same time,
    within the acceleration limit, as ``sim/robot.py`` drives them; without, each command is driven
    from the start (the arcs ``steering.arc_is_clear`` checks).
    """
    t = np.arange(1, int(round(horizon / ARC_STEP)) + 1) * ARC_STEP
    start = drive.velocity if ramp else commands
    change = commands - start
    duration = (np.abs(change[..., 0]) + np.abs(change[..., 1]) * drive.half_track) / drive.accel
    share = np.clip(t[None, :] / np.maximum(np.atleast_1d(duration)[:, None], 1e-9), 0.0, 1.0)
    v = np.reshape(start, (-1, 2))[:, :1] + change[:, :1] * share
    w = np.reshape(start, (-1, 2))[:, 1:] + change[:, 1:] * share
    yaw = drive.pose[2] + np.cumsum(w * ARC_STEP, axis=1)
    mid = yaw - w * ARC_STEP / 2  # the heading halfway through each step
    x = drive.pose[0] + np.cumsum(v * np.cos(mid) * ARC_STEP, axis=1)
    y = drive.pose[1] + np.cumsum(v * np.sin(mid) * ARC_STEP, axis=1)
    return np.stack([x, y, yaw], axis=2)


def clear(commands: np.ndarray, drive: Drive, scene: Scene2D, clearance: float = FOLLOWER_CLEARANCE,
          robot_clearance: float = FOLLOWER_ROBOT_CLEARANCE) -> np.ndarray:
    """(C,) whether each command's arc keeps the follower's clearances over its horizon, or, for a follower
    already closer than one, comes no closer (``steering.arc_is_clear``'s rule, for many arcs at once)."""
    points = paths(drive, commands, FOLLOWER_HORIZON, ramp=False)[..., :2]
    ok = keeps_clear(points, drive.pose[:2], scene, clearance, robot_clearance)
    return ok | (commands[:, 0] == 0)  # turning on the spot sweeps nothing


def keeps_clear(points: np.ndarray, here: np.ndarray, scene: Scene2D, clearance: float,
                robot_clearance: float) -> np.ndarray:
    """(...,) whether each path of ``points`` (..., T, 2) from ``here`` keeps ``clearance`` from walls and
    obstacles and ``robot_clearance`` from the distractors, or, where ``here`` is already closer to one,
    comes no closer."""
    wall_limit = min(clearance, float(scene.room.clearances(here[None, :])[0]))
    ok = (scene.room.clearances(points) >= wall_limit).all(axis=-1)
    for robot in scene.robots:
        limit = min(robot_clearance, float(np.hypot(*(here - robot))))
        ok &= (np.hypot(points[..., 0] - robot[0], points[..., 1] - robot[1]) >= limit).all(axis=-1)
    return ok


def target_path(scene: Scene2D, horizon: float) -> np.ndarray:
    """(T, 2) where the target drives its command over the horizon."""
    t = np.arange(1, int(round(horizon / ARC_STEP)) + 1) * ARC_STEP
    v, w = scene.target_velocity
    x, y, yaw0 = scene.target
    if abs(w) < 1e-6:
        return np.stack([x + v * t * math.cos(yaw0), y + v * t * math.sin(yaw0)], axis=1)
    yaw = yaw0 + w * t
    return np.stack([x + v / w * (np.sin(yaw) - math.sin(yaw0)), y - v / w * (np.cos(yaw) - math.cos(yaw0))], axis=1)


def time_out_of_view(commands: np.ndarray, drive: Drive, scene: Scene2D) -> np.ndarray:
    """(C,) seconds the target is out of view driving each command: until now, over the horizon, and
    turning back to it at the horizon's end."""
    poses = paths(drive, commands, VIEW_HORIZON)
    offset = target_path(scene, VIEW_HORIZON)[None, :, :] - poses[..., :2]
    bearing = np.arctan2(offset[..., 1], offset[..., 0]) - poses[..., 2]
    bearing = np.abs(np.arctan2(np.sin(bearing), np.cos(bearing)))
    edge = scene.half_fov - VIEW_EDGE
    back = np.clip(bearing[:, -1] - edge, 0.0, None) / drive.w_max
    return scene.out_of_view + (bearing > edge).sum(axis=1) * ARC_STEP + back


def candidates(law: np.ndarray) -> np.ndarray:
    """(C, 2) the commands tried when the view is at stake: shares of the law's speed at every turn rate, and
    backing off slowly at every turn rate (room to turn past an obstacle that stands too close)."""
    turns = np.append(TURNS, law[1])
    speeds = [law[0] * share for share in SPEED_SHARES] + (list(BACK_SPEEDS) if law[0] < BACK_BELOW else [])
    return np.array([(v, w) for v in speeds for w in turns])


def steered(law: np.ndarray, drive: Drive, scene: Scene2D) -> np.ndarray:
    """[v, w]: the steering rule's answer to the law's command, slowing down before it gives up.

    At the law's speed, or failing that at a smaller share of it, the law's turn if its arc keeps
    clear, else the clear turn nearest it; with none clear, the same at the tight clearances (an
    obstacle right ahead is then driven round closely instead of faced). With none clear at all,
    the rule's turn on the spot to the room's open side.
    """
    def rule(v: float, clearance: float = FOLLOWER_CLEARANCE,
             robot_clearance: float = FOLLOWER_ROBOT_CLEARANCE) -> np.ndarray:
        return np.array(steer(drive.pose, v, float(law[1]), scene.room, scene.robots, clearance, FOLLOWER_HORIZON,
                              robot_clearance))

    if law[0] <= 0:
        answer = rule(float(law[0]))
        # backing off with no clear way back: stop and keep turning as the law does (a turn on the spot sweeps
        # nothing), rather than the rule's turn to the open side, which faces away from the target
        return answer if answer[0] != 0 else np.array([0.0, float(law[1])])
    for clearance, robot_clearance in ((FOLLOWER_CLEARANCE, FOLLOWER_ROBOT_CLEARANCE),
                                       (TIGHT_CLEARANCE, TIGHT_ROBOT_CLEARANCE)):
        for share in SPEED_SHARES[:-1]:
            answer = rule(float(law[0]) * share, clearance, robot_clearance)
            if answer[0] != 0:
                return answer
    return answer  # a turn on the spot to the room's open side


def plan(law: np.ndarray, drive: Drive, scene: Scene2D) -> np.ndarray:
    """[v, w]: the steering rule's answer to the law's command, unless it loses the view; then the best clear
    command (the module's docstring)."""
    steered_answer = steered(law, drive, scene)
    if (scene.out_of_view < RESCUE_AFTER
            or time_out_of_view(steered_answer[None, :], drive, scene)[0] <= VIEW_BUDGET):
        return steered_answer
    return rescue(law, drive, scene)


def rescue(law: np.ndarray, drive: Drive, scene: Scene2D) -> np.ndarray:
    """The clear command that keeps the target out of view least, the law's command changed least (``choose``)."""
    commands = candidates(law)
    hidden = time_out_of_view(commands, drive, scene)
    cost = BUDGET_WEIGHT * np.clip(hidden - VIEW_BUDGET, 0.0, None) + CHANGE_WEIGHT * np.abs(commands - law).sum(axis=1)
    way_on, way_in_view = ways_on(commands, drive, scene)
    ok = clear(commands, drive, scene)
    tight = clear(commands, drive, scene, TIGHT_CLEARANCE, TIGHT_ROBOT_CLEARANCE)
    return commands[choose(cost, ok, way_on, hidden <= LOSS_AFTER, tight, way_in_view)]


def choose(cost: np.ndarray, ok: np.ndarray, way_on: np.ndarray, keeps: np.ndarray,
           tight: np.ndarray | None = None, way_in_view: np.ndarray | None = None) -> int:
    """The index of the cheapest clear command, preferring those that keep the target (out of view no
    longer than the loss rule allows) and, among those, the ones that leave a way on: a turn back that
    leaves no way on beats one that keeps a way on and loses the target. First of all come those
    whose way on keeps the target in view (``way_in_view``: backing off from an obstacle that stands
    too close, rather than turning back to face it); with ``tight`` (clear at the last resort's
    clearances), a command that keeps the target only by passing closer comes before one that loses it."""
    tight = ok if tight is None else tight
    way_in_view = np.zeros_like(ok) if way_in_view is None else way_in_view
    for allowed in (ok & way_in_view & keeps, ok & way_on & keeps, ok & keeps, tight & way_on & keeps,
                    tight & keeps, ok & way_on, ok):
        if allowed.any():
            return int(np.argmin(np.where(allowed, cost, np.inf)))
    return int(np.argmin(cost))


def ways_on(commands: np.ndarray, drive: Drive, scene: Scene2D) -> tuple[np.ndarray, np.ndarray]:
    """(C,) twice: whether, where each command ends after the view horizon, some slow forward arc keeps the
    tight clearances (a turn back to a target behind an obstacle that leaves the follower facing it,
    with no way round, is the last choice of the rescue, not the first); and whether such an arc also
    ends, a second on, with the target's place at the horizon inside the field of view."""
    ends = paths(drive, commands, VIEW_HORIZON)[:, -1, :]
    probes = np.array([(WAY_ON_SPEED, w) for w in TURNS])
    target = target_path(scene, VIEW_HORIZON)[-1]
    way_on, in_view = np.zeros(len(ends), dtype=bool), np.zeros(len(ends), dtype=bool)
    for k, end in enumerate(ends):
        ok = clear(probes, Drive(end, np.zeros(2), drive.w_max, drive.accel, drive.half_track), scene,
                   TIGHT_CLEARANCE, TIGHT_ROBOT_CLEARANCE)
        bearing = math.atan2(target[1] - end[1], target[0] - end[0]) - (end[2] + probes[:, 1] * FOLLOWER_HORIZON)
        seen = np.abs(np.arctan2(np.sin(bearing), np.cos(bearing))) < scene.half_fov - VIEW_EDGE
        way_on[k], in_view[k] = ok.any(), (ok & seen).any()
    return way_on, in_view
