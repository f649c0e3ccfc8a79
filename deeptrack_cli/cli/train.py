"""`deeptrack split`, `train`, `cv` and `evaluate`: thin wrappers over deeptrack_cli.train."""

from __future__ import annotations

import time
from pathlib import Path

import typer

from deeptrack_cli.cli.common import ProgressReporter, user_errors
from deeptrack_cli.cli.options import ConfigSource, config_command, field_options
from deeptrack_cli.configs.presets import is_detector_preset
from deeptrack_cli.configs.train import CVConfig, DaggerConfig, EvaluateConfig, SplitConfig, TrainConfig
from deeptrack_cli.configs.world import WorldSpec
from deeptrack_cli.data.split import load_split, split_payload
from deeptrack_cli.errors import UserInputError
from deeptrack_cli.files import write_json
from deeptrack_cli.paths import check_outputs
from deeptrack_cli.ray_head import start_early
from deeptrack_cli.train import distributed
from deeptrack_cli.train.kinds import DatasetKind, dataset_kind
from deeptrack_cli.train.launch import launch_ranks

# torch is imported inside the commands that need it: `collect` workers re-import this
# module when they start, and should not pay for torch.

# cv chooses each fold's positions and run folder itself
TRAIN_OPTIONS = field_options(TrainConfig)
CV_OPTIONS = field_options(CVConfig) + field_options(TrainConfig, prefix=("train",),
                                                     skip=("train.out", "train.train_positions", "train.val_positions"))

QUIET_RANK_GRACE_SECONDS = 2.0  # a refused rank other than 0 waits this long before it exits

DAGGER_OPTIONS = field_options(DaggerConfig) + field_options(WorldSpec, prefix=("world",)) + field_options(
    TrainConfig, prefix=("train",), skip=("train.data", "train.out", "train.train_positions", "train.val_positions",
                                          "train.init", "train.epochs"))


@config_command(SplitConfig, "split", field_options(SplitConfig))
def split_command(source: ConfigSource) -> None:
    """Cut the dataset's positions into folds and write them to a split file."""
    with user_errors():
        config = source.build()
        check_outputs({"--out": config.out}, {"--data": config.data})
        kind = dataset_kind(config.data)
        with kind.open(config.data) as handle:
            payload = split_payload(kind.groups(handle), config.folds, config.seed, config.data,
                                    kind.fingerprint(handle))
        write_json(config.out, payload)
    for k, fold in enumerate(payload["folds"], start=1):
        typer.echo(f"fold {k}: {kind.unit}s {', '.join(fold)}")
    typer.echo(f"wrote {config.out}")


class StageProgress:
    """One bar on stderr for decoding, then training (epoch, loss and pairs, or a detector's frames, a second)."""

    def __init__(self, unit: str = "pairs") -> None:
        self.reporter = ProgressReporter("decode", unit)
        self.stage = "decode"

    def __enter__(self) -> StageProgress:
        self.reporter.__enter__()
        return self

    def __exit__(self, *exc: object) -> None:
        self.reporter.__exit__(*exc)

    def _enter(self, stage: str, description: str) -> None:
        if stage != self.stage:
            self.stage, self.reporter.start = stage, None
        self.reporter.progress.update(self.reporter.task, description=description)

    def decode(self, done: int, total: int) -> None:
        self._enter("decode", "decode")
        self.reporter(done, total)

    def fold(self, k: int, n: int) -> None:
        self._enter(f"fold {k}", f"fold {k}/{n}")

    def train(self, done: int, total: int, epoch: int = 0, loss: float = 0.0, rate: float = 0.0, **_) -> None:
        prefix = self.stage if self.stage.startswith("fold") else "train"
        self._enter(prefix, f"{prefix} epoch {epoch} loss {loss:.3f}" if epoch else f"{prefix} (folds in parallel)")
        self.reporter(done, total)
        self.reporter.progress.update(self.reporter.task, rate=rate)


