"""The training stage: one model on chosen positions, and the cross-validation built on it."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

from deeptrack_cli.configs.backend import LOCAL, check_backend
from deeptrack_cli.configs.checks import require, require_choice, require_finite, require_seeds
from deeptrack_cli.configs.network import ModelConfig
from deeptrack_cli.configs.presets import HEAD_NAMES, PRESETS, get_preset, preset_config
from deeptrack_cli.configs.world import WORLDS, WorldSpec, store_world
from deeptrack_cli.errors import UserInputError
from deeptrack_cli.formats import CONTINUOUS, file_mode, mode_of, require_mode

PRECISIONS = ("auto", "bf16", "fp32")
OPTIMIZERS = ("sgd", "adamw")
LR_SHAPES = ("log-linear", "cosine")


@dataclass(frozen=True)
class TrainConfig:
    """Everything `deeptrack train` needs; `cv` trains one of these per fold."""

    data: str = "data/deeptrack.h5"  # dataset made by `deeptrack collect`
    out: str = "runs/train"  # run folder, never overwritten unless resuming
    # network and schedule preset: 'cpu', 'cpu-window', 'paper', 'quick', 'tiny', or for continuous data
    # 'follower' and 'follower-tiny', or 'detector' and 'detector-tiny' (the robot detector, on one or
    # more continuous recordings joined by commas) (None: 'cpu' for a stop-and-go dataset, 'follower' for a
    # continuous one)
    preset: str | None = None
    # positions (episodes, in a continuous dataset) to train on; empty: all but the validation ones
    train_positions: tuple[str, ...] = ()
    val_positions: tuple[str, ...] = ()  # held-out positions (episodes) to validate on after each epoch
    epochs: int | None = None  # passes over the training pairs (None: the preset's schedule)
    batch_size: int = 32  # pairs per optimizer step
    lr_start: float | None = None  # learning rate of the first step (None: the preset's)
    lr_end: float | None = None  # learning rate of the last step (None: the preset's)
    # how the rate goes from lr_start to lr_end: 'log-linear' (a constant factor a step) or 'cosine'
    # (half a cosine wave: longer near lr_start, then down to lr_end) (None: the preset's)
    lr_shape: str | None = None
    optimizer: str | None = None  # 'sgd' (the paper) or 'adamw' (None: the preset's)
    momentum: float = 0.9  # SGD momentum
    weight_decay: float | None = None  # L2 (SGD) or decoupled (AdamW) weight decay (None: the preset's)
    mirror: bool = True  # augment with the horizontal mirror of both images (w becomes -w)
    # soft labels from the commanded velocity, this wide in (v, w); 0: one-hot labels (None: the preset's)
    label_softness: float | None = None
    seed: int = 0  # seed of the initial weights, the pair order and the mirror draws
    precision: str = "auto"  # 'auto': bf16 autocast where the CPU or GPU supports it, else fp32
    threads: int = 0  # CPU threads for torch; 0: one per core
    iterations: int | None = None  # stop after this many optimizer steps in all; 0: epochs decide (None: the preset's)
    init: str | None = None  # start from this checkpoint's weights (same preset): fine-tuning, DAgger rounds
    gap_ticks: int = 5  # continuous data: a pair is two frames this many camera periods apart
    pose_weight: float = 1.0  # continuous data: weight of the target-pose loss
    velocity_weight: float = 1.0  # weight of the target-velocity loss (a velocity head on either kind of data)
    visible_weight: float = 0.3  # continuous data: weight of the target-visible loss
    class_weight: float = 0.3  # continuous data: weight of the velocity-class loss
    free_range_weight: float = 1.0  # continuous data: weight of the free-range loss (a drawn world's pairs)
    # the network's outputs instead of the preset's: on a stop-and-go dataset 'class' (the paper), 'velocity'
    # (regression; its class is the nearest one) or both; on a continuous one also 'pose', 'visible',
    # 'free_range' (how far the floor is free, bin by bin: the follower's way round obstacles)
    heads: tuple[str, ...] = ()
    # a square window cut from both frames around the target in I1, its side this fraction of the
    # frame's height, resized to the input (0: none, the band of rows resized; None: the preset's)
    window: float | None = None
    window_context: bool | None = None  # with a window: the whole band too, as three more channels (None: the preset's)
    # with a window: where in the frame each of its pixels lies, as two more channels, so the network
    # knows the window's place and size (None: the preset's)
    window_coords: bool | None = None
    # with a window: its side at least this many times the target's height in I1, up to the frame's
    # height, so a near target's step stays inside it (0: the fixed side alone; None: the preset's)
    window_fit: float | None = None
    # with a window and its coordinates: each frame cut by a window placed around the target in that
    # frame, not both by I1's, so the window need not hold the target's step (None: the preset's)
    window_per_frame: bool | None = None
    # continuous data: the network also takes where the target is expected (the follower's filter
    # prediction; in training the truth, blurred: train/hints.py), to read the expected one of
    # two look-alikes (None: the preset's)
    target_hint: bool | None = None
    # continuous data: each pair with another robot in view beside the target (within 10 degrees)
    # is taken this many times an epoch, so the rare moments a look-alike can be read instead weigh more
    crowded_repeats: int = 1
    # a detector (--preset detector): train and validate on every this-many-th frame of the recordings
    # (1: all; at 10 Hz neighbouring frames are nearly the same picture)
    frame_step: int = 1

    def __post_init__(self) -> None:
        require_finite(self)
        require_seeds(self)
        if self.preset is not None:
            get_preset(self.preset)  # an unknown name is an error naming the known ones
        require(1 <= self.gap_ticks <= 50, f"--gap-ticks {self.gap_ticks} is outside 1..50")
        unknown = [name for name in self.heads if name not in HEAD_NAMES]
        require(not unknown, f"--heads {','.join(unknown)} is unknown; use some of {', '.join(HEAD_NAMES)}")
        require(min(self.pose_weight, self.velocity_weight, self.visible_weight, self.class_weight,
                    self.free_range_weight) >= 0,
                "loss weights must not be negative")
        require(self.epochs is None or self.epochs >= 1, f"--epochs must be at least 1, got {self.epochs}")
        require(self.batch_size >= 1, f"--batch-size must be at least 1, got {self.batch_size}")
        require((self.lr_start is None or self.lr_start > 0) and (self.lr_end is None or self.lr_end > 0),
                "learning rates must be positive")
        require(self.lr_start is None or self.lr_end is None or self.lr_end <= self.lr_start,
                "learning rates must satisfy 0 < lr_end <= lr_start")
        require(0 <= self.momentum < 1, f"--momentum {self.momentum} is outside 0..1 (1 excluded)")
        require(self.weight_decay is None or self.weight_decay >= 0,
                f"--weight-decay must be 0 or more, got {self.weight_decay}")
        require(self.label_softness is None or self.label_softness >= 0,
                f"--label-softness must be 0 or more, got {self.label_softness}")
        require(self.iterations is None or self.iterations >= 0,
                f"--iterations must be 0 (epochs decide) or more, got {self.iterations}")
        require(self.lr_shape is None or self.lr_shape in LR_SHAPES,
                f"--lr-shape {self.lr_shape!r} is unknown; use one of {', '.join(LR_SHAPES)}")
        require(self.optimizer is None or self.optimizer in OPTIMIZERS,
                f"--optimizer {self.optimizer!r} is unknown; use one of {', '.join(OPTIMIZERS)}")
        require(1 <= self.frame_step <= 100, f"--frame-step {self.frame_step} is outside 1..100")
        require(1 <= self.crowded_repeats <= 100, f"--crowded-repeats {self.crowded_repeats} is outside 1..100")
        require(self.window is None or 0.0 <= self.window <= 1.0,
                f"--window {self.window} is not a fraction of the frame's height; use 0 (no window) to 1")
        require(self.window_fit is None or 0.0 <= self.window_fit <= 20.0,
                f"--window-fit {self.window_fit} is outside 0..20 (times the target's height; 0: a fixed side)")
        require_choice(self.precision, PRECISIONS, "--precision")
        require(self.threads >= 0, f"--threads must be 0 (one per core) or more, got {self.threads}")
        overlap = set(self.train_positions) & set(self.val_positions)
        require(not overlap, f"positions {sorted(overlap)} are in both the training and validation sets")

    def resolved(self, kind: str | None = None) -> TrainConfig:
        """This config with every field it leaves unset (None) taken from its preset's schedule.

        Presets are applied here, when the config is used, not when it is made, so
        ``dataclasses.replace(config, preset="paper")`` takes the paper's schedule. ``kind``:
        the dataset kind of ``data`` where the caller knows it already (else the file is asked).
        """
        preset = self.preset or default_preset(self.data, kind)
        unset = {name: value for name, value in PRESETS[preset].schedule.items() if getattr(self, name) is None}
        resolved = dataclasses.replace(self, preset=preset, **unset)
        if resolved.lr_shape is None:  # a preset that names no shape decays log-linearly
            resolved = dataclasses.replace(resolved, lr_shape=LR_SHAPES[0])
        if resolved.lr_end > resolved.lr_start:
            raise UserInputError(f"learning rates must satisfy lr_end <= lr_start; the preset {preset!r} "
                                 f"starts at {resolved.lr_start}, so set both --lr-start and --lr-end")
        return resolved

    def network_config(self, num_classes: int, kind: str | None = None) -> ModelConfig:
        """The network this config trains: its preset's, with ``--heads`` and the window options applied.

        ``kind``: the dataset kind of ``data`` where the caller knows it already (else the file is asked).
        """
        network = preset_config(self.preset or default_preset(self.data, kind), num_classes, self.heads)
        window = network.window if self.window is None else self.window
        context = network.window_context if self.window_context is None else self.window_context
        coords = network.window_coords if self.window_coords is None else self.window_coords
        if context and not window:
            raise UserInputError("--window-context needs a window: give --window a fraction of the frame's height")
        fit = network.window_fit if self.window_fit is None else self.window_fit
        per_frame = network.window_per_frame if self.window_per_frame is None else self.window_per_frame
        for name, asked in (("--window-coords", coords), ("--window-fit", fit), ("--window-per-frame", per_frame)):
            if asked and not window:
                raise UserInputError(f"{name} needs a window: give --window a fraction of the frame's height")
        if per_frame and not coords:
            raise UserInputError("--window-per-frame needs --window-coords: with a window per frame only the "
                                 "coordinates say where each was cut")
        hint = network.target_hint if self.target_hint is None else self.target_hint
        if hint:
            require_mode(self.data, CONTINUOUS, "--target-hint",
                         "a dataset of pairs has no track to expect the target from: leave --target-hint out")
        if hint and window:
            raise UserInputError(f"--target-hint and --window {window} do not go together (the hint is a band of "
                                 "the whole frame's columns); leave one out")
        return dataclasses.replace(network, window=window, window_context=context, window_coords=coords,
                                   window_fit=fit, window_per_frame=per_frame, target_hint=hint)

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


def default_preset(data: str, kind: str | None = None) -> str:
    """The preset a dataset trains by default (its mode's: 'follower' for a continuous dataset, 'cpu' for anything
    else, a stop-and-go dataset or no file yet); ``kind``: the dataset's mode where the caller knows it."""
    return (mode_of(kind) if kind else file_mode(data)).default_preset


