"""A tick's rollout points, flat: each place rolled out once, however many sequences share it.

The lattice's sequences share their first command's points (each first command is rolled out once,
then every second command from its end), and the sequences that turn first share theirs up to the
shortest hold (each turn on the spot is rolled out once, beside the first commands, then every
sequence on from there). Every point lies in one flat array per quantity (x, y, yaw, v, w), in
blocks of rows: a row is one block's points at one time, its sequences side by side (time-major,
so the rollouts' sums run down whole rows). ``Layout`` says where each sequence's
points are; the costs are computed once over the flat arrays (costs.py) and gathered per sequence.

Every value is computed as ``Planner.rollout`` and the turn-first rollout compute it, operation for
operation (the same roundings), so the planner's costs and choices are the same bit for bit.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from deeptrack_cli.planning.scene import Drive

REAL = np.float32  # the rollouts' and the costs' precision: centimetres over a few metres, at half float64's time


@dataclass(frozen=True)
class Block:
    """``rows`` x ``columns`` points from flat index ``start``, row k at the planner's time ``first_time + k``."""

    start: int
    rows: int
    columns: int
    first_time: int

    @property
    def end(self) -> int:
        return self.start + self.rows * self.columns

    def index(self) -> np.ndarray:
        """(columns, rows) the flat index of each column's points."""
        return self.start + np.arange(self.rows)[None] * self.columns + np.arange(self.columns)[:, None]


@dataclass(frozen=True)
class TurnShape:
    """The sequences that turn first: ``first_of`` (E,) which of ``firsts`` (F, 2) each turns by, its first
    ``shared`` times (those at or before the shortest hold) the same for every sequence that turns alike."""

    firsts: np.ndarray
    first_of: np.ndarray
    shared: int


@dataclass(frozen=True)
class Layout:
    """Where every point of a tick lies, for a lattice with a given number of extra sequences."""

    start: Block  # from the follower's place: each first command (the lattice's, then the extras'), each turn
    firsts: int  # the first commands (the turns on the spot are the start's later columns)
    late: Block  # each sequence's second command: rows the second command's times
    suffix: Block | None  # each turn-first sequence after the shortest hold
    which: np.ndarray  # (N,) each sequence's first command (a column of ``start``)
    time_index: np.ndarray  # (P,) each point's time (an index into ``Planner.times``)
    row_start: np.ndarray  # (R,) each row's first point
    row_length: np.ndarray  # (R,) its points
    row_time: np.ndarray  # (R,) its time index
    early_index: np.ndarray  # (M, T1) each first command's points
    lattice_index: np.ndarray  # (N, T) each sequence's points
    turn_index: np.ndarray  # (E, T) each turn-first sequence's points

    @property
    def size(self) -> int:
        return int(len(self.time_index))


def layout(firsts: int, which: np.ndarray, first_rows: int, rows: int, turns: TurnShape | None) -> Layout:
    """The layout of ``firsts`` first commands, the sequences ``which`` names the first commands of, ``first_rows``
    times of the first command out of ``rows``, and the turn-first sequences of ``turns``. The first commands
    are rolled out beside the turns on the spot, as long as those (the points after ``first_rows`` unused)."""
    start = Block(0, first_rows if turns is None else turns.shared, firsts + (0 if turns is None else
                                                                            len(turns.firsts)), 0)
    late = Block(start.end, rows - first_rows, len(which), first_rows)
    blocks = [start, late]
    suffix = None
    early_index = start.index()[:firsts, :first_rows]
    turn_index = np.zeros((0, rows), dtype=np.int64)
    if turns is not None:
        suffix = Block(late.end, rows - turns.shared, len(turns.first_of), turns.shared)
        blocks.append(suffix)
        turn_index = np.concatenate([start.index()[firsts + turns.first_of], suffix.index()], axis=1)
    row_start = np.concatenate([b.start + b.columns * np.arange(b.rows) for b in blocks])
    row_length = np.concatenate([np.full(b.rows, b.columns) for b in blocks])
    row_time = np.concatenate([b.first_time + np.arange(b.rows) for b in blocks])
    return Layout(start, firsts, late, suffix, which, np.repeat(row_time, row_length), row_start, row_length,
                  row_time, early_index, np.concatenate([early_index[which], late.index()], axis=1), turn_index)