@config_command(TrainConfig, "train", TRAIN_OPTIONS)
def train_command(
    source: ConfigSource,
    split: Path | None = typer.Option(None, help="Split file: validate on --fold of it, train on the rest."),
    fold: int = typer.Option(1, help="With --split: the fold held out (1-based)."),
    resume: bool = typer.Option(False, help="Continue the run in --out from weights/last.pt."),
    nproc: int = typer.Option(1, help="Train data-parallel in this many processes on this machine: torchrun "
                                      "--standalone started for you (gloo on the CPU, nccl on CUDA), after the "
                                      "checks every rank makes."),
) -> None:
    """Train one model; writes config.json, results.csv, weights/best.pt and last.pt, curves.png (and
    velocity_scatter.png, answered against commanded velocity, where positions are held out)."""
    # torch: only when the command runs
    from deeptrack_cli.train.session import train_model

    if not distributed.is_main():  # under torchrun rank 0 alone prints
        return _train_quietly(source, split, fold, resume)
    with user_errors():
        config = source.build()
    if is_detector_preset(config.preset):
        return _train_detector(config, resume, split, nproc)
    if nproc != 1:
        return _launch(source, split, fold, resume, nproc)
    with user_errors():
        config, kind = _fold_config(source, split, fold)
        with StageProgress() as bar:
            result = train_model(config, resume=resume, on_decode=bar.decode, on_progress=bar.train, kind=kind)
    typer.echo(kind.train_summary(result))
    typer.echo(f"run folder {result.folder}")


def _train_detector(config: TrainConfig, resume: bool, split: Path | None, nproc: int) -> None:
    """`train --preset detector`: the robot detector on one or more recordings' robot labels."""
    # torch: only when the command runs
    from deeptrack_cli.train.detector import train_detector, train_summary

    with user_errors():
        if split is not None:
            raise UserInputError("--split applies to a pair network or a follower; a detector holds out the "
                                 "episodes named by --val-positions (in every recording)")
        if nproc != 1:
            raise UserInputError("--nproc applies to a pair network or a follower; a detector trains in one process "
                                 "(leave --nproc out)")
        with StageProgress("frames") as bar:
            result = train_detector(config, resume=resume, on_decode=bar.decode, on_progress=bar.train)
    typer.echo(train_summary(result))
    typer.echo(f"run folder {result.folder}")


def _launch(source: ConfigSource, split: Path | None, fold: int, resume: bool, nproc: int) -> None:
    """`train --nproc N`: the ranks started under torchrun once the config has passed their checks."""
    with user_errors():
        config, kind = _fold_config(source, split, fold)
        code = launch_ranks(config, nproc, resume, kind)
    raise typer.Exit(code)


def _fold_config(source: ConfigSource, split: Path | None, fold: int) -> tuple[TrainConfig, DatasetKind]:
    """The training config and the data's kind; with --split, fold ``fold`` held out, the others trained on."""
    config = source.build()
    kind = dataset_kind(config.data)
    if split is None:
        return config, kind
    with kind.open(config.data) as handle:
        folds = load_split(split, kind.fingerprint(handle), kind.groups(handle))["folds"]
    if not 1 <= fold <= len(folds):
        raise UserInputError(f"--fold {fold} is outside 1..{len(folds)} of {split}")
    return source.build(val_positions=list(folds[fold - 1]),
                        train_positions=[p for k, f in enumerate(folds) if k != fold - 1 for p in f]), kind


def _train_quietly(source: ConfigSource, split: Path | None, fold: int, resume: bool) -> None:
    """A rank other than 0 under torchrun: the same training, no output; bad input exits 2 silently
    (rank 0 says why)."""
    # torch: only when the command runs
    from deeptrack_cli.train.session import train_model

    try:
        config, kind = _fold_config(source, split, fold)
        train_model(config, resume=resume, kind=kind)
    except UserInputError:
        time.sleep(QUIET_RANK_GRACE_SECONDS)  # torchrun stops every rank once one exits: let rank 0 speak first
        raise typer.Exit(2) from None


