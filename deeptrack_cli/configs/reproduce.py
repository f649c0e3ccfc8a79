"""`deeptrack reproduce`: the paper's whole experiment, each stage reusing its command's config."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any

from deeptrack_cli.configs.collect import CollectConfig, with_image_size
from deeptrack_cli.configs.track import TrackConfig
from deeptrack_cli.configs.train import TrainConfig
from deeptrack_cli.errors import UserInputError


@dataclass(frozen=True)
class ReproduceConfig:
    """The stages' configs; paths inside are filled in under ``out`` by ``stage_configs``."""

    out: str = "runs/paper"  # run folder (created with its parents); an existing one is continued
    collect: CollectConfig = field(default_factory=CollectConfig)
    folds: int = 5  # cross-validation folds of whole positions (the paper: 5)
    split_seed: int = 0  # seed of the shuffle that cuts the positions into folds
    train: TrainConfig = field(default_factory=TrainConfig)
    track: TrackConfig = field(default_factory=TrackConfig)
    scenarios: tuple[str, ...] = ("classes", "uniform")  # closed-loop target scenarios, comma-separated
    data: str | None = None  # an existing dataset to use instead of collecting one under out

    def __post_init__(self) -> None:
        if self.folds < 2:
            raise UserInputError(f"--folds must be at least 2, got {self.folds}")
        if self.folds > self.collect.positions:
            raise UserInputError(f"--folds {self.folds} is more than the {self.collect.positions} positions")

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


def quick_config(out: str = "runs/quick") -> ReproduceConfig:
    """The same pipeline scaled down to finish in minutes on two cores."""
    base = CollectConfig(positions=8, pairs=800)
    collect = dataclasses.replace(base, sim=with_image_size(base.sim, 320, 240))
    return ReproduceConfig(out=out, collect=collect, folds=4, train=TrainConfig(epochs=8),
                           track=TrackConfig(episodes=10, steps=20))
