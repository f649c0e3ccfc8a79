"""`deeptrack collect` and `deeptrack info` from the command line, bad input included."""

from __future__ import annotations

import shutil

import h5py
import numpy as np
import pytest
from typer.testing import CliRunner

from deeptrack_cli.cli.main import app
from deeptrack_cli.data.layout import PAIR_LABEL_DATASETS
from tests.conftest import TINY_H, TINY_W

runner = CliRunner()
TINY = ["--image-size", f"{TINY_W}x{TINY_H}", "--workers", "1"]


def run(*args: str):
    return runner.invoke(app, [str(a) for a in args])


def assert_one_line_error(result, *words: str) -> None:
    assert result.exit_code == 2, result.output
    lines = [line for line in result.output.splitlines() if line.startswith("Error:")]
    assert len(lines) == 1, result.output
    for word in words:
        assert word in lines[0], lines[0]


def test_collect_then_info_and_check(tmp_path):
    out = tmp_path / "d.h5"
    result = run("collect", "--positions", "2", "--pairs", "4", "--out", out, *TINY)
    assert result.exit_code == 0, result.output
    info = run("info", out, "--check", "--gallery", tmp_path / "g.png")
    assert info.exit_code == 0, info.output
    assert "positions       2" in info.output and "check: ok" in info.output
    assert (tmp_path / "g.png").stat().st_size > 0
    again = run("collect", "--positions", "2", "--pairs", "4", "--out", out, *TINY)
    assert again.exit_code == 0 and "already complete" in again.output


@pytest.mark.parametrize(("args", "words"), [
    (["--positions", "3", "--pairs", "10"], ["not divisible", "--positions 3"]),
    (["--positions", "21", "--pairs", "21"], ["more than the 20 placements"]),
    (["--image-size", "16x12"], ["too small to render"]),
    (["--image-size", "big"], ["WIDTHxHEIGHT"]),
    (["--sampling", "gaussian"], ["unknown", "uniform"]),
    (["--pairs", "0"], ["at least 1"]),
])
def test_bad_collect_options(tmp_path, args, words):
    out = tmp_path / "d.h5"
    result = run("collect", "--out", out, *TINY, *args)
    assert_one_line_error(result, *words)
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize(("text", "words"), [
    ("0.2, 0.0\n0.5\n", ["line 2", "expected 'v, w'"]),
    ("0.2, 0.0\nfast, left\n", ["line 2"]),
    ("0.2, 0.0\n0.9, 0.1\n", ["outside", "class 1"]),
    ("0.2, 0.0\n0.3, -0.5\n", ["outside"]),
    ("0.2, 0.0\n", ["at least 2 rows"]),
    ("0.2, 0.1\n0.2, 0.1\n", ["same velocity"]),
    ("[[0.2, 0.1], [0.3", ["not a JSON list"]),
])
def test_bad_class_files(tmp_path, text, words):
    classes = tmp_path / "classes.txt"
    classes.write_text(text)
    out = tmp_path / "d.h5"
    result = run("collect", "--out", out, "--positions", "1", "--pairs", "1", "--classes", classes, *TINY)
    assert_one_line_error(result, *words)
    assert not out.exists()


def test_class_file_is_used_and_stored(tmp_path):
    classes = tmp_path / "classes.csv"
    classes.write_text("v,w\n# a coarse set\n0.2, 0.0\n0.5 0.0\n")
    out = tmp_path / "d.h5"
    result = run("collect", "--out", out, "--positions", "1", "--pairs", "2", "--classes", classes, *TINY)
    assert result.exit_code == 0, result.output
    with h5py.File(out, "r") as f:
        np.testing.assert_allclose(f.attrs["classes"], [[0.2, 0.0], [0.5, 0.0]])


