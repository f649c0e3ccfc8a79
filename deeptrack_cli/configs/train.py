"""The training stage: one model on chosen positions, and the cross-validation built on it."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

from deeptrack_cli.errors import UserInputError

PRECISIONS = ("auto", "bf16", "fp32")
OPTIMIZERS = ("sgd", "adamw")

# Each preset's training schedule: what a field left unset (None) takes. 'paper' is the
# paper's (SGD, 0.01 -> 0.0001 over 30000 iterations); 'cpu' was chosen by measurement on
# this project's 2-core machine (README, "Presets"); 'tiny' is for tests and quick runs.
PRESET_SCHEDULES: dict[str, dict[str, Any]] = {
    "paper": {"optimizer": "sgd", "lr_start": 0.01, "lr_end": 0.0001, "epochs": 1, "iterations": 30000,
              "weight_decay": 5e-4, "label_softness": 0.0},
    "cpu": {"optimizer": "adamw", "lr_start": 1e-3, "lr_end": 1e-5, "epochs": 14, "iterations": 0,
            "weight_decay": 0.01, "label_softness": 0.1},
    "tiny": {"optimizer": "sgd", "lr_start": 0.05, "lr_end": 0.005, "epochs": 20, "iterations": 0,
             "weight_decay": 5e-4, "label_softness": 0.0},
}


@dataclass(frozen=True)
class TrainConfig:
    """Everything `deeptrack train` needs; `cv` trains one of these per fold."""

    data: str = "data/deeptrack.h5"  # dataset made by `deeptrack collect`
    out: str = "runs/train"  # run folder, never overwritten unless resuming
    preset: str = "cpu"  # network preset: 'cpu' (default without a GPU) or 'paper'
    train_positions: tuple[str, ...] = ()  # positions to train on; empty: all but the validation ones
    val_positions: tuple[str, ...] = ()  # held-out positions to validate on after each epoch
    epochs: int | None = None  # passes over the training pairs (None: the preset's schedule)
    batch_size: int = 32
    lr_start: float | None = None  # learning rate of the first step ...
    lr_end: float | None = None  # ... and of the last, log-linear in between
    optimizer: str | None = None  # 'sgd' (the paper) or 'adamw'
    momentum: float = 0.9  # SGD momentum
    weight_decay: float | None = None
    mirror: bool = True  # augment with the horizontal mirror of both images (w becomes -w)
    # 0: one-hot labels; > 0: soft labels from the commanded velocity, this wide in (v, w) (None: the preset's)
    label_softness: float | None = None
    seed: int = 0
    precision: str = "auto"  # 'auto': bf16 autocast where the CPU or GPU supports it, else fp32
    threads: int = 0  # CPU threads for torch; 0: one per core
    iterations: int | None = None  # stop after this many optimizer steps in all (0: epochs decide)

    def __post_init__(self) -> None:
        if self.preset not in PRESET_SCHEDULES:
            raise UserInputError(f"unknown preset {self.preset!r}; choose one of {', '.join(PRESET_SCHEDULES)}")
        for name, value in PRESET_SCHEDULES[self.preset].items():
            if getattr(self, name) is None:
                object.__setattr__(self, name, value)  # resolved here, so config.json shows it
        if self.epochs < 1:
            raise UserInputError(f"--epochs must be at least 1, got {self.epochs}")
        if self.batch_size < 1:
            raise UserInputError(f"--batch-size must be at least 1, got {self.batch_size}")
        if not 0 < self.lr_end <= self.lr_start:
            raise UserInputError("learning rates must satisfy 0 < lr_end <= lr_start")
        if self.label_softness < 0:
            raise UserInputError(f"--label-softness must be 0 or more, got {self.label_softness}")
        if self.optimizer not in OPTIMIZERS:
            raise UserInputError(f"--optimizer {self.optimizer!r} is unknown; use one of {', '.join(OPTIMIZERS)}")
        if self.precision not in PRECISIONS:
            raise UserInputError(f"--precision {self.precision!r} is unknown; use one of {', '.join(PRECISIONS)}")
        overlap = set(self.train_positions) & set(self.val_positions)
        if overlap:
            raise UserInputError(f"positions {sorted(overlap)} are in both the training and validation sets")

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, data: dict) -> TrainConfig:
        data = dict(data)
        for key in ("train_positions", "val_positions"):
            data[key] = tuple(data.get(key, ()))
        return cls(**data)


@dataclass(frozen=True)
class CVConfig:
    """`deeptrack cv`: k models, each trained on k-1 folds and tested on the one left out."""

    folds: int = 5
    split: str | None = None  # a split file; None: make one from `split_seed`
    split_seed: int = 0
    out: str = "runs/cv"
    train: TrainConfig = dataclasses.field(default_factory=TrainConfig)

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)