@dataclass(frozen=True)
class CVConfig:
    """`deeptrack cv`: k models, each trained on k-1 folds and tested on the one left out."""

    folds: int = 5  # folds of whole positions
    split: str | None = None  # a split file made by `deeptrack split`; None: make one from split_seed
    split_seed: int = 0  # seed of the shuffle that cuts the positions into folds
    out: str = "runs/cv"  # run folder of the cross-validation
    jobs: int = 1  # folds trained at once, each in its own process with its share of the CPU threads
    # where the folds train: 'local' (processes here) or 'ray' (every fold a Ray task of its threads' CPUs;
    # pip install -e '.[ray]')
    backend: str = LOCAL
    # --backend ray: '' starts a Ray instance here of every core, 'auto' joins the running cluster,
    # ray://HOST:PORT a remote one
    ray_address: str = ""
    # score each held-out pair by its answer averaged with its mirrored pair's (test-time augmentation);
    # the single-view accuracy is kept beside it
    test_mirror: bool = True
    train: TrainConfig = dataclasses.field(default_factory=TrainConfig)

    def __post_init__(self) -> None:
        require_seeds(self)
        require(self.folds >= 2, f"--folds must be at least 2, got {self.folds}")
        require(self.jobs >= 1, f"--jobs must be at least 1, got {self.jobs}")
        check_backend(self.backend, self.ray_address)

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