@dataclass
class Points:
    """The flat rollout points of one tick (``Layout``): ``q`` (5, P) their x, y, yaw, v and w."""

    q: np.ndarray

    @classmethod
    def empty(cls, size: int) -> Points:
        return cls(np.empty((5, size), dtype=REAL))

    @property
    def x(self) -> np.ndarray:
        return self.q[0]

    @property
    def y(self) -> np.ndarray:
        return self.q[1]

    @property
    def yaw(self) -> np.ndarray:
        return self.q[2]

    @property
    def v(self) -> np.ndarray:
        return self.q[3]

    @property
    def w(self) -> np.ndarray:
        return self.q[4]

    def rows(self, block: Block) -> np.ndarray:
        """(5, rows, columns) a view of ``block``'s x, y, yaw, v and w."""
        return self.q[:, block.start:block.end].reshape(5, block.rows, block.columns)

    def poses(self, index: np.ndarray) -> np.ndarray:
        """(..., 3) the poses at flat ``index``."""
        return np.moveaxis(self.q[:3, index], 0, -1)


def ramp(start: np.ndarray, command: np.ndarray, times: np.ndarray, drive: Drive,
         out: np.ndarray | None = None) -> np.ndarray:
    """(2, T, N) ``planner.ramped`` time-major: (v, w) ``times`` (T, 1) or (T, N) s after the wheels begin ramping
    from ``start`` (2, N or 1) to ``command`` (N, 2)."""
    change = command.T - start
    wheel = np.maximum(np.abs(change[0] - change[1] * drive.half_track),
                       np.abs(change[0] + change[1] * drive.half_track))
    share = np.minimum(times / np.maximum(wheel / drive.wheel_accel, 1e-9), 1.0)
    return np.add(start[:, None], share * change[:, None], out=out)


def integrate(pose: np.ndarray, start: np.ndarray, velocity: np.ndarray, steps: np.ndarray, out: np.ndarray,
              carry: np.ndarray | None = None) -> np.ndarray:
    """Poses into ``out`` (3, T, N: x, y, yaw) from ``pose`` (3, N or 1) along ``velocity`` (2, T, N: v, w), the
    velocity ramping linearly inside each step (``steps`` (T,) s) from the one before (``start`` (2, N or 1)
    before the first). ``carry`` (3, N) (the running sums of x, y and turn up to the row before) goes on with
    an earlier rollout's sums; returns the running sums (3, T, N) at every row."""
    before = np.empty_like(velocity)
    before[:, 0] = start
    before[:, 1:] = velocity[:, :-1]
    moved = (before + velocity) / 2 * steps[:, None]  # (travel, turn) in each step
    sums = np.empty((3, *velocity.shape[1:]), dtype=velocity.dtype)
    _running_sum(moved[1], None if carry is None else carry[2], sums[2])
    np.add(pose[2], sums[2], out=out[2])
    heading = out[2] - moved[1] / 2
    np.cos(heading, out=sums[0])
    np.sin(heading, out=sums[1])
    np.multiply(sums[:2], moved[0], out=sums[:2])
    _running_sum(sums[:2], None if carry is None else carry[:2], sums[:2])
    np.add(pose[:2, None], sums[:2], out=out[:2])
    return sums


def _running_sum(values: np.ndarray, before: np.ndarray | None, out: np.ndarray) -> None:
    """The sums down the rows of ``values`` (..., T, N) into ``out`` (may be ``values``), added one after another
    on ``before`` (..., N) when given (so a rollout cut in two sums as one): np.cumsum's sums, row by row (a
    cumsum down the rows runs one column at a time)."""
    if before is None:
        out[..., 0, :] = values[..., 0, :]
    else:
        np.add(before, values[..., 0, :], out=out[..., 0, :])
    for row in range(1, values.shape[-2]):
        np.add(out[..., row - 1, :], values[..., row, :], out=out[..., row, :])
