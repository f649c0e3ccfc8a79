"""`deeptrack cv`: one model per fold, tested on the fold it never saw, for either dataset kind.

A stop-and-go dataset gives the paper's Table 1 (folds of whole positions); a continuous dataset the
follower's heads on folds of whole episodes. What a fold trains and scores, and the tables
made of the folds, are the kind's (``deeptrack_cli.train.kinds``); the split, the run folder,
resuming and training folds side by side are the same for both.
"""

from __future__ import annotations

import dataclasses
import json
import os
from collections.abc import Callable
from pathlib import Path

from deeptrack_cli.backends import open_backend
from deeptrack_cli.configs.backend import BACKEND_FIELDS, RAY
from deeptrack_cli.configs.train import CVConfig
from deeptrack_cli.data.split import split_for
from deeptrack_cli.errors import UserInputError
from deeptrack_cli.files import write_json
from deeptrack_cli.model.checkpoint import load_checkpoint
from deeptrack_cli.model.network import ModelConfig
from deeptrack_cli.runs import CONFIG_FILE, changed_settings, open_run_folder, write_config
from deeptrack_cli.train.kinds import KINDS, DatasetKind, dataset_kind
from deeptrack_cli.train.kinds.base import FOLD_RESULT, folds_but
from deeptrack_cli.train.kinds.pairs import CVResult, format_table1
from deeptrack_cli.train.table1 import PAPER_MEAN
from deeptrack_cli.train.trainer import RUN_ONLY_FIELDS as TRAIN_RUN_ONLY
from deeptrack_cli.workers import Backend, report, run_in_workers

__all__ = ["FOLD_RESULT", "PAPER_MEAN", "CVResult", "cross_validate", "folds_but", "format_table1", "train_fold"]

# settings that change how a cross-validation runs, not what it finds
# (the data: by its fingerprint)
RUN_ONLY_FIELDS = ("jobs", "out", *BACKEND_FIELDS, *(f"train.{name}" for name in TRAIN_RUN_ONLY))


def cross_validate(config: CVConfig, resume: bool = False, on_decode: Callable | None = None,
                   on_fold: Callable[[int, int], None] | None = None, on_progress: Callable | None = None,
                   kind: DatasetKind | None = None):
    """Train and test one model per fold; a resumed run skips finished folds. The result is the kind's."""
    kind = kind or dataset_kind(config.train.data)
    config = dataclasses.replace(config, train=config.train.resolved(kind.name))
    with open_backend(config.backend, config.ray_address) as backend:
        return _cross_validate(kind, config, resume, on_decode, on_fold, on_progress, backend)


def _cross_validate(kind: DatasetKind, config: CVConfig, resume: bool, on_decode: Callable | None,
                    on_fold: Callable[[int, int], None] | None, on_progress: Callable | None, backend: Backend):
    with kind.open(config.train.data) as handle:
        info = kind.info(handle)
        groups = kind.groups(handle)
        split = split_for(groups, info.fingerprint, config.train.data, config.split, config.folds, config.split_seed)
        network = config.train.network_config(len(info.classes), kind.name)  # its options checked before any write
        folder = open_run_folder(config.out, resume)
        check_resumable(folder, config, network, info.fingerprint)
    write_json(folder / "split.json", split)
    write_config(folder, {"cv": config.to_dict(), "network": network.to_dict(),
                          "dataset": kind.dataset_record(info)})
    folds = split["folds"]
    decoded = []

    def load():
        """Every group decoded, once, when a fold trains here or the tables need it."""
        if not decoded:
            decoded.append(_decode_all(kind, config, on_decode))
        return decoded[0]

    todo = [k for k in range(len(folds)) if not (folder / f"fold_{k + 1}" / FOLD_RESULT).is_file()]
    together = todo if backend.name == RAY else _folds_together(todo, config.jobs)  # on Ray: every fold a task
    if len(together) > 1 or together and backend.name == RAY:
        _train_folds_in_parallel(kind, config, folder, folds, together, on_fold, on_progress, backend)
    for k in todo:
        if k in together:
            continue
        if on_fold:
            on_fold(k + 1, len(folds))
        pairs = load()
        train_fold(config, info, folds, k, pairs.subset(folds_but(folds, k)), pairs.subset(folds[k]), folder,
                   on_progress)
    return kind.cv_result(config, info, groups, folds, folder, load)


