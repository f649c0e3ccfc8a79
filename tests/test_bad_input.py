"""Every reader turns a file that is not what it claims into one line and exit code 2.

Datasets, split files, checkpoints, class files and scenario files are fed text, random
bytes, truncated copies and damaged variants through the commands that read them; each
must answer one 'Error:' line naming the file, no traceback, and leave every output alone.
"""

from __future__ import annotations

import json
import pickle
import shutil
from pathlib import Path

import h5py
import numpy as np
import pytest
import torch
from typer.testing import CliRunner

from deeptrack_cli.cli.main import app
from deeptrack_cli.data.dataset import check, open_pairs
from deeptrack_cli.data.layout import dataset_fingerprint
from deeptrack_cli.data.split import load_split
from deeptrack_cli.domain.classes import load_class_file
from deeptrack_cli.domain.vw_lines import parse_vw_lines
from deeptrack_cli.envs.commands import load_scenario_file
from deeptrack_cli.errors import UserInputError
from deeptrack_cli.model.checkpoint import load_checkpoint, model_from_checkpoint
from deeptrack_cli.train.session import train_model
from tests.conftest import TINY_H, TINY_W
from tests.test_train import tiny_train

runner = CliRunner()
TINY = ["--image-size", f"{TINY_W}x{TINY_H}", "--workers", "1"]
FAST = ["--preset", "tiny", "--batch-size", "8", "--threads", "1", "--lr-start", "0.05", "--lr-end", "0.005"]


def run(*args):
    return runner.invoke(app, [str(a) for a in args])


def assert_refused(result, path: Path, *words: str) -> str:
    """Exit 2, nothing on stderr but one 'Error:' line naming ``path`` (and ``words``), no traceback."""
    assert result.exit_code == 2, result.output
    assert isinstance(result.exception, SystemExit), result.exception  # not an exception that escaped
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert len(lines) == 1, result.stderr
    line = lines[0]
    assert line.startswith("Error:"), line
    assert path.name in line, line
    for word in words:
        assert word in line, line
    assert "Traceback" not in result.output
    return line


