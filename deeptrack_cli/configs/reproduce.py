"""`deeptrack reproduce`: the paper's whole experiment, each stage reusing its command's config."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any

from deeptrack_cli.configs.checks import require, require_choice, require_seeds
from deeptrack_cli.configs.collect import CollectConfig, continuous_collect_config, with_image_size
from deeptrack_cli.configs.track import CONTINUOUS_SCENARIOS, SCENARIOS, TrackConfig
from deeptrack_cli.configs.train import DaggerConfig, TrainConfig
from deeptrack_cli.configs.world import WORLDS

FINAL_MODELS = ("train", "folds")
FOLLOW_POLICIES = ("follower", "follower-no-ff", "expert", "pose-feedback", "copy", "visual-servo", "still")
# the harder worlds' rows: the follower, the expert (privileged ceiling), the learning-free servo, standing still
WORLD_POLICIES = ("follower", "expert", "visual-servo", "still")


@dataclass(frozen=True)
class ReproduceConfig:
    """The stages' configs; paths inside are filled in under ``out`` by ``stage_configs``."""

    out: str = "runs/paper"  # run folder (created with its parents); an existing one is continued
    collect: CollectConfig = field(default_factory=CollectConfig)
    folds: int = 5  # cross-validation folds of whole positions (the paper: 5)
    split_seed: int = 0  # seed of the shuffle that cuts the positions into folds
    # folds trained at once in cross-validation, each in its own process with its share of the threads
    # (two at a time train 1.15 times as fast as one on two cores: docs/benchmarks.md)
    cv_jobs: int = 2
    train: TrainConfig = field(default_factory=TrainConfig)
    # the model the closed loop drives: 'train', one more network trained on every position; 'folds', the
    # cross-validation's fold networks answering as one (averaged), nothing trained twice
    final_model: str = "train"
    track: TrackConfig = field(default_factory=TrackConfig)
    scenarios: tuple[str, ...] = ("classes", "uniform")  # closed-loop target scenarios, comma-separated
    data: str | None = None  # an existing dataset to use instead of collecting one under out
    # after the paper's part: continuous following (episodes, the follower and its DAgger rounds, every policy)
    follow: bool = True
    follow_collect: CollectConfig = field(default_factory=lambda: continuous_collect_config(episodes=160))
    dagger: DaggerConfig = field(default_factory=lambda: DaggerConfig(rounds=2))
    # 20 episodes of 60 s per scenario: sized so both parts fit 3 hours on two cores (the
    # benchmark, benchmarks/continuous.py, runs 50)
    follow_track: TrackConfig = field(default_factory=lambda: TrackConfig(mode="continuous", policies=FOLLOW_POLICIES,
                                                                          episodes=20))
    follow_scenarios: tuple[str, ...] = ("uniform", "circle", "figure8", "zigzag", "stop-go")  # comma-separated
    # after the scenarios: the follower in the harder worlds (docs/worlds.md), 20 episodes of 60 s each on
    # rooms no collection draws; comma-separated, empty for none
    follow_worlds: tuple[str, ...] = ("single", "distracted", "ambiguous")
    follow_world_track: TrackConfig = field(default_factory=lambda: TrackConfig(
        mode="continuous", policies=WORLD_POLICIES, episodes=20))
    # the robot detector of the worlds' detector-follower row (the detector -> the tracker -> the planner: the
    # follower that sees every robot; examples/detector_follower.sh trains one); empty leaves the row out
    follow_world_detector: str = "models/detector.pt"

    def __post_init__(self) -> None:
        require_seeds(self)
        require(self.folds >= 2, f"--folds must be at least 2, got {self.folds}")
        require(self.folds <= self.collect.positions,
                f"--folds {self.folds} is more than the {self.collect.positions} positions")
        require(self.cv_jobs >= 1, f"--cv-jobs must be at least 1, got {self.cv_jobs}")
        require_choice(self.final_model, FINAL_MODELS, "--final-model")
        # every named choice checked before the first stage runs (not after hours of collection)
        for name in self.scenarios:
            require_choice(name, tuple(s for s in SCENARIOS if s != "file"), "--scenarios", " in stop-and-go mode")
        for name in self.follow_scenarios:
            require_choice(name, tuple(s for s in CONTINUOUS_SCENARIOS if s != "file"), "--follow-scenarios")
        for name in self.follow_worlds:
            require_choice(name, tuple(WORLDS), "--follow-worlds")

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


def quick_config(out: str = "runs/quick") -> ReproduceConfig:
    """The same pipeline scaled down to under 5 minutes on the slowest two cores, sized by measurement.

    All 20 placements with 120 pairs each, rendered at 160x120 with the physics at 50 Hz (the
    physics, not the renderer, is then most of the collection; drives stay within 7 mm of the
    commanded arc), the `quick` preset's 64 px network for 18 epochs, 4 folds trained two at a
    time, and short closed-loop runs driven by the 4 folds' networks answering as one (no fifth
    network trained on the same pairs). docs/results.md, "The quick run", gives the figures behind
    each choice. The continuous-following part is left out: the quick run is the paper's experiment.
    """
    base = CollectConfig(positions=20, pairs=2400)
    sim = dataclasses.replace(with_image_size(base.sim, 160, 120), physics_hz=50)
    collect = dataclasses.replace(base, sim=sim)
    return ReproduceConfig(out=out, collect=collect, folds=4, cv_jobs=2, train=TrainConfig(preset="quick"),
                           final_model="folds",
                           track=TrackConfig(episodes=6, steps=20), follow=False)
