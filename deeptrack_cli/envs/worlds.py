"""One episode's world, every kind alike: its room, obstacles, other robots, the pair's start, its relocation rule.

``build_world`` makes it from the run's ``WorldSpec``. The empty world is the fixed room, its
pair where the plan put it, and it relocates; a drawn world is drawn from the episode's room
stream ``(seed, episode, use, ROOM)`` (deeptrack_cli/streams.py), apart from the plan's and
the relocation's streams, so the start distance, standoff and the target's motion stay those of
the same episode in the empty world, and a collection's rooms are never a benchmark's.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from deeptrack_cli.configs.sim import SimConfig
from deeptrack_cli.configs.world import WorldSpec
from deeptrack_cli.envs.steering import Room
from deeptrack_cli.errors import UserInputError
from deeptrack_cli.sim.obstacles import lay_out
from deeptrack_cli.sim.room import draw_room
from deeptrack_cli.sim.scene import Layout
from deeptrack_cli.sim.world import place_relative
from deeptrack_cli.streams import ROOM, Stream, stream

START_TRIES = 2000  # draws of a start before the room is said to have none
START_CLEARANCE = 0.6  # m, from a wall or an obstacle's edge, for every robot at the start
DISTRACTOR_SPACING = 1.5  # m, a distractor starts at least this far from every other robot


@dataclass(frozen=True, eq=False)
class World:
    """What an episode runs in; plain data, so a collection draws it once and hands it to its worker."""

    layout: Layout  # what the scene builds
    room: Room  # its walls and obstacles, as the robots' steering and the planners know them
    follower_start: np.ndarray
    target_start: np.ndarray
    pilot_seeds: tuple[int, ...]  # one stream a distractor's pilot
    relocates: bool  # the pair is carried to free floor before it nears a wall (the empty world's rule)

    def __eq__(self, other: object) -> bool:
        """Field by field, the poses' arrays by their values (two builds of one episode's world are equal)."""
        if not isinstance(other, World):
            return NotImplemented
        return all(_same(getattr(self, f.name), getattr(other, f.name)) for f in dataclasses.fields(self))

    __hash__ = None  # mutable arrays inside: not a dict key


def _same(a: object, b: object) -> bool:
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        return bool(np.array_equal(a, b))
    if isinstance(a, tuple) and isinstance(b, tuple):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b, strict=True))
    if dataclasses.is_dataclass(a) and dataclasses.is_dataclass(b) and type(a) is type(b):
        return all(_same(getattr(a, f.name), getattr(b, f.name)) for f in dataclasses.fields(a))
    return a == b


def build_world(spec: WorldSpec, sim: SimConfig, seed: int, index: int, use: Stream, start_relative: np.ndarray,
                fixed_start: tuple[np.ndarray, np.ndarray]) -> World:
    """Episode ``index`` of ``use``'s world. The pair starts at ``start_relative`` (the plan's) with the target in
    view: in the empty world at ``fixed_start`` (the plan's place in the fixed room), in a drawn one where its
    room has space."""
    if spec.relocates:
        return World(Layout.fixed_room(sim.arena), Room(sim.arena.size / 2, ()), *fixed_start, (), True)
    return draw_world(spec, sim, seed, index, use, start_relative)


def draw_world(world: WorldSpec, sim: SimConfig, seed: int, index: int, use: Stream,
               start_relative: np.ndarray) -> World:
    """The drawn room of episode ``index`` of ``use``; the pair starts at ``start_relative`` with the target in
    view."""
    kind = world.kind
    rng = stream(seed, index, use, ROOM)
    look = draw_room(rng)
    obstacles = tuple(lay_out(rng, sim.arena, kind.obstacles, world.obstacle_kinds))
    room = Room(sim.arena.size / 2, tuple((o.x, o.y, o.radius) for o in obstacles))
    follower, target = _pair_start(rng, room, start_relative, index)
    distractors = _distractor_starts(rng, room, [follower, target], kind.distractors, index)
    layout = Layout(look, obstacles, tuple(distractors), kind.look == "same", int(rng.integers(2**31 - 1)))
    seeds = tuple(int(s) for s in rng.integers(0, 2**31 - 1, kind.distractors))
    return World(layout, room, follower, target, seeds, False)


def line_is_clear(room: Room, a: np.ndarray, b: np.ndarray) -> bool:
    """No obstacle stands between the points a and b (with 0.1 m to spare)."""
    return bool(room.sight_is_clear(np.asarray(a[:2], dtype=np.float64), np.asarray(b[:2], dtype=np.float64), 0.1))


def _pair_start(rng: np.random.Generator, room: Room, rel: np.ndarray, index: int) -> tuple[np.ndarray, np.ndarray]:
    for _ in range(START_TRIES):
        follower = np.array([rng.uniform(-room.half, room.half), rng.uniform(-room.half, room.half),
                             rng.uniform(-math.pi, math.pi)])
        target = place_relative(follower, rel)
        if (room.clearance(*follower[:2]) >= START_CLEARANCE and room.clearance(*target[:2]) >= START_CLEARANCE
                and line_is_clear(room, follower, target)):
            return follower, target
    raise UserInputError(f"the drawn room of episode {index} has no start for the pair after {START_TRIES} draws; "
                         "use fewer --obstacles or a nearer --start-distance")


def _distractor_starts(rng: np.random.Generator, room: Room, robots: list[np.ndarray], count: int,
                       index: int) -> list[np.ndarray]:
    placed: list[np.ndarray] = []
    for _ in range(count):
        for _ in range(START_TRIES):
            pose = np.array([rng.uniform(-room.half, room.half), rng.uniform(-room.half, room.half),
                             rng.uniform(-math.pi, math.pi)])
            if room.clearance(*pose[:2]) >= START_CLEARANCE and all(
                    math.hypot(*(pose[:2] - other[:2])) >= DISTRACTOR_SPACING for other in robots + placed):
                placed.append(pose)
                break
        else:
            raise UserInputError(f"the drawn room of episode {index} has no free start for distractor "
                                 f"{len(placed) + 1} after {START_TRIES} draws; use fewer --distractors or --obstacles")
    return placed
