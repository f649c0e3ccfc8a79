"""What the one `track` session (track/session.py) asks of a mode. A finished episode is one ``.npz`` file,
written whole, so an interrupted run resumes from the episodes it has: the mode's arrays of what happened,
the episode's metrics row and what it cost."""

from __future__ import annotations

import json
import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar

import gymnasium as gym
import numpy as np

from deeptrack_cli.configs.collect import CollectConfig
from deeptrack_cli.configs.track import TrackConfig
from deeptrack_cli.envs.follow_spec import FollowSpec
from deeptrack_cli.envs.stop_and_go import StopAndGoSpec
from deeptrack_cli.files import atomic_path
from deeptrack_cli.policies.base import PolicyContext, policy_context

COST = ("seconds", "network_seconds")


def episode_path(folder: Path, policy: str, index: int) -> Path:
    return folder / "episodes" / policy / f"{index:04d}.npz"


def arrays_of(record: Any, widths: dict[str, int | None]) -> dict[str, np.ndarray]:
    """A record's per-step lists as arrays of a row ``width`` each (None: one value a step)."""
    return {name: np.asarray(getattr(record, name)).reshape(-1, width) if width else np.asarray(getattr(record, name))
            for name, width in widths.items()}


@dataclass
class Finished:
    """One policy's finished episode: the environment's record, its metrics row, and what it cost."""

    episode: Any
    row: dict
    seconds: float  # wall time of the episode
    network_seconds: float  # of which in a network


@dataclass(frozen=True)
class Column:
    """A column of the console table: a metric's mean (blank where there is none), or with ``spread`` mean ± std."""

    heading: str
    metric: str
    width: int
    digits: int
    spread: bool = False

    def cell(self, summary: dict[str, dict[str, float]]) -> str:
        mean, std = summary[self.metric]["mean"], summary[self.metric]["std"]
        if self.spread:
            return f"{mean:>{self.width - 6}.{self.digits}f}±{std:<5.{self.digits}f}"
        return f"{'' if math.isnan(mean) else f'{mean:.{self.digits}f}':>{self.width}}"


class TrackMode:
    """One mode of `track`, its world resolved once (plain data: it travels to the workers). Beside the class
    fields below a mode gives ``video_fps``; ``row(world, policy, seconds)``, the figures of the episode the
    unwrapped ``world`` has just run in ``seconds``; ``timing(finished, wall, ran)`` of every policy's finished
    episodes, ``ran`` of them run now in ``wall`` s; ``notes(timing)``, the lines under the table; and
    ``encode(episode)`` and ``decode(arrays, row)``, its record as arrays and back."""

    name: ClassVar[str]
    world_spec: ClassVar[Callable[[TrackConfig, CollectConfig], StopAndGoSpec | FollowSpec]]  # resolved once, checked
    metrics: ClassVar[tuple[str, ...]]  # the figures summarised over episodes
    csv_columns: ClassVar[tuple[str, ...]]  # track.csv's, after the policy and the episode
    name_width: ClassVar[int]  # of the table's policy column
    table: ClassVar[tuple[Column, ...]]
    plots: ClassVar[tuple[str, ...]] = ("trajectories.png",)  # what the run folder shows, as the command says
    environment_class: ClassVar[type[gym.Env]]  # made with the spec, a fresh one for each chunk of episodes

    def __init__(self, config: TrackConfig, collect: CollectConfig):
        self.config, self.collect = config, collect
        self.spec: StopAndGoSpec | FollowSpec = self.world_spec(config, collect)

    def context(self) -> PolicyContext:
        """What every policy of the run is made with; ``rollout`` sets each episode's set-point."""
        return policy_context(self.spec, self.config.model, self.config.planner, self.config.tracker,
                              detector_path=self.config.detector)

    def environment(self, render_mode: str | None) -> gym.Env:
        return self.environment_class(self.spec, render_mode)

    def sections(self) -> dict[str, Any]:
        """config.json's sections: what a resumed run must share with the run in its folder."""
        return {"track": self.config.to_dict(), "collect": self.collect.to_dict()}

    def payload_head(self) -> dict[str, Any]:
        return {}  # what track.json says of the run between its config and its summary: here nothing more

    def draw(self, folder: Path, episodes: dict[str, list]) -> None:
        """The mode's plots beyond the trajectories, from every policy's episodes."""

    @classmethod
    def save(cls, path: Path, finished: Finished) -> None:
        cost = {key: np.array(getattr(finished, key)) for key in COST}
        with atomic_path(path) as tmp, open(tmp, "wb") as handle:
            np.savez(handle, row=np.array(json.dumps(finished.row)), **cost, **cls.encode(finished.episode))

    @classmethod
    def load(cls, path: Path) -> Finished:
        with np.load(path) as data:
            row = json.loads(str(data["row"]))
            cost = (float(data.get(key, math.nan)) for key in COST)  # NaN: a continuous episode kept before its cost
            return Finished(cls.decode(data, row), row, *cost)
