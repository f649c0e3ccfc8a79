"""A receding-horizon planner: sample command sequences, roll the follower forward, keep the cheapest.

Each tick the planner rolls out a lattice of two-command sequences (the first held
``first_seconds``, the second ``second_seconds``: at least 3 s), plus the follower law's own
command held and the last tick's choice, with the wheels ramping to each command within their
acceleration limit as the robot's do. Each rollout is scored against the predicted paths of
the target and the other robots and against the map (costs.py); the cheapest sequence's first
command is driven, and the next tick starts from it. The same planner drives the expert (its
map the room's truth, its robots the truth's tracks) and the learned follower (its map built
from its own scans, its robots its own tracks), so the gap between them is perception alone.

Everything is vectorised over the sequences, and each place is rolled out and scored once however
many sequences pass it (points.py): one tick is a few array passes over its points
(``benchmarks/planner_tick.py`` says how long, ``benchmarks/planner_answers.py`` that a change
decides the same).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from deeptrack_cli.planning.config import PlannerConfig
from deeptrack_cli.planning.costs import (
    PointCosts,
    command_costs,
    open_floor,
    point_costs,
    terminal_costs,
    terminal_reach,
    touches_target,
)
from deeptrack_cli.planning.geodesic import GeodesicField, ViewField
from deeptrack_cli.planning.points import REAL, Block, Layout, Points, TurnShape, integrate, layout, ramp
from deeptrack_cli.planning.scene import Drive, PlanScene

TURN_RATES = (-1.0, -0.5, 0.5, 1.0)  # of the turn-rate limit: the turns on the spot that sequences turn first by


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
        self.turn_backs = self.turn_sequences[:, 1, 0] < 0  # the sequences that turn first and then back off
        first = config.step_seconds * np.arange(1, int(round(config.first_seconds / config.step_seconds)) + 1)
        second = config.first_seconds + config.second_step_seconds * np.arange(
            1, int(round(config.second_seconds / config.second_step_seconds)) + 1)
        self.first_times, self.second_times = first, second
        self.times = np.concatenate([first, second])  # (T,) s after now: where the robots' paths are asked for
        self.steps = np.diff(np.concatenate([[0.0], self.times])).astype(REAL)
        self.times, self.first_times, self.second_times = (t.astype(REAL) for t in (self.times, first, second))
        self.reach = self.top_speed * float(self.times[-1]) + 0.1  # m from its place a rollout's points can be
        self._weigh()
        self.turns = self._turn_shape()
        self.layouts: dict[int, Layout] = {}  # by the number of extra sequences (the law's, the last tick's)
        self.reset()

    def _weigh(self) -> None:
        """Each point's fade and its weight (fade times step) in the first command's, the second's and the whole
        rollout's sums, as each part's times give them."""
        n1, fade = len(self.first_times), self.config.fade_seconds
        self.late_times = self.second_times - self.config.first_seconds  # s from the second command's start
        self.fades = tuple(np.exp(-times / fade) for times in
                           (self.first_times + 0.0, self.late_times + self.config.first_seconds, self.times))
        self.weights = tuple(f * s for f, s in zip(self.fades, (self.steps[:n1], self.steps[n1:], self.steps),
                                                   strict=True))

    def _turn_shape(self) -> TurnShape | None:
        if not len(self.turn_sequences):
            return None
        firsts, first_of = np.unique(self.turn_sequences[:, 0], axis=0, return_inverse=True)
        shared = int(np.count_nonzero(self.times <= self.turn_switch.min()))
        return TurnShape(firsts, first_of.reshape(-1), shared)

    def reset(self) -> None:
        self.previous: np.ndarray | None = None  # the last tick's chosen sequence
        self.field: GeodesicField | None = None  # the floor distances of the map planned on last
        self.view: ViewField | None = None  # the floor distances to the places that see the target, on that map

    def _field(self, scene: PlanScene) -> GeodesicField | None:
        """The floor distances to the target's predicted end place, on the scene's map (built once per map)."""
        if scene.map is None or scene.target is None:
            return None
        if self.field is None or self.field.map is not scene.map:
            low, high = scene.map.bounds()
            self.field = GeodesicField(scene.map, low, high, self.config.geodesic_cell,
                                       self.config.robot_radius + self.config.collision_margin)
            self.view = ViewField(self.field) if self.config.view_terminal_weight > 0 else None
        blocked = None
        if self.config.robot_block_radius > 0 and len(scene.others):
            blocked = self.field.cells_near(scene.others[:, 0], self.config.robot_block_radius)
        self.field.aim_at(scene.target[-1], terminal_reach(scene), blocked)
        if self.view is not None:
            band = self.config.view_band * scene.standoff
            self.view.aim_at(scene.target[-1], scene.standoff - band, scene.standoff + band, terminal_reach(scene))
        return self.field

    def plan(self, scene: PlanScene) -> Plan:
        """The cheapest sequence's first command for ``scene``."""
        scene = dataclasses.replace(scene, pose=np.asarray(scene.pose, REAL), velocity=np.asarray(scene.velocity, REAL),
                                    target=None if scene.target is None else np.asarray(scene.target, REAL),
                                    others=np.asarray(scene.others, REAL))
        backs = self.backs_off(scene)
        if self.config.law_first and scene.law is not None and open_floor(scene, self.reach):
            plan = self._law_in_the_open(scene, backs)
            if plan is not None:
                return plan
        sequences, layout = self._sequences(scene.law, backs)
        points = self._roll(scene, sequences, layout)
        costs = point_costs(self.config, scene, points, layout, self.reach)
        field = self._field(scene)
        cost, collides = self._lattice_costs(scene, sequences, layout, points, costs, field)
        turn_cost, turn_collides = self._turn_costs(scene, layout, points, costs, field)
        if not backs:  # a sequence that backs off is not a choice now
            cost = np.where(sequences[:, :, 0].min(axis=1) < 0, np.inf, cost)
            turn_cost = np.where(self.turn_backs, np.inf, turn_cost)
        if self.config.law_first and scene.law is not None:
            held = len(self.sequences)  # the law's command held comes first after the lattice (``_sequences``)
            if not costs.hazards(layout.lattice_index[held:held + 1])[0]:
                self.previous = sequences[held].copy()
                return Plan(sequences[held, 0].copy(), sequences[held].copy(),
                            points.poses(layout.lattice_index[held]), float(cost[held]), False)
        best = int(np.argmin(cost))
        if len(turn_cost) and turn_cost.min() < cost[best]:
            k = int(np.argmin(turn_cost))
            self.previous = None  # a turn first is not held again as a lattice sequence
            return Plan(self.turn_sequences[k, 0].copy(), self.turn_sequences[k].copy(),
                        points.poses(layout.turn_index[k]), float(turn_cost[k]), bool(turn_collides.all()))
        self.previous = sequences[best].copy()
        return Plan(sequences[best, 0].copy(), sequences[best].copy(), points.poses(layout.lattice_index[best]),
                    float(cost[best]), bool(collides.all() and turn_collides.all()))

    def backs_off(self, scene: PlanScene) -> bool:
        """Whether a sequence may back off this tick: while the target is nearer than ``back_off_below`` of the
        standoff (always without a target)."""
        if math.isinf(self.config.back_off_below) or scene.target is None:
            return True
        distance = math.hypot(float(scene.target[0, 0] - scene.pose[0]), float(scene.target[0, 1] - scene.pose[1]))
        return distance < self.config.back_off_below * scene.standoff

    def _law_in_the_open(self, scene: PlanScene, backs: bool) -> Plan | None:
        """The law's command held, when nothing but the target is near (``open_floor``) and its rollout does not
        touch the target: what ``law_first`` drives there, without scoring the lattice (its cost is not
        summed: NaN). None: the whole lattice decides."""
        held = self._held(scene.law, backs)
        poses, _ = self.rollout(scene.pose[None], scene.velocity[None], held[:1, :], self.times, self.steps)
        if touches_target(self.config, scene, poses[0, :, :2]):
            return None
        self.previous = held.copy()
        return Plan(held[0].copy(), held, poses[0], math.nan, False)

    def _sequences(self, law: np.ndarray | None, backs: bool = True) -> tuple[np.ndarray, Layout]:
        """(N, 2, 2) the lattice, then the law's command held and the last tick's choice; their points' layout."""
        extras = [seq for seq in (self._held(law, backs), self.previous) if seq is not None]
        sequences = np.concatenate([self.sequences, np.asarray(extras).reshape(-1, 2, 2)]) if extras \
            else self.sequences
        if len(extras) not in self.layouts:
            which = np.concatenate([self.first_of, len(self.firsts) + np.arange(len(extras))])
            self.layouts[len(extras)] = layout(len(self.firsts) + len(extras), which, len(self.first_times),
                                               len(self.times), self.turns)
        return sequences, self.layouts[len(extras)]

    def _roll(self, scene: PlanScene, sequences: np.ndarray, layout: Layout) -> Points:
        """Every point of the tick: each first command and each turn on the spot from the follower's place, each
        second command from its first's end, and the sequences that turn first from their turn's."""
        points = Points.empty(layout.size)
        pose, velocity = scene.pose[:, None], scene.velocity[:, None]
        commands = np.concatenate([self.firsts, sequences[len(self.sequences):, 0]]
                                  + ([] if self.turns is None else [self.turns.firsts]))
        sums = self._drive(points, layout.start, pose, velocity, commands, self.times[:, None], self.steps)
        start, n1 = points.rows(layout.start), len(self.first_times)
        end = np.take(start[:, n1 - 1], layout.which, axis=1)  # (5, N): each sequence's place and velocity
        self._drive(points, layout.late, end[:3], end[3:], sequences[:, 1], self.late_times[:, None],
                    self.steps[n1:])
        if layout.suffix is not None:
            columns = layout.firsts + self.turns.first_of
            self._roll_turns(points, layout.suffix, pose, velocity, np.take(start[3:, -1], columns, axis=1),
                             np.take(sums[:, -1], columns, axis=1))
        return points

    def _drive(self, points: Points, block: Block, pose: np.ndarray, velocity: np.ndarray, commands: np.ndarray,
               times: np.ndarray, steps: np.ndarray) -> np.ndarray:
        """Rolls ``block`` out from ``pose`` (3, 1 or columns) at ``velocity`` (2, 1 or columns) towards
        ``commands``, ``times`` (rows or more, 1) s into the ramp, ``steps`` (rows or more,) s each; returns the
        running sums (``integrate``)."""
        q = points.rows(block)
        ramp(velocity, commands, times[:block.rows], self.drive, out=q[3:])
        return integrate(pose, velocity, q[3:], steps[:block.rows], q[:3])

    def _roll_turns(self, points: Points, block: Block, pose: np.ndarray, velocity: np.ndarray, before: np.ndarray,
                    carry: np.ndarray) -> None:
        """The sequences that turn first, on from the shortest hold (their turn's velocity ``before`` and running
        sums ``carry`` there): turning until their own hold and driving their second command after (as
        ``where`` picks them)."""
        times, hold = self.times[block.first_time:, None], self.turn_switch[None]
        on = points.rows(block)
        turning = ramp(velocity, self.turn_sequences[:, 0], times, self.drive)
        at_hold = ramp(velocity, self.turn_sequences[:, 0], hold, self.drive)[:, 0]
        driving = ramp(at_hold, self.turn_sequences[:, 1], np.maximum(times - hold, 0.0), self.drive)
        np.copyto(on[3:], np.where(times <= hold, turning, driving))
        integrate(pose, before, on[3:], self.steps[block.first_time:], on[:3], carry)

    def _lattice_costs(self, scene: PlanScene, sequences: np.ndarray, layout: Layout, points: Points,
                       costs: PointCosts, field: GeodesicField | None) -> tuple[np.ndarray, np.ndarray]:
        """(N,) each lattice sequence's cost and (N,) whether it touches anything."""
        early_total, early_collision = costs.gathered(layout.early_index, self.weights[0], self.fades[0])
        late_total, late_collision = costs.part(layout.late, self.weights[1], self.fades[1])
        which = layout.which
        collision = np.maximum(early_collision[which], late_collision)
        cost = early_total[which] + late_total + self.config.collision_cost * collision \
            + command_costs(self.config, scene.velocity, sequences[:, 0])
        ends = layout.lattice_index[:, -1]
        cost += terminal_costs(self.config, scene, field, np.stack([points.x[ends], points.y[ends]], axis=-1),
                               self.view)
        cost += costs.lost(self.config, scene, layout.lattice_index, self.times, self.steps)
        return cost, (early_collision[which] > 0) | (late_collision > 0)

    def _turn_costs(self, scene: PlanScene, layout: Layout, points: Points, costs: PointCosts,
                    field: GeodesicField | None) -> tuple[np.ndarray, np.ndarray]:
        """The sequences that turn on the spot for longer than the lattice's first command before driving
        one of its second commands (beside an obstacle the way on may start with a turn of 60 degrees or
        more): (E,) their costs and (E,) whether each touches anything."""
        if layout.suffix is None:
            return np.zeros(0), np.zeros(0, dtype=bool)
        total, collision = costs.gathered(layout.turn_index, self.weights[2], self.fades[2])
        cost = total + self.config.collision_cost * collision \
            + command_costs(self.config, scene.velocity, self.turn_sequences[:, 0])
        ends = layout.turn_index[:, -1]
        cost += terminal_costs(self.config, scene, field, np.stack([points.x[ends], points.y[ends]], axis=-1),
                               self.view)
        cost += costs.lost(self.config, scene, layout.turn_index, self.times, self.steps)
        return cost, collision > 0

    def _held(self, law: np.ndarray | None, backs: bool = True) -> np.ndarray | None:
        """The law's command held for the whole horizon, within the wheels' limits (and not backing off unless
        ``backs``)."""
        if law is None:
            return None
        v = min(max(law[0], self.drive.v_min if backs else 0.0), self.drive.v_max)  # np.clip's, without its call
        w = min(max(law[1], -self.drive.w_max), self.drive.w_max)
        return np.array([[v, w], [v, w]], dtype=REAL)

    def rollout(self, pose: np.ndarray, velocity: np.ndarray, commands: np.ndarray, times: np.ndarray,
                steps: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(N, T, 3) poses and (N, T, 2) velocities ``times`` (T,) or (N, T) s after starting from ``pose`` (N or 1, 3)
        at ``velocity`` (N or 1, 2) towards ``commands`` (N, 2); ``steps`` (T,) the time each point closes.

        Both wheels ramp to a new command together, linearly, over the time the wheel with the larger
        change needs at the acceleration limit (as ``sim/robot.py`` drives them)."""
        velocities = ramp(velocity.T, commands, np.atleast_2d(times).T, self.drive)
        poses = np.empty((3, *velocities.shape[1:]), dtype=np.result_type(pose, velocities))
        integrate(pose.T, velocity.T, velocities, steps, poses)
        return poses.transpose(2, 1, 0), velocities.transpose(2, 1, 0)


def turn_first_sequences(config: PlannerConfig, drive: Drive, sequences: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(E, 2, 2) sequences that turn on the spot (at half and at the whole turn-rate limit, either way) for
    each of 1 s, 1.5 s, ... ``turn_first_longest`` s, then drive each second command of the lattice; and (E,)
    how long each turns."""
    holds = np.arange(1.0, config.turn_first_longest + 1e-9, 0.5)
    holds = holds[holds > config.first_seconds]
    rates = np.array(TURN_RATES) * drive.w_max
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
        v, w = (float(c) for c in self.velocity)
        dv, dw = float(command[0]) - v, float(command[1]) - w  # ``ramped`` in float64 scalars, value for value
        wheel = max(abs(dv - dw * self.drive.half_track), abs(dv + dw * self.drive.half_track))
        share = min(float(seconds) / max(wheel / self.drive.wheel_accel, 1e-9), 1.0)
        self.velocity = np.array([v + share * dv, w + share * dw])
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
