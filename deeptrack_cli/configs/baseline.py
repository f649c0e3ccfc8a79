"""The learning-free baseline: the target's velocity read from its detections, on the folds of `cv`."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

from deeptrack_cli.configs.checks import require, require_seeds


@dataclass(frozen=True)
class BaselineConfig:
    """`deeptrack baseline`: nothing is trained, so each fold's figure is the baseline on that fold's pairs."""

    data: str = "data/deeptrack.h5"  # stop-and-go dataset made by `deeptrack collect`
    folds: int = 5  # folds of whole positions, cut as `deeptrack cv` cuts them
    split: str | None = None  # a split file made by `deeptrack split`; None: make one from split_seed
    split_seed: int = 0  # seed of the shuffle that cuts the positions into folds (as `cv --split-seed`)
    out: str = "runs/baseline"  # run folder, never overwritten

    def __post_init__(self) -> None:
        require_seeds(self)
        require(self.folds >= 2, f"--folds must be at least 2, got {self.folds}")

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)