def snapshot(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


# -- bad files of every kind ---------------------------------------------------------------


def text_file(path: Path) -> Path:
    path.write_text("these are not the bytes you are looking for\n0.2, 0.0\n")
    return path


def random_bytes(path: Path, n: int = 4096) -> Path:
    path.write_bytes(np.random.default_rng(7).bytes(n))
    return path


def first_half(source: Path, path: Path) -> Path:
    data = source.read_bytes()
    path.write_bytes(data[:len(data) // 2])
    return path


def not_a_dataset(path: Path) -> Path:
    with h5py.File(path, "w") as f:
        f["numbers"] = np.arange(10)
        f.attrs["format"] = "something-else"
    return path


def modified(source: Path, path: Path, change) -> Path:
    shutil.copy(source, path)
    with h5py.File(path, "r+") as f:
        change(f)
    return path


def _set(key, value):
    return lambda f: f.attrs.__setitem__(key, value)


def _drop(key):
    return lambda f: f.attrs.__delitem__(key)


def _drop_dataset(f):
    del f["positions/01/velocity"]


def _unequal_lengths(f):
    labels = f["positions/00/label"][()]
    del f["positions/00/label"]
    f["positions/00/label"] = labels[:-1]


def _short_images(f):
    images = f["positions/00/image2"][()]
    del f["positions/00/image2"]
    f["positions/00/image2"] = images[:1]


def _label_outside(f):
    labels = f["positions/00/label"][()]
    labels[0] = 99
    f["positions/00/label"][...] = labels


def _wrong_image_shape(f):
    images = f["positions/00/image1"][()]
    del f["positions/00/image1"]
    f["positions/00/image1"] = images[:, :, : TINY_W // 2]


def _no_positions(f):
    for name in list(f["positions"]):
        del f["positions"][name]


DAMAGE = {  # name -> (change, words the error line must hold)
    "config-not-json": (_set("config", "{'positions': 3,"), ["config attribute is not valid JSON"]),
    "config-a-list": (_set("config", "[1, 2, 3]"), ["not a JSON object"]),
    "config-unknown-field": (_set("config", json.dumps({"positions": 3, "colour": "red"})),
                             ["does not describe a collection"]),
    "no-config": (_drop("config"), ["config attribute is missing"]),
    "no-classes": (_drop("classes"), ["classes attribute is missing"]),
    "no-image-size": (_drop("image_size"), ["image_size attribute is missing"]),
    "no-seed": (_drop("seed"), ["seed attribute is missing"]),
    "classes-flat": (_set("classes", np.arange(8.0)), ["shape (8,)", "(K, 2)"]),
    "classes-three-columns": (_set("classes", np.zeros((8, 3))), ["shape (8, 3)", "(K, 2)"]),
    "classes-one-row": (_set("classes", np.array([[0.2, 0.0]])), ["shape (1, 2)"]),
    "classes-other-than-config": (_set("classes", np.array([[0.2, 0.0], [0.5, 0.1]] * 4)),
                                  ["differs from the class table of the config"]),
    "missing-dataset": (_drop_dataset, ["position 01", "velocity"]),
    "unequal-lengths": (_unequal_lengths, ["position 00", "unequal lengths", "label has 2"]),
    "short-images": (_short_images, ["position 00", "unequal lengths", "image2 has 1"]),
    "label-outside-table": (_label_outside, ["position 00", "labels outside 0..7"]),
    "wrong-image-shape": (_wrong_image_shape, ["position 00", "image1", f"(N, {TINY_H}, {TINY_W}, 3)"]),
    "no-positions": (_no_positions, ["holds no positions"]),
}


@pytest.fixture(scope="module")
def checkpoint(learnable_dataset, tmp_path_factory) -> Path:
    """A 1-epoch tiny model of the 2-class dataset."""
    out = tmp_path_factory.mktemp("ckpt") / "run"
    train_model(tiny_train(learnable_dataset, out, epochs=1))
    return out / "weights" / "last.pt"


@pytest.fixture(scope="module")
def bad_datasets(tiny_dataset, tmp_path_factory) -> dict[str, tuple[Path, list[str]]]:
    folder = tmp_path_factory.mktemp("bad_datasets")
    files = {
        "text": (text_file(folder / "text.h5"), ["not a readable HDF5 file"]),
        "random-bytes": (random_bytes(folder / "random.h5"), ["not a readable HDF5 file"]),
        "truncated": (first_half(tiny_dataset, folder / "truncated.h5"), ["not a readable HDF5 file", "truncated"]),
        "not-a-dataset": (not_a_dataset(folder / "foreign.h5"), ["not a deeptrack dataset"]),
    }
    for name, (change, words) in DAMAGE.items():
        files[name] = (modified(tiny_dataset, folder / f"{name}.h5", change), ["damaged deeptrack dataset", *words])
    return files


ALL_BAD_DATASETS = ["text", "random-bytes", "truncated", "not-a-dataset", *DAMAGE]


# -- datasets ------------------------------------------------------------------------------


@pytest.mark.parametrize("name", ALL_BAD_DATASETS)
def test_info_refuses_a_bad_dataset(bad_datasets, name):
    path, words = bad_datasets[name]
    before = path.read_bytes()
    assert_refused(run("info", path), path, *words)
    assert_refused(run("info", path, "--check", "--json"), path, *words)
    assert path.read_bytes() == before  # read-only: the file is as it was


@pytest.mark.parametrize("name", ALL_BAD_DATASETS)
def test_every_dataset_reader_refuses_a_bad_dataset(bad_datasets, checkpoint, tmp_path, name):
    path, words = bad_datasets[name]
    kept = tmp_path / "kept"
    kept.mkdir()
    (kept / "s.json").write_text("an earlier split\n")
    (kept / "e.json").write_text("an earlier evaluation\n")
    before = snapshot(kept)
    assert_refused(run("split", "--data", path, "--folds", "2", "--out", kept / "s.json"), path, *words)
    assert_refused(run("evaluate", "--model", checkpoint, "--data", path, "--json", kept / "e.json"), path, *words)
    assert_refused(run("evaluate", "--model", checkpoint, "--data", path, "--json", tmp_path / "new.json"),
                   path, *words)
    assert_refused(run("train", "--data", path, "--out", tmp_path / "run", "--epochs", "1", *FAST), path, *words)
    assert_refused(run("cv", "--data", path, "--folds", "2", "--out", tmp_path / "cv", "--epochs", "1", *FAST),
                   path, *words)
    assert_refused(run("track", "--data", path, "--policy", "oracle", "--episodes", "1", "--steps", "1",
                       "--workers", "1", "--out", tmp_path / "track"), path, *words)
    assert snapshot(kept) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["kept"]  # no run folder, no new JSON


def test_check_lists_problems_and_never_raises(bad_datasets, tiny_dataset, tmp_path):
    """check() on raw handles (not opened with open_pairs) reports, and open_pairs refuses."""
    for name in ["not-a-dataset", *DAMAGE]:
        path, _ = bad_datasets[name]
        with h5py.File(path, "r") as handle:
            problems = check(handle)
        assert problems and all(isinstance(p, str) and "\n" not in p for p in problems), name
    with h5py.File(tiny_dataset, "r") as handle:
        assert check(handle) == []


def test_content_problems_stay_for_info_check(tiny_dataset, tmp_path):
    """A missing placement attribute or a short position is info --check's to report (exit 1)."""
    path = modified(tiny_dataset, tmp_path / "content.h5", lambda f: f["positions/01"].attrs.__delitem__("forward_m"))
    with h5py.File(path, "r+") as f:
        for name in list(f["positions/02"]):
            data = f["positions/02"][name][()]
            del f["positions/02"][name]
            f["positions/02"][name] = data[:2]
    plain = run("info", path)
    assert plain.exit_code == 0, plain.output
    result = run("info", path, "--check")
    assert result.exit_code == 1, result.output
    assert "position 01: attribute forward_m missing" in result.stderr
    assert "position 02: 2 pairs, the config says 3" in result.stderr
    assert "Traceback" not in result.output


def test_a_folder_and_a_missing_dataset(tmp_path):
    assert_refused(run("info", tmp_path), tmp_path, "is a folder")
    assert_refused(run("info", tmp_path / "none.h5"), tmp_path / "none.h5", "does not exist")


def test_open_pairs_closes_what_it_refuses(bad_datasets):
    path, _ = bad_datasets["unequal-lengths"]
    with pytest.raises(UserInputError):
        open_pairs(path)
    with h5py.File(path, "r+"):  # would fail if a handle were left open with another mode
        pass


# -- split files ---------------------------------------------------------------------------


@pytest.fixture(scope="module")
def good_split(learnable_dataset, tmp_path_factory) -> dict:
    with open_pairs(learnable_dataset) as handle:
        fingerprint = dataset_fingerprint(handle)
    return {"format": "deeptrack-split", "version": 1, "dataset": str(learnable_dataset),
            "fingerprint": fingerprint, "seed": 0, "folds": [["00", "02"], ["01", "03"]]}


BAD_FOLDS = {
    "no-folds": (None, ["'folds' must be a list"]),
    "folds-a-string": ("00,01", ["'folds' must be a list"]),
    "fold-a-string": ([["00", "01"], "02"], ["'folds' must be a list"]),
    "numbers": ([[0, 1], [2, 3]], ["'folds' must be a list", "position names"]),
    "one-fold": ([["00", "01", "02", "03"]], ["at least 2"]),
    "empty-fold": ([["00", "01"], []], ["non-empty"]),
    "in-two-folds": ([["00", "01"], ["01", "02"]], ["position 01 is in fold 1 and fold 2"]),
    "not-in-dataset": ([["00", "07"], ["01", "02"]], ["positions 07", "does not have"]),
}


@pytest.mark.parametrize("name", list(BAD_FOLDS))
def test_split_files_with_bad_folds(learnable_dataset, good_split, tmp_path, name):
    folds, words = BAD_FOLDS[name]
    payload = dict(good_split)
    if folds is None:
        del payload["folds"]
    else:
        payload["folds"] = folds
    split = tmp_path / "split.json"
    split.write_text(json.dumps(payload))
    assert_refused(run("cv", "--data", learnable_dataset, "--split", split, "--out", tmp_path / "cv", "--epochs", "1",
                       *FAST), split, *words)
    train = run("train", "--data", learnable_dataset, "--split", split, "--out", tmp_path / "run", "--epochs", "1",
                *FAST)
    assert_refused(train, split, *words)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["split.json"]


@pytest.mark.parametrize(("content", "words"), [
    (b"these are words, not JSON\n", ["is not JSON"]),
    (np.random.default_rng(3).bytes(500), ["is not JSON"]),
    (b'[["00"], ["01"]]', ["not a deeptrack split file"]),
    (b'{"format": "deeptrack-split", "fingerprint": "0000", "folds": [["00"], ["01"]]}', ["another dataset"]),
], ids=["text", "random-bytes", "json-list", "other-fingerprint"])
def test_split_files_that_are_not_split_files(learnable_dataset, tmp_path, content, words):
    split = tmp_path / "split.json"
    split.write_bytes(content)
    result = run("train", "--data", learnable_dataset, "--split", split, "--out", tmp_path / "run", *FAST)
    assert_refused(result, split, *words)
    assert not (tmp_path / "run").exists()


def test_load_split_accepts_a_good_split_and_checks_names(good_split, tmp_path):
    split = tmp_path / "split.json"
    split.write_text(json.dumps(good_split))
    assert load_split(split, good_split["fingerprint"], ["00", "01", "02", "03"])["folds"] == good_split["folds"]
    with pytest.raises(UserInputError, match="does not have"):
        load_split(split, good_split["fingerprint"], ["00", "01"])


# -- checkpoints ---------------------------------------------------------------------------


class Exploit:
    def __reduce__(self):
        return (print, ("this ran code",))


def _resaved(checkpoint: Path, path: Path, change) -> Path:
    payload = torch.load(checkpoint, weights_only=True)
    change(payload)
    torch.save(payload, path)
    return path


def _other_shape(payload):
    key = next(iter(payload["state_dict"]))
    payload["state_dict"][key] = torch.zeros(2, 2)


def _wider_model(payload):
    payload["model_config"] = {**payload["model_config"], "merge_channels": payload["model_config"]["merge_channels"]
                               * 2}


def _first_key_dropped(payload):
    payload["state_dict"].pop(next(iter(payload["state_dict"])))


BAD_CHECKPOINTS = {  # name -> (maker(good, path), words)
    "text": (lambda good, p: text_file(p), ["not a readable checkpoint"]),
    "random-bytes": (lambda good, p: random_bytes(p), ["not a"]),
    "truncated": (lambda good, p: first_half(good, p), ["not a readable checkpoint", "truncated"]),
    "pickled-code": (lambda good, p: torch.save({"format": "deeptrack-checkpoint", "x": Exploit()}, p) or p,
                     ["needs pickled code"]),
    "raw-pickle": (lambda good, p: p.write_bytes(pickle.dumps(Exploit())) and p, ["not a checkpoint"]),
    "foreign-torch-file": (lambda good, p: torch.save({"weights": torch.zeros(3)}, p) or p,
                           ["not a deeptrack checkpoint"]),
    "no-state-dict": (lambda good, p: _resaved(good, p, lambda c: c.pop("state_dict")), ["lacks state_dict"]),
    "no-classes": (lambda good, p: _resaved(good, p, lambda c: c.pop("classes")), ["lacks classes"]),
    "no-model-config": (lambda good, p: _resaved(good, p, lambda c: c.pop("model_config")), ["lacks model_config"]),
    "model-config-unknown-field": (
        lambda good, p: _resaved(good, p, lambda c: c["model_config"].update(colour="red")),
        ["model_config does not build a network"]),
    "model-config-too-small": (
        lambda good, p: _resaved(good, p, lambda c: c["model_config"].update(input_size=4)),
        ["model_config does not build a network", "too small"]),
    "model-config-negative": (
        lambda good, p: _resaved(good, p, lambda c: c["model_config"].update(merge_channels=-3)),
        ["model_config does not build a network"]),
    "weights-of-another-model": (lambda good, p: _resaved(good, p, _wider_model),
                                 ["weights do not fit", "of another shape"]),
    "weight-of-another-shape": (lambda good, p: _resaved(good, p, _other_shape),
                                ["weights do not fit", "(2, 2)"]),
    "weight-missing": (lambda good, p: _resaved(good, p, _first_key_dropped), ["weights do not fit", "1 missing"]),
    "weight-extra": (lambda good, p: _resaved(good, p, lambda c: c["state_dict"].update(extra=torch.zeros(1))),
                     ["weights do not fit", "1 unexpected"]),
    "state-dict-a-tensor": (lambda good, p: _resaved(good, p, lambda c: c.update(state_dict=torch.zeros(3))),
                            ["weights do not fit", "not a table of weights"]),
    "classes-flat": (lambda good, p: _resaved(good, p, lambda c: c.update(classes=torch.zeros(4))),
                     ["class table has shape (4,)"]),
    "classes-text": (lambda good, p: _resaved(good, p, lambda c: c.update(classes="fast, slow")),
                     ["class table is not a table of numbers"]),
    "classes-other-count": (lambda good, p: _resaved(good, p, lambda c: c.update(classes=torch.zeros(3, 2))),
                            ["3 rows but the network 2 outputs"]),
    "collect-config-unknown-field": (
        lambda good, p: _resaved(good, p, lambda c: c.update(collect_config={"colour": "red"})),
        ["collect_config does not describe a collection"]),
}


@pytest.fixture(scope="module")
def bad_checkpoints(checkpoint, tmp_path_factory) -> dict[str, tuple[Path, list[str]]]:
    folder = tmp_path_factory.mktemp("bad_checkpoints")
    return {name: (make(checkpoint, folder / f"{name}.pt"), words) for name, (make, words) in BAD_CHECKPOINTS.items()}


@pytest.mark.parametrize("name", list(BAD_CHECKPOINTS))
def test_evaluate_refuses_a_bad_checkpoint_and_writes_nothing(bad_checkpoints, learnable_dataset, tmp_path, name):
    path, words = bad_checkpoints[name]
    kept = tmp_path / "e.json"
    kept.write_text("an earlier evaluation\n")
    result = run("evaluate", "--model", path, "--data", learnable_dataset, "--json", kept,
                 "--gallery", tmp_path / "g.png", "--confusion", tmp_path / "c.png")
    assert "this ran code" not in result.output
    assert_refused(result, path, *words)
    assert kept.read_text() == "an earlier evaluation\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["e.json"]


@pytest.mark.parametrize("name", list(BAD_CHECKPOINTS))
def test_track_refuses_a_bad_checkpoint_before_any_work(bad_checkpoints, tmp_path, name):
    path, words = bad_checkpoints[name]
    result = run("track", "--model", path, "--policy", "model", "--episodes", "1", "--steps", "1", "--workers", "1",
                 "--out", tmp_path / "t")
    assert "this ran code" not in result.output
    assert_refused(result, path, *words)
    assert not (tmp_path / "t").exists()


def test_the_good_checkpoint_still_loads(checkpoint, learnable_dataset, tmp_path):
    payload = load_checkpoint(checkpoint)
    model_from_checkpoint(payload)
    result = run("evaluate", "--model", checkpoint, "--data", learnable_dataset, "--json", tmp_path / "e.json")
    assert result.exit_code == 0, result.output
    assert json.loads((tmp_path / "e.json").read_text())["pairs"] == 48


def test_model_from_checkpoint_checks_a_payload_it_is_handed(checkpoint):
    """A payload that did not come through load_checkpoint is checked again, not trusted."""
    payload = load_checkpoint(checkpoint)
    _other_shape(payload)
    with pytest.raises(UserInputError, match="weights do not fit"):
        model_from_checkpoint(payload)


# -- class files and scenario files: one 'v, w' parser -------------------------------------


BAD_VW_LINES = [
    ("0.2, 0.0\n0.5\n", ["line 2", "expected 'v, w'"]),
    ("0.2, 0.0\nfast, left\n", ["line 2", "expected 'v, w'", "'fast, left'"]),
    ("# header\n\n0.2, 0.0, 0.1\n", ["line 3", "expected 'v, w'"]),
    ("0.2; 0.0\n", ["line 1", "expected 'v, w'"]),
    ("nan, 0.0\n", ["line 1", "expected 'v, w'"]),
]
VW_IDS = ["one-value", "words", "three-values", "semicolon", "nan"]


@pytest.mark.parametrize(("text", "words"), BAD_VW_LINES, ids=VW_IDS)
def test_class_files_with_bad_lines(tmp_path, text, words):
    classes = tmp_path / "classes.txt"
    classes.write_text(text)
    result = run("collect", "--out", tmp_path / "d.h5", "--positions", "1", "--pairs", "1", "--classes", classes, *TINY)
    assert_refused(result, classes, "class file", *words)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["classes.txt"]


@pytest.mark.parametrize(("text", "words"), BAD_VW_LINES, ids=VW_IDS)
def test_scenario_files_with_bad_lines(tiny_dataset, tmp_path, text, words):
    script = tmp_path / "s.txt"
    script.write_text(text)
    result = run("track", "--data", tiny_dataset, "--policy", "oracle", "--scenario", "file",
                 "--scenario-file", script, "--out", tmp_path / "t")
    assert_refused(result, script, "scenario file", *words)
    assert not (tmp_path / "t").exists()


BINARY = [
    np.random.default_rng(11).bytes(600),
    b"0.2, 0.0\n\xff\xfe\x00\x01 0.5, 0.0\n",  # starts as text, is not UTF-8
    b"0.2, 0.0\n0.5,\x00 0.0\n",  # valid UTF-8 with a NUL: a binary file
]


@pytest.mark.parametrize("content", BINARY, ids=["random-bytes", "not-utf8", "nul-byte"])
def test_binary_class_and_scenario_files(tiny_dataset, tmp_path, content):
    classes = tmp_path / "classes.bin"
    classes.write_bytes(content)
    result = run("collect", "--out", tmp_path / "d.h5", "--positions", "1", "--pairs", "1", "--classes", classes, *TINY)
    assert_refused(result, classes, "not a text file")
    assert not (tmp_path / "d.h5").exists()
    result = run("track", "--data", tiny_dataset, "--policy", "oracle", "--scenario", "file",
                 "--scenario-file", classes, "--out", tmp_path / "t")
    assert_refused(result, classes, "not a text file")
    assert not (tmp_path / "t").exists()


def test_class_file_json_that_is_not_a_table(tmp_path):
    for text in ("[[0.2, 0.0], [0.5", '[[0.2, 0.0], ["fast", 0.1]]', "[[0.2, 0.0], [0.5]]"):
        classes = tmp_path / "classes.json"
        classes.write_text(text)
        result = run("collect", "--out", tmp_path / "d.h5", "--positions", "1", "--pairs", "1", "--classes", classes,
                     *TINY)
        assert_refused(result, classes, "not a JSON list of [v, w] pairs")


def test_class_and_scenario_files_share_one_syntax(tmp_path):
    text = "v,w\n# slow then fast\n\n0.2, 0.0   # a comment after the values\n0.5 0.1\n  0.3,-0.1\n"
    path = tmp_path / "rows.txt"
    path.write_text(text)
    expected = [[0.2, 0.0], [0.5, 0.1], [0.3, -0.1]]
    np.testing.assert_allclose(load_class_file(path), expected)
    np.testing.assert_allclose(load_scenario_file(path, (0.0, 0.5), (-0.3, 0.3)), expected)
    np.testing.assert_allclose(parse_vw_lines(path, "rows"), expected)
    path.write_text("v w\n0.2 0.0\n0.5 0.0\n")  # a space-separated header is a header for both
    np.testing.assert_allclose(load_class_file(path), [[0.2, 0.0], [0.5, 0.0]])
    np.testing.assert_allclose(load_scenario_file(path, (0.0, 0.5), (-0.3, 0.3)), [[0.2, 0.0], [0.5, 0.0]])
    (tmp_path / "table.json").write_text("[[0.2, 0.0], [0.5, 0.0]]")  # JSON: class files only
    np.testing.assert_allclose(load_class_file(tmp_path / "table.json"), [[0.2, 0.0], [0.5, 0.0]])
    with pytest.raises(UserInputError, match="line 1"):
        load_scenario_file(tmp_path / "table.json", (0.0, 0.5), (-0.3, 0.3))


def test_scenario_rows_outside_the_ranges_name_their_line(tmp_path):
    path = tmp_path / "s.txt"
    path.write_text("0.2, 0.0\n\n0.2, 0.9\n")
    with pytest.raises(UserInputError, match=r"scenario file .*s\.txt, line 3: \[0\.2, 0\.9\] is outside"):
        load_scenario_file(path, (0.0, 0.5), (-0.3, 0.3))


@pytest.mark.parametrize("option, words", [
    (["--follow-worlds", "mars"], "--follow-worlds 'mars' is unknown"),
    (["--scenarios", "nosuch"], "--scenarios 'nosuch' is unknown"),
    (["--follow-scenarios", "spiral"], "--follow-scenarios 'spiral' is unknown"),
])
def test_reproduce_refuses_an_unknown_choice_before_any_stage_runs(option, words, tmp_path):
    out = tmp_path / "r"
    result = run("reproduce", "--quick", "--out", out, *option)
    assert result.exit_code == 2, result.output
    lines = [line for line in result.output.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("Error:") and words in lines[0]
    assert not out.exists()
