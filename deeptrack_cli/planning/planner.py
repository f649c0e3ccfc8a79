"""A receding-horizon planner: sample command sequences, roll the follower forward, keep the cheapest.

Each tick the planner rolls out a lattice of two-command sequences (the first held
``first_seconds``, the second ``second_seconds``: at least 3 s), plus the follower law's own
command held and the last tick's choice, with the wheels ramping to each command within their
acceleration limit as the robot's do. Each rollout is scored against the predicted paths of
the target and the other robots and against the map (costs.py); the cheapest sequence's first
command is driven, and the next tick starts from it. The same planner drives the expert (its
map the room's truth, its robots the truth's tracks) and the learned follower (its map built
from its own scans, its robots its own tracks), so the gap between them is perception alone.

Everything is vectorised over the sequences: one tick is a few array passes over
(sequences x steps) points (``benchmarks/planner_tick.py`` says how long).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from deeptrack_cli.planning.config import PlannerConfig
from deeptrack_cli.planning.costs import command_costs, lost_costs, path_costs, terminal_costs
from deeptrack_cli.planning.geodesic import GeodesicField
from deeptrack_cli.planning.scene import Drive, PlanScene

REAL = np.float32  # the rollouts' and the costs' precision: centimetres over a few metres, at half float64's time


@dataclass(frozen=True)
class Plan:
    """The planner's answer: the command to drive now and the rollout it came from."""

    command: np.ndarray  # (2,) (v, w)
    sequence: np.ndarray  # (2, 2) the chosen sequence's two commands
    path: np.ndarray  # (T, 3) the follower's predicted poses along it
    cost: float
    collides: bool  # every sequence touched something: the cheapest was driven all the same


def lattice(config: PlannerConfig, drive: Drive) -> np.ndarray:
    """(N, 2, 2) every sequence of a first and a second command the planner samples."""
    def commands(speeds: int, turns: int) -> np.ndarray:
        forward = np.linspace(0.0, drive.v_max, max(speeds - 1, 1)) if speeds > 1 else np.zeros(1)
        v = np.unique(np.concatenate([[drive.v_min] if speeds > 1 and drive.v_min < 0 else [], forward]))
        w = np.linspace(-drive.w_max, drive.w_max, turns) if turns > 1 else np.zeros(1)
        return np.stack(np.meshgrid(v, w, indexing="ij"), axis=-1).reshape(-1, 2)

    first = commands(config.first_speeds, config.first_turns)
    second = commands(config.second_speeds, config.second_turns)
    return np.stack([np.repeat(first, len(second), axis=0), np.tile(second, (len(first), 1))], axis=1)


