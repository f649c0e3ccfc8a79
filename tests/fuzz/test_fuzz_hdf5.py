"""Datasets with random damage through `info --check`, `train`, `evaluate` and `relabel`: each answers
(exit 0; `info --check` exit 1 with its reasons) or refuses with one 'Error:' line and exit 2, never a
traceback, and the damaged file is left as it was.

The damage: the file truncated, a dataset or a group removed, a dataset shortened, an attribute
garbled or removed; on the session's tiny stop-and-go dataset and tiny continuous one.
"""

from __future__ import annotations

import itertools
import math
import shutil
from pathlib import Path

import h5py
import numpy as np
import pytest
from hypothesis import event, given, settings
from hypothesis import strategies as st
from typer.testing import CliRunner

from deeptrack_cli.cli.main import app
from tests.fuzz.strategies import TEXT, examples

ROOT = Path(__file__).resolve().parents[2]
MODELS = {"pairs": ROOT / "models" / "paper-cpu.pt", "episodes": ROOT / "models" / "follower.pt"}
PRESETS = {"pairs": "tiny", "episodes": "follower-tiny"}
DAMAGE = ("truncate", "remove dataset", "remove group", "shorten dataset", "garble attribute", "remove attribute")
GARBAGE = st.one_of(TEXT, st.binary(max_size=20), st.integers(-(2 ** 40), 2 ** 40), st.sampled_from(
    [math.nan, -1.0, 0, "{}", "[]", '{"continuous": 3}', '{"pairs": -1}', np.arange(3), np.array([b"a", b"b"])]))
runner = CliRunner()
counter = itertools.count()


def _objects(handle: h5py.File) -> tuple[list[str], list[str]]:
    datasets, groups = [], []
    handle.visititems(lambda name, obj: (datasets if isinstance(obj, h5py.Dataset) else groups).append(name))
    return sorted(datasets), sorted(groups)


def damage(path: Path, kind: str, data) -> str:
    """Damage ``path`` in place; a short description of what was done."""
    if kind == "truncate":
        raw = path.read_bytes()
        keep = data.draw(st.integers(0, len(raw) - 1), label="bytes kept")
        path.write_bytes(raw[:keep])
        return f"truncated to {keep} bytes"
    with h5py.File(path, "a") as handle:
        datasets, groups = _objects(handle)
        if kind == "remove dataset":
            name = data.draw(st.sampled_from(datasets), label="dataset")
            del handle[name]
        elif kind == "remove group":
            name = data.draw(st.sampled_from(groups), label="group")
            del handle[name]
        elif kind == "shorten dataset":
            name = data.draw(st.sampled_from([d for d in datasets if handle[d].shape and handle[d].shape[0]]),
                             label="dataset")
            values, attrs = handle[name][()], dict(handle[name].attrs)
            keep = data.draw(st.integers(0, len(values) - 1), label="rows kept")
            del handle[name]
            handle.create_dataset(name, data=values[:keep])
            handle[name].attrs.update(attrs)
        else:
            holders = [n for n in ["/", *groups, *datasets] if len(handle[n].attrs)]
            name = data.draw(st.sampled_from(holders), label="holder")
            key = data.draw(st.sampled_from(sorted(handle[name].attrs)), label="attribute")
            if kind == "remove attribute":
                del handle[name].attrs[key]
            else:
                handle[name].attrs[key] = data.draw(GARBAGE, label="value")
    return f"{kind} {name}"


def command_args(command: str, kind: str, path: Path, out: Path) -> list[str]:
    if command == "info":
        return ["info", str(path), "--check"]
    if command == "train":
        return ["train", "--data", str(path), "--out", str(out), "--preset", PRESETS[kind], "--epochs", "1",
                "--batch-size", "8", "--threads", "1"]
    if command == "evaluate":
        return ["evaluate", "--model", str(MODELS[kind]), "--data", str(path), "--json", str(out) + ".json",
                "--no-test-mirror"]
    return ["relabel", "--data", str(path), "--classes", "grid16", "--out", str(out) + ".h5"]


@pytest.fixture(scope="module")
def datasets(tiny_dataset, tiny_episodes):
    return {"pairs": tiny_dataset, "episodes": tiny_episodes}


def check(command: str, datasets: dict, tmp_path: Path, data) -> None:
    kind = data.draw(st.sampled_from(sorted(datasets)), label="dataset")
    path = tmp_path / f"{next(counter)}.h5"
    shutil.copy(datasets[kind], path)
    done = damage(path, data.draw(st.sampled_from(DAMAGE), label="damage"), data)
    damaged = path.read_bytes()
    result = runner.invoke(app, command_args(command, kind, path, tmp_path / f"out{next(counter)}"))
    assert result.exception is None or isinstance(result.exception, SystemExit), (done, result.exception)
    allowed = (0, 1, 2) if command == "info" else (0, 2)
    assert result.exit_code in allowed, (done, result.output)
    if result.exit_code == 2:
        lines = [line for line in result.stderr.splitlines() if line.strip()]
        assert len(lines) == 1 and lines[0].startswith("Error: "), (done, result.stderr)
    event(f"{kind}: exit {result.exit_code}")
    assert path.read_bytes() == damaged  # a reader never writes to its input


@settings(max_examples=examples(40))
@given(data=st.data())
def test_info_check_on_a_damaged_dataset(datasets, tmp_path, data):
    check("info", datasets, tmp_path, data)


@settings(max_examples=examples(15))
@given(data=st.data())
def test_evaluate_on_a_damaged_dataset(datasets, tmp_path, data):
    check("evaluate", datasets, tmp_path, data)


@settings(max_examples=examples(25))
@given(data=st.data())
def test_relabel_on_a_damaged_dataset(datasets, tmp_path, data):
    check("relabel", datasets, tmp_path, data)


@settings(max_examples=examples(12))
@given(data=st.data())
def test_train_on_a_damaged_dataset(datasets, tmp_path, data):
    check("train", datasets, tmp_path, data)