@dataclass(frozen=True)
class SplitConfig:
    """`deeptrack split`: the dataset's positions cut into folds, written to a split file."""

    data: str = "data/deeptrack.h5"  # dataset to split
    folds: int = 5  # folds of whole positions
    seed: int = 0  # seed of the shuffle
    out: str = "splits.json"  # split file to write (its folders are created)

    def __post_init__(self) -> None:
        require_seeds(self)
        require(self.folds >= 2, f"--folds must be at least 2, got {self.folds}")

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


@dataclass(frozen=True)
class EvaluateConfig:
    """`deeptrack evaluate`: a checkpoint's figures on a dataset's positions."""

    model: str = ""  # checkpoint (weights/best.pt, weights/last.pt, or models/paper-cpu.pt)
    data: str = "data/deeptrack.h5"  # dataset to evaluate on
    positions: tuple[str, ...] = ()  # comma-separated positions (episodes, in a continuous dataset); empty: all
    json: str | None = None  # write the figures as JSON here
    gallery: str | None = None  # write the misclassified pairs as a PNG here
    confusion: str | None = None  # write the confusion matrix as a PNG here
    scatter: str | None = None  # write the answers against the truth (the commanded velocity; the heads) as a PNG here
    test_mirror: bool = True  # pair data: average each pair's answer with its mirrored pair's (test-time augmentation)
    # a robot detector (--data: one or more recordings joined by commas): today's single-target network (a
    # follower checkpoint, e.g. models/follower.pt) scored beside it on the same recordings
    network: str | None = None
    opencv: bool = True  # a robot detector: the OpenCV detector scored beside it on the same frames

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