@config_command(CVConfig, "cv", CV_OPTIONS)
def cv_command(
    source: ConfigSource,
    resume: bool = typer.Option(False, help="Continue an interrupted run in --out at the fold it stopped in."),
) -> None:
    """k-fold cross-validation over whole positions (the paper's Table 1), or whole episodes of a continuous file."""
    with user_errors():
        config = source.build()
        start_early(config.backend, config.ray_address, 0)  # before the imports, to overlap them
        # torch: only when the command runs
        from deeptrack_cli.train.cross_validation import cross_validate

        kind = dataset_kind(config.train.data)
        with StageProgress() as bar:
            result = cross_validate(config, resume=resume, on_decode=bar.decode, on_fold=bar.fold,
                                    on_progress=bar.train, kind=kind)
    typer.echo(kind.format_cv(result))


@config_command(EvaluateConfig, "evaluate", field_options(EvaluateConfig))
def evaluate_command(source: ConfigSource) -> None:
    """Accuracy, confusion matrix and per-class precision/recall of a checkpoint on a dataset."""
    with user_errors():
        config = source.build()
        if not config.model:
            raise UserInputError("--model is missing; pass a checkpoint, e.g. --model models/paper-cpu.pt")
        if is_detector_checkpoint(config.model):
            return _evaluate_detector(config)
        check_outputs({"--json": config.json, "--gallery": config.gallery, "--confusion": config.confusion,
                       "--scatter": config.scatter}, {"--model": config.model, "--data": config.data},
                      images=("--gallery",), plots=("--confusion", "--scatter"))
        kind = dataset_kind(config.data)
        result = kind.evaluate(config)
    typer.echo(kind.format_evaluation(result, config))


def is_detector_checkpoint(model: str) -> bool:
    """Whether --model is a robot detector's checkpoint; any file that is not a readable checkpoint is left to
    the network's path, which names what is wrong with it in its own order (outputs, then inputs)."""
    # torch: only when the command runs
    from deeptrack_cli.model.checkpoint import DETECTOR_KIND, checkpoint_kind

    try:
        return checkpoint_kind(model) == DETECTOR_KIND
    except UserInputError:
        return False


def _evaluate_detector(config: EvaluateConfig) -> None:
    """`evaluate` of a robot detector on one or more recordings (docs/cli.md)."""
    # torch: only when the command runs
    from deeptrack_cli.train.detector_data import data_files
    from deeptrack_cli.train.detector_eval import evaluate_detector, format_detector_evaluation

    unused = [flag for flag, value in (("--gallery", config.gallery), ("--confusion", config.confusion),
                                       ("--scatter", config.scatter), ("--positions", config.positions)) if value]
    if unused:
        raise UserInputError(f"{unused[0]} applies to a pair network or a follower; a detector is scored on every "
                             "frame of --data (leave it out)")
    check_outputs({"--json": config.json}, {f"--data {path}": str(path) for path in data_files(config.data)}
                  | ({"--network": config.network} if config.network else {}))
    with ProgressReporter("detect", "frames") as bar:
        result = evaluate_detector(config.model, config.data, config.json, config.network, config.opencv, bar)
    typer.echo(format_detector_evaluation(result))


@config_command(DaggerConfig, "dagger", DAGGER_OPTIONS)
def dagger_command(
    source: ConfigSource,
    resume: bool = typer.Option(False, help="Continue an interrupted run in --out at the stage it stopped in."),
) -> None:
    """DAgger for the learned follower: it drives, the truth labels its states, it retrains; per round figures."""
    with user_errors():
        config = source.build()
        start_early(config.backend, config.ray_address, config.workers)  # before the imports, to overlap them
        # torch, pybullet: only when the command runs
        from deeptrack_cli.train.dagger import dagger

        result = dagger(config, resume=resume, on_stage=lambda text: typer.echo(text, err=True))
    per_world = config.worlds  # several worlds: each one's success after the means
    typer.echo("round  episodes  success  tracked s  dist err m  bearing deg"
               + "".join(f"  {name:>10}" for name in per_world))
    for row in result.rounds:
        typer.echo(f"{row['round']:>5}  {row['episodes']:>8}  {row['success']:>7.2f}  {row['time_tracked_s']:>9.1f}  "
                   f"{row['distance_error_m']:>10.3f}  {row['bearing_error_deg']:>11.2f}"
                   + "".join(f"  {row[f'success_{name}']:>10.2f}" for name in per_world))
    typer.echo(f"best round {result.best}: wrote {result.folder}/follower.pt, rounds.csv, dagger.json")