def test_the_default_output_path_works_from_an_empty_folder(tmp_path, monkeypatch):
    """A newcomer's first command: `data/` does not exist yet, and the command makes it."""
    monkeypatch.chdir(tmp_path)
    result = run("collect", "--positions", "1", "--pairs", "1", *TINY)
    assert result.exit_code == 0, result.output
    assert (tmp_path / "data" / "deeptrack.h5").is_file()
    result = run("split", "--data", "data/deeptrack.h5", "--folds", "2", "--out", "deep/er/splits.json")
    assert result.exit_code == 2  # one position cannot make two folds ...
    assert not (tmp_path / "deep").exists()  # ... and nothing was written for it
    result = run("info", "data/deeptrack.h5", "--gallery", "pictures/new/gallery.png")
    assert result.exit_code == 0 and (tmp_path / "pictures" / "new" / "gallery.png").is_file()


def test_existing_file_with_other_config_is_kept(tiny_dataset, tmp_path):
    out = tmp_path / "d.h5"
    shutil.copy(tiny_dataset, out)
    before = out.read_bytes()
    result = run("collect", "--out", out, "--positions", "1", "--pairs", "2", *TINY)
    assert_one_line_error(result, "another config", "--overwrite")
    assert out.read_bytes() == before
    replaced = run("collect", "--out", out, "--positions", "1", "--pairs", "2", "--overwrite", *TINY)
    assert replaced.exit_code == 0, replaced.output
    with h5py.File(out, "r") as f:
        assert list(f["positions"]) == ["00"]


def test_foreign_file_is_not_overwritten(tmp_path):
    out = tmp_path / "d.h5"
    out.write_text("not hdf5")
    result = run("collect", "--out", out, "--positions", "1", "--pairs", "1", *TINY)
    assert_one_line_error(result, "not a deeptrack dataset")
    assert out.read_text() == "not hdf5"


def test_info_on_truncated_and_foreign_files(tiny_dataset, tmp_path):
    truncated = tmp_path / "truncated.h5"
    truncated.write_bytes(tiny_dataset.read_bytes()[:5000])
    assert_one_line_error(run("info", truncated), "not a readable HDF5 file")
    foreign = tmp_path / "foreign.h5"
    with h5py.File(foreign, "w") as f:
        f["x"] = [1, 2, 3]
    assert_one_line_error(run("info", foreign), "not a deeptrack dataset")
    assert_one_line_error(run("info", tmp_path / "missing.h5"), "does not exist")


def test_check_fails_on_a_wrong_label_and_a_missing_position(tiny_dataset, tmp_path):
    bad = tmp_path / "bad.h5"
    shutil.copy(tiny_dataset, bad)
    with h5py.File(bad, "r+") as f:
        labels = f["positions/00/label"][()]
        labels[0] = (labels[0] + 1) % 8
        f["positions/00/label"][...] = labels
        del f["positions/02"]
    result = run("info", bad, "--check")
    assert result.exit_code == 1
    assert "missing positions: 02" in result.output
    assert "labels differ from the nearest class" in result.output


def test_info_counts_the_robot_labels_or_says_the_file_has_none(tiny_dataset, tmp_path):
    info = run("info", tiny_dataset, "--check")
    assert info.exit_code == 0, info.output
    assert "robot labels    18 robots seen in 18 frames: the target 18" in info.output
    assert "0 partly hidden" in info.output
    older = tmp_path / "older.h5"
    shutil.copy(tiny_dataset, older)
    with h5py.File(older, "r+") as f:
        for group in f["positions"].values():
            for name in PAIR_LABEL_DATASETS:
                del group[name]
    info = run("info", older, "--check")
    assert info.exit_code == 0, info.output
    assert "robot labels    none (recorded before" in info.output and "check: ok" in info.output
    damaged = tmp_path / "damaged.h5"
    shutil.copy(tiny_dataset, damaged)
    with h5py.File(damaged, "r+") as f:
        counts = f["positions/01/robot_counts2"][()]
        del f["positions/01/robot_counts2"]
        f["positions/01/robot_counts2"] = counts + 1
    assert_one_line_error(run("info", damaged), "position 01: 'robot_labels2' has shape")