def train_fold(config: CVConfig, info, folds: list[list[str]], k: int, train, test, folder: Path,
               on_progress: Callable | None = None) -> None:
    """Fold ``k`` trained on ``train`` and scored on ``test`` by their dataset kind; writes its folder."""
    KINDS[train.kind].train_fold(config, info, folds, k, train, test, folder, on_progress)


def _decode_all(kind: DatasetKind, config: CVConfig, on_progress: Callable | None = None):
    with kind.open(config.train.data) as handle:
        network = config.train.network_config(len(handle.attrs["classes"]), kind.name)
        return kind.decode(handle, kind.groups(handle), network, config.train.gap_ticks, on_progress)


def check_resumable(folder: Path, config: CVConfig, network: ModelConfig, fingerprint: str) -> None:
    """A resumed cross-validation continues only the run it was: the same settings, network and data.

    Without this, folds finished under other settings (another preset, test-time mirror off)
    would be mixed silently into the new table.
    """
    stored_file = folder / CONFIG_FILE
    if not stored_file.is_file():
        return
    stored = json.loads(stored_file.read_text())
    changed = changed_settings(stored.get("cv", {}), config.to_dict(), RUN_ONLY_FIELDS)
    if stored.get("dataset", {}).get("fingerprint") not in (None, fingerprint):
        changed.append("the dataset")
    for last in sorted(folder.glob("fold_*/weights/last.pt")):
        if ModelConfig.from_dict(dict(load_checkpoint(last).get("model_config", {}))) != network:
            changed.append(f"the network of {last.parent.parent.name}")
            break
    if changed:
        raise UserInputError(f"{folder} holds a cross-validation made with other settings ({', '.join(changed)}); "
                             "resume it with the same ones, or remove it or choose another --out to start afresh")


def _folds_together(todo: list[int], jobs: int) -> list[int]:
    """The folds to train ``jobs`` at a time; the rest (fewer than ``jobs``) train one by one after.

    A fold left to run alone in a worker would keep its share of the threads and leave the
    other cores idle; in this process it gets them all.
    """
    if jobs < 2 or len(todo) < 2:
        return []
    if len(todo) <= jobs:
        return todo
    return todo[:len(todo) - len(todo) % jobs]


def _fold_worker(kind_name: str, config: CVConfig, folder: Path, folds: list[list[str]], k: int) -> int:
    """One fold in its own process: decode what it needs, train, score (see ``--jobs``)."""
    kind = KINDS[kind_name]
    with kind.open(config.train.data) as handle:
        info = kind.info(handle)
    pairs = _decode_all(kind, config)

    def progress(step: int, total: int, **_: object) -> None:
        report((k, step, total))

    train_fold(config, info, folds, k, pairs.subset(folds_but(folds, k)), pairs.subset(folds[k]), folder, progress)
    return k


def _train_folds_in_parallel(kind: DatasetKind, config: CVConfig, folder: Path, folds: list[list[str]],
                             todo: list[int], on_fold: Callable | None, on_progress: Callable | None,
                             backend: Backend) -> None:
    """Folds ``todo`` in ``config.jobs`` processes at once, the CPU threads shared out between them.

    A small network does not keep two cores busy from one process; two folds side by side do.
    Every worker's training steps are summed into one progress report. On Ray every fold is a
    task reserving its threads' CPUs, as many at once as the cluster holds; the threads are
    shared out on this machine's cores as locally, so a fold trains the same bits on either backend.
    """
    jobs = min(config.jobs, len(todo))
    threads = config.train.threads or max(1, (os.cpu_count() or 1) // jobs)
    config = dataclasses.replace(config, train=dataclasses.replace(config.train, threads=threads))
    steps: dict[int, tuple[int, int]] = {}  # fold -> (step, total) as last reported

    def on_message(message: tuple[int, int, int]) -> None:
        k, step, total = message
        steps[k] = (step, total)
        if on_progress:
            done, total = (sum(v[i] for v in steps.values()) for i in (0, 1))
            on_progress(done, total, epoch=0, loss=0.0, rate=0.0)

    if on_fold:
        on_fold(todo[0] + 1, len(folds))
    run_in_workers(_fold_worker, [(kind.name, config, folder, folds, k) for k in todo], jobs, on_message, backend,
                   shared=folder, cpus_per_job=threads)
