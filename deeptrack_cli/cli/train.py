"""`deeptrack split`, `train`, `cv` and `evaluate`: thin wrappers over deeptrack_cli.train."""

from __future__ import annotations

import time
from pathlib import Path

import typer

from deeptrack_cli.cli.common import ProgressReporter, user_errors
from deeptrack_cli.cli.options import ConfigSource, config_command, field_options
from deeptrack_cli.configs.train import CVConfig, DaggerConfig, EvaluateConfig, SplitConfig, TrainConfig
from deeptrack_cli.data.dataset import open_pairs
from deeptrack_cli.data.layout import POSITIONS_GROUP, dataset_fingerprint
from deeptrack_cli.data.split import load_split, split_payload
from deeptrack_cli.errors import UserInputError
from deeptrack_cli.files import write_json

# torch is imported inside the commands that need it: `collect` workers re-import this
# module when they start, and should not pay for torch.

# cv chooses each fold's positions and run folder itself
TRAIN_OPTIONS = field_options(TrainConfig)
CV_OPTIONS = field_options(CVConfig) + field_options(TrainConfig, prefix=("train",),
                                                     skip=("train.out", "train.train_positions", "train.val_positions"))

QUIET_RANK_GRACE_SECONDS = 2.0  # a refused rank other than 0 waits this long before it exits

DAGGER_OPTIONS = field_options(DaggerConfig) + field_options(
    TrainConfig, prefix=("train",), skip=("train.data", "train.out", "train.train_positions", "train.val_positions",
                                          "train.init", "train.epochs"))


@config_command(SplitConfig, "split", field_options(SplitConfig))
def split_command(source: ConfigSource) -> None:
    """Cut the dataset's positions into folds and write them to a split file."""
    with user_errors():
        config = source.build()
        with open_pairs(config.data) as handle:
            payload = split_payload(sorted(handle[POSITIONS_GROUP]), config.folds, config.seed, config.data,
                                    dataset_fingerprint(handle))
        write_json(config.out, payload)
    for k, fold in enumerate(payload["folds"], start=1):
        typer.echo(f"fold {k}: positions {', '.join(fold)}")
    typer.echo(f"wrote {config.out}")


class StageProgress:
    """One bar on stderr for decoding, then training (epoch, loss and pairs/s shown)."""

    def __init__(self) -> None:
        self.reporter = ProgressReporter("decode", "pairs")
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
) -> None:
    """Train one model; writes config.json, results.csv, weights/best.pt and last.pt, curves.png (and
    velocity_scatter.png, answered against commanded velocity, where positions are held out)."""
    from deeptrack_cli.train import distributed
    from deeptrack_cli.train.session import train_model

    if not distributed.is_main():  # under torchrun rank 0 alone prints
        return _train_quietly(source, split, fold, resume)
    with user_errors():
        config = _fold_config(source, split, fold)
        with StageProgress() as bar:
            result = train_model(config, resume=resume, on_decode=bar.decode, on_progress=bar.train)
    _say_trained(result)


def _fold_config(source: ConfigSource, split: Path | None, fold: int) -> TrainConfig:
    """The training config; with --split, fold ``fold`` held out and the others trained on."""
    config = source.build()
    if split is None:
        return config
    with open_pairs(config.data) as handle:
        folds = load_split(split, dataset_fingerprint(handle), sorted(handle[POSITIONS_GROUP]))["folds"]
    if not 1 <= fold <= len(folds):
        raise UserInputError(f"--fold {fold} is outside 1..{len(folds)} of {split}")
    return source.build(val_positions=list(folds[fold - 1]),
                        train_positions=[p for k, f in enumerate(folds) if k != fold - 1 for p in f])


def _train_quietly(source: ConfigSource, split: Path | None, fold: int, resume: bool) -> None:
    """A rank other than 0 under torchrun: the same training, no output; bad input exits 2 silently
    (rank 0 says why)."""
    from deeptrack_cli.train.session import train_model

    try:
        train_model(_fold_config(source, split, fold), resume=resume)
    except UserInputError:
        time.sleep(QUIET_RANK_GRACE_SECONDS)  # torchrun stops every rank once one exits: let rank 0 speak first
        raise typer.Exit(2) from None


def _say_trained(result) -> None:
    last = result.final
    if "train_accuracy" not in last:  # the follower, from a continuous dataset
        typer.echo(f"trained the follower {len(result.history)} epochs on {result.runtime}: train loss "
                   f"{last['train_loss']:.4f}, held out: loss {last['val_loss']:.4f}, distance "
                   f"{last['val_distance_mae_m']:.3f} m, bearing {last['val_bearing_mae_deg']:.2f} deg, heading "
                   f"{last['val_heading_mae_deg']:.2f} deg (mean absolute errors), v RMSE {last['val_v_rmse']:.3f} "
                   f"m/s, w RMSE {last['val_w_rmse']:.3f} rad/s, class accuracy {last['val_accuracy']:.3f}")
    else:
        typer.echo(f"trained {len(result.history)} epochs on {result.runtime}: train loss "
                   f"{last['train_loss']:.4f}, train accuracy {last['train_accuracy']:.4f}, "
                   f"held-out accuracy {last['val_accuracy']:.4f}, v RMSE {last['val_v_rmse']:.3f} m/s, "
                   f"w RMSE {last['val_w_rmse']:.3f} rad/s")
    typer.echo(f"run folder {result.folder}")


