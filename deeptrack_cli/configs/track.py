"""The closed-loop stage: the follower drives what a policy answers, nothing is put back."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

from deeptrack_cli.errors import UserInputError

SCENARIOS = ("classes", "uniform", "file")


@dataclass(frozen=True)
class TrackConfig:
    """Everything `deeptrack track` needs."""

    policies: tuple[str, ...] = ("oracle", "still", "visual-servo", "model")  # comma-separated policies to run
    model: str | None = None  # checkpoint for the 'model' policy
    data: str | None = None  # dataset whose scene, step and classes the loop uses (else the checkpoint's)
    scenario: str = "classes"  # 'classes', 'uniform', or 'file' (with scenario_file)
    scenario_file: str | None = None  # per-step 'v, w' lines for a scripted path
    episodes: int = 50  # episodes per policy, the same seeded ones for every policy
    steps: int = 50  # steps per episode at most
    seed: int = 0  # seed of the episodes' placements, starts and target commands
    hold_min: int = 1  # a scenario command is held for hold_min..hold_max steps
    hold_max: int = 4  # see hold_min
    distance_band: float = 0.5  # lost when the distance leaves start * (1 +- band)
    out: str = "runs/track"  # run folder (must not exist unless --resume)
    video: bool = False  # an MP4 of the follower's view for the first episode of each policy
    trajectories: int = 4  # episodes drawn in the trajectory plot
    workers: int = 0  # processes running episodes; 0: one per core

    def __post_init__(self) -> None:
        if self.steps < 1:
            raise UserInputError(f"--steps must be at least 1, got {self.steps}")
        if self.episodes < 1:
            raise UserInputError(f"--episodes must be at least 1, got {self.episodes}")
        if self.scenario not in SCENARIOS:
            raise UserInputError(f"--scenario {self.scenario!r} is unknown; use one of {', '.join(SCENARIOS)}")
        if self.scenario == "file" and not self.scenario_file:
            raise UserInputError("--scenario file needs --scenario-file with one 'v, w' a line")
        if not 1 <= self.hold_min <= self.hold_max:
            raise UserInputError("hold steps must satisfy 1 <= hold_min <= hold_max")
        if not 0 < self.distance_band < 1:
            raise UserInputError(f"--distance-band {self.distance_band} is outside (0, 1)")
        if self.workers < 0:
            raise UserInputError(f"--workers must be 0 (all cores) or more, got {self.workers}")

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)