class Planner:
    def __init__(self, drive: Drive, config: PlannerConfig = PlannerConfig()):
        self.drive, self.config = drive, config
        self.top_speed = max(drive.v_max, -drive.v_min)  # m/s: how far from its place a rollout can reach
        self.sequences = lattice(config, drive)
        # the lattice repeats each first command once for every second one (``lattice``)
        self.firsts = self.sequences[::len(np.unique(self.sequences[:, 1], axis=0)), 0]
        self.first_of = np.repeat(np.arange(len(self.firsts)), len(self.sequences) // len(self.firsts))
        self.turn_sequences, self.turn_switch = turn_first_sequences(config, drive, self.sequences)
        self.sequences, self.firsts = self.sequences.astype(REAL), self.firsts.astype(REAL)
        self.turn_sequences, self.turn_switch = self.turn_sequences.astype(REAL), self.turn_switch.astype(REAL)
        first = config.step_seconds * np.arange(1, int(round(config.first_seconds / config.step_seconds)) + 1)
        second = config.first_seconds + config.second_step_seconds * np.arange(
            1, int(round(config.second_seconds / config.second_step_seconds)) + 1)
        self.first_times, self.second_times = first, second
        self.times = np.concatenate([first, second])  # (T,) s after now: where the robots' paths are asked for
        self.steps = np.diff(np.concatenate([[0.0], self.times])).astype(REAL)
        self.times, self.first_times, self.second_times = (t.astype(REAL) for t in (self.times, first, second))
        self.reset()

    def reset(self) -> None:
        self.previous: np.ndarray | None = None  # the last tick's chosen sequence
        self.field: GeodesicField | None = None  # the floor distances of the map planned on last

    def _field(self, scene: PlanScene) -> GeodesicField | None:
        """The floor distances to the target's predicted end place, on the scene's map (built once per map)."""
        if scene.map is None or scene.target is None:
            return None
        if self.field is None or self.field.map is not scene.map:
            low, high = scene.map.bounds()
            self.field = GeodesicField(scene.map, low, high, self.config.geodesic_cell,
                                       self.config.robot_radius + self.config.collision_margin)
        self.field.aim_at(scene.target[-1])
        return self.field

    def plan(self, scene: PlanScene) -> Plan:
        """The cheapest sequence's first command for ``scene``."""
        scene = dataclasses.replace(scene, pose=np.asarray(scene.pose, REAL), velocity=np.asarray(scene.velocity, REAL),
                                    target=None if scene.target is None else np.asarray(scene.target, REAL),
                                    others=np.asarray(scene.others, REAL))
        extras = [seq for seq in (self._held(scene.law), self.previous) if seq is not None]
        sequences = np.concatenate([self.sequences, np.asarray(extras).reshape(-1, 2, 2)]) if extras \
            else self.sequences
        velocity = scene.velocity
        firsts = np.concatenate([self.firsts, sequences[len(self.sequences):, 0]])
        which = np.concatenate([self.first_of, len(self.firsts) + np.arange(len(extras))])
        n1 = len(self.first_times)
        early = self._part(scene, self.first_times, self.steps[:n1], scene.pose[None], velocity[None], firsts,
                           slice(0, n1))
        end_pose, end_velocity = early[1][which, -1], early[2][which, -1]
        late = self._part(scene, self.second_times - self.config.first_seconds, self.steps[n1:], end_pose,
                          end_velocity, sequences[:, 1], slice(n1, None), offset=self.config.first_seconds)
        whole = early[0].take(which) + late[0]
        cost = whole.value(self.config) + command_costs(self.config, velocity, sequences[:, 0])
        cost += terminal_costs(self.config, scene, self._field(scene), late[1][:, -1, :2])
        cost += lost_costs(self.config, scene, self.times, self.steps, whole.out)
        turns, turn_cost, turn_paths, turn_collides = self._turn_first(scene, velocity)
        best = int(np.argmin(cost))
        if len(turns) and turn_cost.min() < cost[best]:
            k = int(np.argmin(turn_cost))
            self.previous = None  # a turn first is not held again as a lattice sequence
            return Plan(turns[k, 0].copy(), turns[k].copy(), turn_paths[k], float(turn_cost[k]),
                        bool(turn_collides.all()))
        self.previous = sequences[best].copy()
        path = np.concatenate([early[1][which[best]], late[1][best]])
        collides = (early[0].collision[which] > 0) | (late[0].collision > 0)
        return Plan(sequences[best, 0].copy(), sequences[best].copy(), path, float(cost[best]),
                    bool(collides.all() and turn_collides.all()))

    def _turn_first(self, scene: PlanScene, velocity: np.ndarray):
        """The sequences that turn on the spot for longer than the lattice's first command before driving
        one of its second commands (beside an obstacle the way on may start with a turn of 60 degrees or
        more): their sequences (E, 2, 2), costs, paths (E, T, 3) and whether each touches anything."""
        if not len(self.turn_sequences):
            return self.turn_sequences, np.zeros(0), np.zeros((0, len(self.times), 3)), np.zeros(0, dtype=bool)
        poses, velocities = self.switched_rollout(scene.pose, velocity, self.turn_sequences, self.turn_switch)
        cost = path_costs(self.config, scene, self.times, self.steps, poses, velocities, scene.target, scene.others,
                          self.top_speed)
        total = cost.value(self.config) + command_costs(self.config, velocity, self.turn_sequences[:, 0])
        total += terminal_costs(self.config, scene, self._field(scene), poses[:, -1, :2])
        total += lost_costs(self.config, scene, self.times, self.steps, cost.out)
        return self.turn_sequences, total, poses, cost.collision > 0

    def switched_rollout(self, pose: np.ndarray, velocity: np.ndarray, sequences: np.ndarray,
                         switch: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(E, T, 3) poses and (E, T, 2) velocities at ``self.times`` of sequences whose first command is held
        ``switch`` (E,) s each, from ``pose`` (3,) at ``velocity`` (2,)."""
        first = ramped(velocity[None], sequences[:, 0], self.times, self.drive)
        at_switch = ramped(velocity[None], sequences[:, 0], switch[:, None], self.drive)[:, 0]
        second = ramped(at_switch, sequences[:, 1], np.maximum(self.times[None] - switch[:, None], 0.0), self.drive)
        velocities = np.where((self.times[None] <= switch[:, None])[..., None], first, second)
        return self._integrate(np.broadcast_to(pose, (len(sequences), 3)), velocity[None], velocities, self.steps)

    def _part(self, scene: PlanScene, times: np.ndarray, steps: np.ndarray, pose: np.ndarray, velocity: np.ndarray,
              commands: np.ndarray, points: slice, offset: float = 0.0):
        """One command of every rollout: (its cost, poses (N, T, 3), velocities (N, T, 2)), from ``pose`` (N or 1, 3)
        driving ``velocity`` (N or 1, 2), ``times`` counted from the command's start."""
        poses, velocities = self.rollout(pose, velocity, commands, times, steps)
        target = None if scene.target is None else scene.target[points]
        others = scene.others[:, points] if len(scene.others) else scene.others
        cost = path_costs(self.config, scene, times + offset, steps, poses, velocities, target, others, self.top_speed)
        return cost, poses, velocities

    def _held(self, law: np.ndarray | None) -> np.ndarray | None:
        if law is None:
            return None
        law = np.array([np.clip(law[0], self.drive.v_min, self.drive.v_max),
                        np.clip(law[1], -self.drive.w_max, self.drive.w_max)], dtype=REAL)
        return np.stack([law, law])

    def rollout(self, pose: np.ndarray, velocity: np.ndarray, commands: np.ndarray, times: np.ndarray,
                steps: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(N, T, 3) poses and (N, T, 2) velocities ``times`` s after starting from ``pose`` (N or 1, 3) at
        ``velocity`` (N or 1, 2) towards ``commands`` (N, 2); ``steps`` (T,) the time each point closes.

        Both wheels ramp to a new command together, linearly, over the time the wheel with the larger
        change needs at the acceleration limit (as ``sim/robot.py`` drives them)."""
        return self._integrate(pose, velocity, ramped(velocity, commands, times, self.drive), steps)

    @staticmethod
    def _integrate(pose: np.ndarray, velocity: np.ndarray, velocities: np.ndarray,
                   steps: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Poses (N, T, 3) from ``pose`` (N or 1, 3) along ``velocities`` (N, T, 2), the velocity ramping linearly
        inside each step from the one before (``velocity`` (N or 1, 2) before the first)."""
        start = np.broadcast_to(velocity[:, None, :], (len(velocities), 1, 2))
        mean = (np.concatenate([start, velocities[:, :-1]], axis=1) + velocities) / 2  # linear inside a step
        turn = mean[..., 1] * steps
        yaw = pose[:, 2:3] + np.cumsum(turn, axis=1)
        heading = yaw - turn / 2  # the heading at the step's middle
        travel = mean[..., 0] * steps
        x = pose[:, 0:1] + np.cumsum(travel * np.cos(heading), axis=1)
        y = pose[:, 1:2] + np.cumsum(travel * np.sin(heading), axis=1)
        return np.stack([x, y, yaw], axis=-1), velocities


def turn_first_sequences(config: PlannerConfig, drive: Drive, sequences: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(E, 2, 2) sequences that turn on the spot (at half and at the whole turn-rate limit, either way) for
    each of 1 s, 1.5 s, ... ``turn_first_longest`` s, then drive each second command of the lattice; and (E,)
    how long each turns."""
    holds = np.arange(1.0, config.turn_first_longest + 1e-9, 0.5)
    holds = holds[holds > config.first_seconds]
    rates = np.array([-1.0, -0.5, 0.5, 1.0]) * drive.w_max
    seconds = np.unique(sequences[:, 1], axis=0)
    first = np.stack([np.zeros_like(rates), rates], axis=-1)
    combos = [(f, s2, hold) for hold in holds for f in first for s2 in seconds]
    if not combos:
        return np.zeros((0, 2, 2)), np.zeros(0)
    return np.array([[f, s2] for f, s2, _ in combos]), np.array([hold for *_, hold in combos])


class Wheels:
    """What the follower's wheels drive now, from the commands it sent: each ramps as the robot's do.

    The command sent last is not the speed driven (the wheels take up to 0.7 s to reach it), and a
    rollout that starts from the command brakes too late beside an obstacle; the robot's odometry
    would tell it, and so does the same ramp the rollouts use."""

    def __init__(self, drive: Drive):
        self.drive = drive
        self.reset()

    def reset(self) -> None:
        self.velocity = np.zeros(2)  # (v, w): the robots start at rest

    def advance(self, command: np.ndarray, seconds: float) -> np.ndarray:
        """The velocity after ramping ``seconds`` towards ``command`` (the command sent for the last tick)."""
        command = np.asarray(command, dtype=np.float64)
        self.velocity = ramped(self.velocity[None], command[None], np.array([seconds]), self.drive)[0, 0]
        return self.velocity


def ramped(start: np.ndarray, command: np.ndarray, times: np.ndarray, drive: Drive) -> np.ndarray:
    """(N, T, 2) the velocity ``times`` (T,) or (N, T) s after the wheels begin ramping from ``start`` (N or 1, 2)
    to ``command`` (N, 2)."""
    change = command - start
    wheel_change = np.maximum(np.abs(change[:, 0] - change[:, 1] * drive.half_track),
                              np.abs(change[:, 0] + change[:, 1] * drive.half_track))
    duration = np.maximum(wheel_change / drive.wheel_accel, 1e-9)
    share = np.minimum(np.atleast_2d(times) / duration[:, None], 1.0)
    return start[:, None, :] + share[..., None] * change[:, None, :]


def turn_path(position: np.ndarray, heading: float, speed: float, turn_rate: float, times: np.ndarray,
              fade_seconds: float = math.inf) -> np.ndarray:
    """(T, 2) a robot's predicted places ``times`` s ahead driving ``speed`` on a turn at ``turn_rate`` that fades
    as exp(-t / fade_seconds) (a robot seldom circles for long), from ``position`` with ``heading`` (map frame)."""
    fine = np.linspace(0.0, float(times[-1]), int(math.ceil(times[-1] / 0.05)) + 1)
    rate = turn_rate * np.exp(-fine / fade_seconds) if math.isfinite(fade_seconds) else np.full_like(fine, turn_rate)
    steps = np.diff(fine)
    yaw = heading + np.concatenate([[0.0], np.cumsum((rate[:-1] + rate[1:]) / 2 * steps)])
    mid = (yaw[:-1] + yaw[1:]) / 2
    x = position[0] + np.concatenate([[0.0], np.cumsum(speed * np.cos(mid) * steps)])
    y = position[1] + np.concatenate([[0.0], np.cumsum(speed * np.sin(mid) * steps)])
    return np.stack([np.interp(times, fine, x), np.interp(times, fine, y)], axis=-1)