@dataclass(frozen=True)
class ExportConfig:
    """`deeptrack export`: a checkpoint as an ONNX graph in physical units."""

    model: str = ""  # checkpoint to export (a follower's or the paper network's)
    out: str = "follower.onnx"  # ONNX file to write (its folders are created)
    overwrite: bool = False  # replace an existing --out

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


@dataclass(frozen=True)
class CombineConfig:
    """`deeptrack combine`: several pair networks as one checkpoint whose answers are averaged."""

    models: tuple[str, ...] = ()  # comma-separated pair checkpoints trained on the same classes (two or more)
    # or: comma-separated finished cross-validation folders of the same dataset and split; each fold's
    # networks become one, and Table 1 is made of their averaged answers
    runs: tuple[str, ...] = ()
    # checkpoint to write (--models; empty: models/ensemble.pt) or cross-validation folder (--runs; empty:
    # runs/cv_combined)
    out: str = ""
    overwrite: bool = False  # --models: replace an existing --out

    def __post_init__(self) -> None:
        require(not (self.models and self.runs), "--models and --runs are two ways to combine; give one of them")

    @property
    def destination(self) -> str:
        return self.out or ("runs/cv_combined" if self.runs else "models/ensemble.pt")

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


@dataclass(frozen=True)
class DaggerConfig:
    """`deeptrack dagger`: rounds in which the learned follower drives and the truth labels its states."""

    data: str = "data/follow.h5"  # the first continuous dataset (the perturbed expert's)
    out: str = "runs/dagger"  # run folder: every round's data, model and evaluation
    rounds: int = 3  # rounds after the first model
    episodes: int = 40  # episodes recorded per round, driven by the previous round's follower
    seconds: float = 30.0  # length of a recorded episode, s
    expert_share: float = 0.2  # share of a round's episodes the perturbed expert drives instead
    round_epochs: int = 6  # epochs of a round's training, from the previous round's weights
    eval_episodes: int = 20  # episodes that judge each round (seed eval_seed, never a reported one)
    eval_seconds: float = 60.0  # length of an evaluation episode, s
    eval_seed: int = 1  # the reported figures use seed 0
    eval_scenario: str = "uniform"  # the target's motion in the evaluation
    workers: int = 0  # processes for recording and evaluation; 0: one per core
    # where recording and evaluation run: 'local' (processes here) or 'ray' (Ray tasks; pip install -e '.[ray]')
    backend: str = LOCAL
    # --backend ray: '' starts a Ray instance here of --workers CPUs, 'auto' joins the running cluster,
    # ray://HOST:PORT a remote one
    ray_address: str = ""
    # the world every round records and is evaluated in (--world, --obstacles, --distractors, --distractor-look)
    world: WorldSpec = dataclasses.field(default_factory=WorldSpec)
    # instead of --world's one: every round records --episodes and is judged on --eval-episodes in each of these
    # named worlds, with their own counts (e.g. single,distracted,ambiguous,empty: one follower for every kind)
    worlds: tuple[str, ...] = ()
    train: TrainConfig = dataclasses.field(default_factory=lambda: TrainConfig(preset="follower"))

    def __post_init__(self) -> None:
        require_finite(self)
        require_seeds(self)
        require(self.rounds >= 0 and self.episodes >= 1 and self.round_epochs >= 1 and self.eval_episodes >= 1,
                "--rounds must be 0 or more; --episodes, --round-epochs, --eval-episodes at least 1")
        require(0 <= self.expert_share <= 1, f"--expert-share {self.expert_share} is outside 0..1")
        require(1.0 <= self.seconds <= 600.0, f"--seconds {self.seconds} is outside 1..600")
        require(1.0 <= self.eval_seconds <= 3600.0, f"--eval-seconds {self.eval_seconds} is outside 1..3600")
        require(self.workers >= 0, f"--workers must be 0 (all cores) or more, got {self.workers}")
        check_backend(self.backend, self.ray_address)
        for name in self.worlds:
            require_choice(name, WORLDS, "--worlds")
        require(len(set(self.worlds)) == len(self.worlds), f"--worlds {','.join(self.worlds)} names a world twice")
        require(not self.worlds or self.world == WorldSpec(),
                "--worlds and --world (or its object options) both name the rounds' world; give one of them")

    @property
    def round_worlds(self) -> tuple[WorldSpec, ...]:
        """The worlds every round records and is evaluated in."""
        return tuple(WorldSpec(name) for name in self.worlds) or (self.world,)

    def to_dict(self) -> dict[str, Any]:
        """The config as a run folder stores it; the empty world and an empty --worlds are left out, so a run
        made before there were worlds resumes."""
        data = dataclasses.asdict(self)
        if not self.worlds:
            data.pop("worlds")
        return store_world(data, self.world)