@config_command(CVConfig, "cv", CV_OPTIONS)
def cv_command(
    source: ConfigSource,
    resume: bool = typer.Option(False, help="Continue an interrupted run in --out at the fold it stopped in."),
) -> None:
    """k-fold cross-validation over whole positions (the paper's Table 1), or whole episodes of a continuous file."""
    from deeptrack_cli.data.episodes.reader import is_episode_file
    from deeptrack_cli.train.cross_validation import cross_validate, format_table1

    with user_errors():
        config = source.build()
        if is_episode_file(config.train.data):
            return _cv_follower(config, resume)
        with StageProgress() as bar:
            result = cross_validate(config, resume=resume, on_decode=bar.decode, on_fold=bar.fold,
                                    on_progress=bar.train)
    typer.echo(format_table1(result))
    typer.echo(f"wrote {result.folder}/cv.json, cv.csv, per_class.csv, confusion.png, misclassified.png, "
               "velocity_scatter.png")


@config_command(EvaluateConfig, "evaluate", field_options(EvaluateConfig))
def evaluate_command(source: ConfigSource) -> None:
    """Accuracy, confusion matrix and per-class precision/recall of a checkpoint on a dataset."""
    from deeptrack_cli.data.episodes.reader import is_episode_file
    from deeptrack_cli.train.evaluate import evaluate

    with user_errors():
        config = source.build()
        if not config.model:
            raise UserInputError("--model is missing; pass a checkpoint, e.g. --model models/paper-cpu.pt")
        if is_episode_file(config.data):
            return _evaluate_follower(config)
        result = evaluate(config.model, config.data, config.positions, config.json, config.gallery,
                          config.confusion, config.scatter, config.test_mirror)
    v_rmse, w_rmse = result.rmse
    averaged = " (each pair's answer averaged with its mirrored pair's)" if config.test_mirror else ""
    typer.echo(f"accuracy {result.accuracy:.4f}{averaged} on {len(result.truth)} pairs "
               f"at positions {', '.join(result.positions)}; answered velocity RMSE v {v_rmse:.3f} m/s, "
               f"w {w_rmse:.3f} rad/s")
    typer.echo("class  v      w       support  precision  recall")
    for row, (v, w) in zip(result.per_class, result.classes, strict=True):
        typer.echo(f"{row['class']:>5}  {v:.2f}  {w:+.2f}  {row['support']:>7}  {row['precision']:>9.3f}  "
                   f"{row['recall']:>6.3f}")
    typer.echo("confusion (rows true, columns predicted)")
    for line in result.confusion:
        typer.echo("  " + " ".join(f"{n:>5}" for n in line))


@config_command(DaggerConfig, "dagger", DAGGER_OPTIONS)
def dagger_command(
    source: ConfigSource,
    resume: bool = typer.Option(False, help="Continue an interrupted run in --out at the stage it stopped in."),
) -> None:
    """DAgger for the learned follower: it drives, the truth labels its states, it retrains; per round figures."""
    from deeptrack_cli.train.dagger import dagger

    with user_errors():
        config = source.build()
        result = dagger(config, resume=resume, on_stage=lambda text: typer.echo(text, err=True))
    typer.echo("round  episodes  success  tracked s  dist err m  bearing deg")
    for row in result.rounds:
        typer.echo(f"{row['round']:>5}  {row['episodes']:>8}  {row['success']:>7.2f}  {row['time_tracked_s']:>9.1f}  "
                   f"{row['distance_error_m']:>10.3f}  {row['bearing_error_deg']:>11.2f}")
    typer.echo(f"best round {result.best}: wrote {result.folder}/follower.pt, rounds.csv, dagger.json")


def _cv_follower(config, resume: bool) -> None:
    from deeptrack_cli.train.cross_validation_follower import cross_validate_follower, format_follower_table

    with StageProgress() as bar:
        result = cross_validate_follower(config, resume=resume, on_decode=bar.decode, on_fold=bar.fold,
                                         on_progress=bar.train)
    typer.echo(format_follower_table(result))
    typer.echo(f"wrote {result.folder}/cv.json, cv.csv")


def _evaluate_follower(config: EvaluateConfig) -> None:
    from deeptrack_cli.train.evaluate_follower import evaluate_follower

    result = evaluate_follower(config.model, config.data, config.positions, config.json, config.scatter)
    f = result.figures
    typer.echo(f"{result.pairs} pairs of {len(result.episodes)} episodes: distance error "
               f"{f['val_distance_mae_m']:.3f} m, bearing {f['val_bearing_mae_deg']:.2f} deg, heading "
               f"{f['val_heading_mae_deg']:.2f} deg (mean absolute); "
               f"v RMSE {f['val_v_rmse']:.3f} m/s, w RMSE {f['val_w_rmse']:.3f} rad/s; visibility accuracy "
               f"{f['val_visible_accuracy']:.3f}, class accuracy {f['val_accuracy']:.3f}")
