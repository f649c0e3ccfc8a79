"""What every dataset kind says of itself: how it is opened, grouped, decoded, trained, scored and reported.

A stop-and-go dataset (`deeptrack collect`, grouped by position) and a continuous dataset
(`collect --mode continuous`, grouped by episode) are opened, split, decoded, trained,
cross-validated, evaluated and summarised differently; each kind gives its own way once, in
its own module, and the commands ask the file's kind and call it.

Which kind a file is, without importing any kind, is ``deeptrack_cli.formats.file_kind_name``.
"""

from __future__ import annotations

import json
from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import h5py
import numpy as np

from deeptrack_cli.errors import UserInputError

FOLD_RESULT = "fold_result.json"  # each cross-validation fold's held-out result, in its folder


@dataclass
class DatasetInfo:
    path: str
    fingerprint: str
    classes: np.ndarray  # (K, 2)
    collect_config: dict  # how the data was made: the closed loop rebuilds the same scene from it


class DatasetKind(ABC):
    """One kind of dataset: how to open it, its groups and their unit, decoding, training, scoring, reports."""

    name: str  # STOP_AND_GO or CONTINUOUS
    unit: str  # what a group is: "position" or "episode"
    digits: int  # a group's number as stored ('3' means '03' for positions, '0003' for episodes)
    group_name: str  # the HDF5 group holding the groups
    repair: str  # what to do about a damaged file of this kind, said in its errors

    # opening and summarising (`info`)
    @abstractmethod
    def open(self, path: str | Path) -> h5py.File:
        """The file, open for reading, or a UserInputError saying why it is not this kind."""

    def open_to_inspect(self, path: str | Path) -> h5py.File:
        """The file for `info`: as ``open``, but a file missing some of its groups opens, so that
        ``check`` can list what is wrong with it beside everything else."""
        return self.open(path)

    @abstractmethod
    def fingerprint(self, handle: h5py.File) -> str: ...

    @abstractmethod
    def summarize(self, handle: h5py.File) -> Any: ...

    @abstractmethod
    def check(self, handle: h5py.File) -> list[str]: ...

    @abstractmethod
    def gallery(self, handle: h5py.File): ...

    @abstractmethod
    def format_summary(self, summary: Any) -> str: ...

    # groups
    def groups(self, handle: h5py.File) -> list[str]:
        return sorted(handle[self.group_name])

    def resolve(self, handle: h5py.File, train: tuple[str, ...], val: tuple[str, ...]) -> tuple[list, list]:
        """Training and validation groups, checked against the file (by name or by number)."""
        return resolve_groups(self.groups(handle), train, val, self.unit, self.digits)

    def info(self, handle: h5py.File) -> DatasetInfo:
        """What training records of the data: path, fingerprint, class table, how it was collected."""
        return DatasetInfo(handle.filename, self.fingerprint(handle), np.asarray(handle.attrs["classes"]),
                           json.loads(handle.attrs["config"]))

    @abstractmethod
    def dataset_record(self, info: DatasetInfo, **groups: list[str]) -> dict:
        """The "dataset" section of a run folder's config.json (the groups it trained on, by name)."""

    # decoding, training, cross-validation, evaluation
    @abstractmethod
    def decode(self, handle: h5py.File, names: list[str], network, gap_ticks: int,
               on_progress: Callable | None = None):
        """The groups ``names`` in memory at the network's input size, as training pairs."""

    @abstractmethod
    def fit(self, config, train, val, info: DatasetInfo, folder: Path, resume: bool = False,
            on_progress: Callable | None = None):
        """This kind's training recipe over ``train``, validated on ``val`` (None: no validation groups)."""

    @abstractmethod
    def check_start(self, config, info: DatasetInfo, resume: bool = False) -> None:
        """What ``fit`` would refuse at its start (the preset, --init, a --resume's settings), checked before
        the run folder is made or written to."""

    @abstractmethod
    def after_fit(self, result, val, info: DatasetInfo, config, folder: Path) -> None:
        """What a finished `train` draws in its run folder."""

    @abstractmethod
    def train_summary(self, result) -> str:
        """The line `deeptrack train` prints of a finished run."""

    @abstractmethod
    def train_fold(self, config, info: DatasetInfo, folds: list[list[str]], k: int, train, test, folder: Path,
                   on_progress: Callable | None = None) -> None:
        """Fold ``k``: train on ``train`` (the other folds), score on ``test`` (fold ``k``), write its folder
        and FOLD_RESULT."""

    @abstractmethod
    def cv_result(self, config, info, groups: list[str], folds: list[list[str]], folder: Path,
                  load: Callable[[], Any]):
        """Every fold's stored result as the cross-validation's result, its tables and pictures written."""

    @abstractmethod
    def format_cv(self, result) -> str:
        """The table `deeptrack cv` prints, and the files it wrote."""

    @abstractmethod
    def evaluate(self, config): ...

    @abstractmethod
    def format_evaluation(self, result, config) -> str:
        """What `deeptrack evaluate` prints."""


def folds_but(folds: list[list[str]], k: int) -> list[str]:
    """The training groups of fold ``k``: every other fold's."""
    return [p for i, fold in enumerate(folds) if i != k for p in fold]


def resolve_groups(available: list[str], train: tuple[str, ...], val: tuple[str, ...], unit: str,
                   digits: int) -> tuple[list, list]:
    """Training and validation groups (positions, or episodes) named as in the file or by number."""

    def normalize(names: tuple[str, ...]) -> list[str]:
        out = []
        for name in names:
            key = f"{int(name):0{digits}d}" if str(name).isdigit() else str(name)
            if key not in available:
                raise UserInputError(f"{unit} {name} is not in the dataset; it has {_listing(available)}")
            out.append(key)
        return out

    val_names = normalize(val)
    train_names = normalize(train) or [p for p in available if p not in val_names]
    if set(train_names) & set(val_names):
        raise UserInputError(f"a {unit} is in both the training and the validation set")
    return train_names, val_names


def _listing(names: list[str]) -> str:
    return ", ".join(names) if len(names) <= 24 else f"{names[0]}..{names[-1]}"
