"""Which world an episode runs in: ``WorldSpec``, the one form every config, the environment's keywords and the
run folders carry.

``empty`` is today's world (one fixed room, the pair relocated near a wall) and stays the
default, so every figure made in it stands. The other worlds are drawn per episode from the
episode's own room stream: wall and floor textures and palettes, the light, the camera's noise
and exposure, the obstacles' layout and the distractors' paths; nothing is relocated there,
so the follower meets walls, corners and occlusions as a real room gives them.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

from deeptrack_cli.configs.checks import require, require_choice
from deeptrack_cli.configs.loader import config_from_dict

DEFAULT_OBSTACLE_KINDS = ("box", "pillar")  # what a drawn world's obstacles are, unless --obstacle-kinds says
LOOKS = ("same", "other")  # a distractor looks like the target, or has another colour or top


@dataclass(frozen=True)
class WorldKind:
    obstacles: int
    distractors: int
    look: str
    drawn_room: bool


WORLDS = {
    "empty": WorldKind(0, 0, "other", False),
    "single": WorldKind(6, 0, "other", True),
    "distracted": WorldKind(6, 2, "other", True),
    "ambiguous": WorldKind(6, 2, "same", True),
}
MAX_DISTRACTORS = 6


@dataclass(frozen=True)
class WorldSpec:
    """A named world; the object options override the world's counts. ``envs.worlds.build_world`` makes an
    episode's ``World`` from it."""

    # empty (one fixed room), single (a room drawn per episode, or per position of a stop-and-go collection, with
    # obstacles), distracted (and two robots that look different), ambiguous (and two look-alikes of the target)
    world: str = "empty"
    obstacles: int | None = None  # static obstacles in the room, of --obstacle-kinds (default: the world's)
    distractors: int | None = None  # other robots driving their own paths (default: the world's)
    distractor_look: str | None = None  # 'same' (the target's model and colour) or 'other' (default: the world's)
    # the kinds each obstacle is drawn from, one picked per obstacle from the room stream (docs/worlds.md)
    obstacle_kinds: tuple[str, ...] = DEFAULT_OBSTACLE_KINDS

    def __post_init__(self) -> None:
        require_choice(self.world, WORLDS, "--world")
        require(self.obstacles is None or self.obstacles >= 0, f"--obstacles must be 0 or more, got {self.obstacles}")
        require(self.distractors is None or 0 <= self.distractors <= MAX_DISTRACTORS,
                f"--distractors must be 0..{MAX_DISTRACTORS}, got {self.distractors}")
        if self.distractor_look is not None:
            require_choice(self.distractor_look, LOOKS, "--distractor-look")
        self._check_obstacle_kinds()

    def _check_obstacle_kinds(self) -> None:
        """The kinds' names are checked against the registered kinds where they are drawn (``sim/obstacles.py``)."""
        kinds = ",".join(self.obstacle_kinds)
        require(len(self.obstacle_kinds) > 0, "--obstacle-kinds names no kind; name one or more, e.g. box,pillar,table")
        require(len(set(self.obstacle_kinds)) == len(self.obstacle_kinds),
                f"--obstacle-kinds {kinds} names a kind twice; name each once")
        require(self.obstacle_kinds == DEFAULT_OBSTACLE_KINDS or self.kind.obstacles > 0,
                f"--obstacle-kinds {kinds} draws nothing in a world without obstacles; give --obstacles N or a "
                "world with obstacles (single, distracted, ambiguous)")

    @property
    def kind(self) -> WorldKind:
        base = WORLDS[self.world]
        return WorldKind(base.obstacles if self.obstacles is None else self.obstacles,
                         base.distractors if self.distractors is None else self.distractors,
                         base.look if self.distractor_look is None else self.distractor_look,
                         base.drawn_room or bool(self.obstacles) or bool(self.distractors))

    @property
    def relocates(self) -> bool:
        """The world's relocation rule: the empty one (the fixed room, no objects) carries the pair to free floor
        before it nears a wall, so its room is endless; a drawn room keeps its walls, nothing is moved."""
        kind = self.kind
        return not kind.drawn_room and kind.obstacles == 0 and kind.distractors == 0

    @classmethod
    def of(cls, value: WorldSpec | str | dict[str, Any]) -> WorldSpec:
        """A world from its name (``"single"``), its stored form (``{"world": "single", "obstacles": 3}``) or
        itself: what the environment's ``world`` keyword takes."""
        if isinstance(value, cls):
            return value
        if isinstance(value, str):
            return cls(value)
        return config_from_dict(cls, value, "the world")

    def describe(self) -> str:
        """One line for `info`, e.g. 'ambiguous: a drawn room, 6 obstacles, 2 distractors that look like the target'."""
        if self.relocates:
            return "empty"
        kind = self.kind
        look = "look like the target" if kind.look == "same" else "look different"
        robots = f", {kind.distractors} distractors that {look}" if kind.distractors else ""
        kinds = "" if self.obstacle_kinds == DEFAULT_OBSTACLE_KINDS else f" ({', '.join(self.obstacle_kinds)})"
        return f"{self.world}: a drawn room, {kind.obstacles} obstacles{kinds}{robots}"

    def stored(self) -> dict[str, Any]:
        """Its stored form: the default obstacle kinds are left out, so a world's files and fingerprints stay
        those made before there were kinds to choose."""
        data = dataclasses.asdict(self)
        if self.obstacle_kinds == DEFAULT_OBSTACLE_KINDS:
            del data["obstacle_kinds"]
        return data


def store_world(data: dict[str, Any], world: WorldSpec) -> dict[str, Any]:
    """A stage config's stored form ``data`` with its world; the default world is left out, so the files,
    fingerprints and run folders of the empty world stay those made before there were worlds."""
    data = dict(data)
    if world == WorldSpec():
        data.pop("world", None)
    else:
        data["world"] = world.stored()
    return data


def stored_world(config: dict[str, Any]) -> WorldSpec:
    """The world a stored stage config (a dataset's, a run folder's) names; the empty one when it names none."""
    return WorldSpec.of(config.get("world", {}))


WORLD_FIELDS = ("obstacles", "distractors", "distractor_look")  # the object options, once flat beside ``world``


def fold_world(data: dict[str, Any]) -> dict[str, Any]:
    """A stored config whose world is written the older, flat way (``"world": "single"``, ``"obstacles": 3`` beside
    it, as `track`'s config.json and the environment's keywords had it) with its world in the one form."""
    flat = {key: data[key] for key in WORLD_FIELDS if key in data}
    if not isinstance(data.get("world", {}), str) and not flat:
        return data
    data = {key: value for key, value in data.items() if key not in WORLD_FIELDS}
    name = data.pop("world", "empty")
    data["world"] = {"world": name, **flat} if isinstance(name, str) else {**name, **flat}
    return data
