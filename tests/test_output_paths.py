"""Issue 43, "nothing a user types loses a file": every command's outputs are checked before any work.

An output that is an input, two outputs on one path, a folder where a file goes, a path under a
file, a folder that is not writable, an empty name, an existing file without --overwrite: each
is one 'Error:' line and exit 2, and nothing already written is changed. A refused --resume
changes nothing in the run folder, a refused `train` or `collect` leaves nothing that blocks the
corrected command, and a seed outside 0..2**63 - 1 is refused on the command line and in the configs.
"""

from __future__ import annotations

import dataclasses
import os
import shutil
from pathlib import Path

import pytest
from typer.testing import CliRunner

from deeptrack_cli.cli.main import app
from deeptrack_cli.configs.baseline import BaselineConfig
from deeptrack_cli.configs.checks import SEED_MAX
from deeptrack_cli.configs.collect import CollectConfig
from deeptrack_cli.configs.reproduce import ReproduceConfig
from deeptrack_cli.configs.track import TrackConfig
from deeptrack_cli.configs.train import CVConfig, DaggerConfig, SplitConfig, TrainConfig
from deeptrack_cli.data import collect as collect_module
from deeptrack_cli.data.collect import collect
from deeptrack_cli.data.shards import CONFIG_NAME, parts_folder
from deeptrack_cli.errors import UserInputError
from deeptrack_cli.files import write_json
from deeptrack_cli.paths import check_outputs
from tests.conftest import TINY_H, TINY_W, tiny_config
from tests.test_bad_input import snapshot
from tests.test_hardening import one_line

runner = CliRunner()
ROOT = Path(__file__).resolve().parents[1]
FOLLOWER = ROOT / "models" / "follower.pt"
TINY = ["--image-size", f"{TINY_W}x{TINY_H}", "--workers", "1"]
FAST = ["--preset", "tiny", "--batch-size", "8", "--threads", "1", "--epochs", "1"]


def run(*args):
    return runner.invoke(app, [str(a) for a in args])


@pytest.fixture
def work(tiny_dataset, tmp_path) -> Path:
    """A folder holding a copy of the tiny dataset (d.h5), a stand-in checkpoint (m.pt) and a plain file."""
    shutil.copy(tiny_dataset, tmp_path / "d.h5")
    (tmp_path / "m.pt").write_bytes(b"a checkpoint the user keeps")
    (tmp_path / "plain").write_text("x")
    return tmp_path


# -- the one check, as a library call ---------------------------------------------------------


@pytest.mark.parametrize(("case", "words"), [
    ("is an input", ["is the file --data reads", "choose another --out"]),
    ("an input spelled otherwise", ["is the file --data reads"]),
    ("an input through a link", ["is the file --data reads"]),
    ("two outputs on one path", ["--json and --confusion are both"]),
    ("an output inside another", ["lie one inside the other"]),
    ("a folder", ["is a folder", "name a file in it"]),
    ("under a file", ["is a file, not a folder"]),
    ("empty", ["--out is empty"]),
    ("blank", ["--out is empty"]),
    ("a NUL character", ["holds a NUL character"]),
    ("exists without --overwrite", ["exists; pass --overwrite"]),
    ("a run folder that is a file", ["is a file, not a folder"]),
    ("not an image", ["names no image format"]),
])
def test_check_outputs_refuses(case, words, tmp_path):
    data = tmp_path / "d.h5"
    data.write_text("data")
    outputs, inputs, folders, overwrite = {"--out": tmp_path / "o.json"}, {"--data": data}, {}, None
    if case == "is an input":
        outputs = {"--out": data}
    elif case == "an input spelled otherwise":
        outputs = {"--out": f"{tmp_path}/../{tmp_path.name}/./d.h5"}
    elif case == "an input through a link":
        (tmp_path / "link.h5").symlink_to(data)
        outputs = {"--out": tmp_path / "link.h5"}
    elif case == "two outputs on one path":
        outputs = {"--json": tmp_path / "x.png", "--confusion": tmp_path / "x.png"}
    elif case == "an output inside another":
        outputs = {"--json": tmp_path / "a.json", "--gallery": tmp_path / "a.json" / "g.png"}
    elif case == "a folder":
        outputs = {"--out": tmp_path}
    elif case == "under a file":
        outputs = {"--out": data / "x.json"}
    elif case == "empty":
        outputs = {"--out": ""}
    elif case == "blank":
        outputs = {"--out": "  "}
    elif case == "a NUL character":
        outputs = {"--out": f"{tmp_path}/a\x00b.json"}
    elif case == "exists without --overwrite":
        (tmp_path / "o.json").write_text("{}")
        overwrite = False
    elif case == "a run folder that is a file":
        outputs, inputs, folders = {}, {}, {"--out": data}
    elif case == "not an image":
        outputs = {"--gallery": tmp_path / "gallery.txt"}
    before = snapshot(tmp_path)
    with pytest.raises(UserInputError) as refused:
        check_outputs(outputs, inputs, overwrite, folders=folders, images=("--gallery",))
    for word in words:
        assert word in str(refused.value), refused.value
    assert "\n" not in str(refused.value)
    assert snapshot(tmp_path) == before


def test_check_outputs_accepts_what_may_be_written(tmp_path):
    (tmp_path / "old.json").write_text("{}")
    check_outputs({"--out": tmp_path / "new" / "deeper" / "o.json"}, {"--data": tmp_path / "d.h5"})
    check_outputs({"--out": tmp_path / "old.json"}, {}, overwrite=True)
    check_outputs({"--out": tmp_path / "old.json"}, {}, overwrite=None)  # a command without --overwrite replaces
    check_outputs({"--json": None, "--gallery": tmp_path / "g.png"}, {"--model": None}, images=("--gallery",))
    check_outputs({}, folders={"--out": tmp_path})  # an existing run folder: the command's own rule
    assert sorted(p.name for p in tmp_path.iterdir()) == ["old.json"]  # nothing made


def test_a_folder_not_writable_is_refused(tmp_path, monkeypatch):
    """Root may write in a read-only folder, so the check (os.access) is made to answer as for a user."""
    locked = tmp_path / "ro"
    locked.mkdir()
    real_access = os.access
    monkeypatch.setattr(os, "access", lambda p, mode: Path(p) != locked and real_access(p, mode))
    for outputs, folders in (({"--out": locked / "o.h5"}, {}), ({"--out": locked / "a" / "b.h5"}, {}),
                             ({}, {"--out": locked / "run"}), ({}, {"--out": locked})):
        with pytest.raises(UserInputError, match="not writable"):
            check_outputs(outputs, folders=folders)


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes in a read-only folder; the monkeypatched test covers it")
def test_a_really_read_only_folder_is_refused(tmp_path):
    locked = tmp_path / "ro"
    locked.mkdir()
    locked.chmod(0o500)
    try:
        with pytest.raises(UserInputError, match="not writable"):
            check_outputs({"--out": locked / "o.h5"})
    finally:
        locked.chmod(0o700)


# -- 1, 2: an output onto an input ------------------------------------------------------------


def test_split_onto_its_dataset_is_refused(work):
    before = snapshot(work)
    one_line(run("split", "--data", work / "d.h5", "--out", work / "d.h5", "--folds", "3"),
             "--out", "is the file --data reads")
    one_line(run("split", "--data", work / "d.h5", "--out", f"{work}/./d.h5", "--folds", "3"), "--data")
    assert snapshot(work) == before
    done = run("split", "--data", work / "d.h5", "--out", work / "splits.json", "--folds", "3")
    assert done.exit_code == 0, done.output


@pytest.mark.parametrize("flag", ["--json", "--confusion", "--scatter", "--gallery"])
def test_evaluate_onto_its_checkpoint_or_dataset_is_refused(flag, work):
    before = snapshot(work)
    suffix = ".png" if flag != "--json" else ""
    model = work / "m.pt"
    if suffix:  # an image output named like the checkpoint, so only the path check refuses it
        model = work / "m.png"
        model.write_bytes(b"a checkpoint the user keeps")
        before = snapshot(work)
    one_line(run("evaluate", "--model", model, "--data", work / "d.h5", flag, model), flag, "--model reads")
    assert snapshot(work) == before
    if flag == "--json":
        one_line(run("evaluate", "--model", model, "--data", work / "d.h5", flag, work / "d.h5"), "--data reads")
        assert snapshot(work) == before


def test_evaluate_with_two_outputs_on_one_path_is_refused(work):
    before = snapshot(work)
    one_line(run("evaluate", "--model", work / "m.pt", "--data", work / "d.h5", "--confusion", work / "x.png",
                 "--scatter", work / "x.png"), "--confusion and --scatter are both")
    assert snapshot(work) == before


def test_info_gallery_onto_the_dataset_is_refused(work):
    before = snapshot(work)
    one_line(run("info", work / "d.h5", "--gallery", work / "d.h5"), "--gallery", "is the dataset info reads")
    one_line(run("info", work / "d.h5", "--gallery", f"{work}/../{work.name}/d.h5"), "is the dataset info reads")
    assert snapshot(work) == before


# -- 3: a refused --resume changes nothing ------------------------------------------------------


def test_a_refused_resume_leaves_the_run_folder_as_it_was(tiny_dataset, tmp_path):
    out = tmp_path / "run"
    first = run("train", "--data", tiny_dataset, "--out", out, *FAST)
    assert first.exit_code == 0, first.output
    before = snapshot(out)
    line = one_line(run("train", "--data", tiny_dataset, "--out", out, *FAST[:2], "--batch-size", "4",
                        *FAST[4:], "--resume"), "other settings", "batch_size")
    assert "config.json" not in line
    assert snapshot(out) == before  # config.json still says what the folder holds
    again = run("train", "--config", out / "config.json", "--out", out, "--resume")  # its own config resumes it
    assert again.exit_code == 0, again.output


# -- 4: outputs under a file, in a folder not writable, folders for files -----------------------


COMMANDS = {  # command -> its arguments with OUT where the output goes
    "collect": ["collect", "--out", "OUT", "--positions", "1", "--pairs", "1", *TINY],
    "split": ["split", "--data", "DATA", "--out", "OUT", "--folds", "3"],
    "evaluate --json": ["evaluate", "--model", "MODEL", "--data", "DATA", "--json", "OUT"],
    "evaluate --confusion": ["evaluate", "--model", "MODEL", "--data", "DATA", "--confusion", "OUT"],
    "relabel": ["relabel", "--data", "DATA", "--classes", "grid16", "--out", "OUT"],
    "reproduce": ["reproduce", "--out", "OUT", "--quick"],
}


def _args(command: str, work: Path, out: Path) -> list[str]:
    names = {"OUT": str(out), "DATA": str(work / "d.h5"), "MODEL": str(work / "m.pt")}
    return [names.get(a, a) for a in COMMANDS[command]]


@pytest.mark.parametrize("case", ["under a file", "read-only folder"])
@pytest.mark.parametrize("command", list(COMMANDS))
def test_an_output_that_cannot_be_written_is_refused_before_any_work(command, case, work, monkeypatch):
    name = "x.png" if "confusion" in command else "x"
    if case == "under a file":
        out, words = work / "plain" / name, ["is a file, not a folder"]
    else:
        locked = work / "ro"
        locked.mkdir()
        out, words = locked / name, ["not writable"]
        real_access = os.access
        monkeypatch.setattr(os, "access", lambda p, mode: Path(p) != locked and real_access(p, mode))
    before = snapshot(work)
    one_line(run(*_args(command, work, out)), "--out" if command in ("collect", "split", "relabel", "reproduce")
             else command.split()[1], *words)
    assert snapshot(work) == before
    assert not parts_folder(out).exists()


@pytest.mark.parametrize("flag", ["--json", "--scatter", "--gallery", "--confusion"])
def test_evaluate_output_onto_a_folder_is_refused(flag, work):
    (work / "figures").mkdir()
    before = snapshot(work)
    one_line(run("evaluate", "--model", work / "m.pt", "--data", work / "d.h5", flag, work / "figures"),
             flag, "is a folder", "name a file in it")
    assert snapshot(work) == before


def test_info_gallery_onto_a_folder_or_no_image_is_refused(work):
    (work / "pictures").mkdir()
    before = snapshot(work)
    one_line(run("info", work / "d.h5", "--gallery", work / "pictures"), "--gallery", "is a folder")
    one_line(run("info", work / "d.h5", "--gallery", work / "gallery.txt"), "names no image format")
    assert snapshot(work) == before


def test_relabel_and_export_onto_an_existing_file_need_overwrite(work):
    (work / "out.h5").write_text("keep me")
    one_line(run("relabel", "--data", work / "d.h5", "--classes", "grid16", "--out", work / "out.h5"),
             "exists; pass --overwrite")
    one_line(run("export", "--model", FOLLOWER, "--out", FOLLOWER, "--overwrite"), "is the file --model reads")
    assert (work / "out.h5").read_text() == "keep me"


# -- 5: collect onto a folder or an empty name --------------------------------------------------


@pytest.mark.parametrize(("out", "words"), [("folder", ["is a folder"]), ("", ["--out is empty"])])
def test_collect_onto_a_folder_or_an_empty_name_is_refused_before_collecting(out, words, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    if out:
        (tmp_path / out).mkdir()
    before = sorted(p.name for p in tmp_path.rglob("*"))
    one_line(run("collect", "--out", out, "--overwrite", "--positions", "1", "--pairs", "1", *TINY), *words)
    assert sorted(p.name for p in tmp_path.rglob("*")) == before  # no '.parts' nor '..parts' folder


# -- 6: a refused command leaves nothing that blocks the corrected one ---------------------------


@pytest.mark.parametrize(("args", "words"), [
    (["--init", "NOTCKPT"], ["notes.txt", "not a checkpoint"]),
    (["--init", str(FOLLOWER)], ["--init", "another network"]),
    (["--preset", "follower-tiny"], ["follower-tiny"]),
])
def test_a_refused_train_makes_no_run_folder(args, words, tiny_dataset, tmp_path):
    out = tmp_path / "run"
    (tmp_path / "notes.txt").write_text("not a checkpoint")
    args = [str(tmp_path / "notes.txt") if a == "NOTCKPT" else a for a in args]
    fast = [a for a in FAST if a not in ("--preset", "tiny")] if "--preset" in args else FAST
    one_line(run("train", "--data", tiny_dataset, "--out", out, *fast, *args), *words)
    assert not out.exists()  # the corrected command is not told 'run folder exists'


def test_a_refused_collection_leaves_no_parts_that_block_the_corrected_one(tmp_path, monkeypatch):
    out = tmp_path / "d.h5"
    config = tiny_config(out, positions=1, pairs=1)

    def crash(*_args, **_kwargs):
        raise UserInputError("a worker refused")

    monkeypatch.setattr(collect_module, "_run_positions", crash)
    with pytest.raises(UserInputError, match="a worker refused"):
        collect(dataclasses.replace(config, seed=5))
    assert not parts_folder(out).exists()  # nothing finished, nothing kept
    monkeypatch.undo()
    parts = parts_folder(out)  # parts of another config, left by an older version, with no shard finished
    parts.mkdir()
    write_json(parts / CONFIG_NAME, dataclasses.replace(config, seed=5).to_dict())
    assert collect(config).pairs_collected == 1
    assert out.is_file() and not parts.exists()


# -- 7: seeds -----------------------------------------------------------------------------------


@pytest.mark.parametrize("seed", ["-1", "99999999999999999999999", str(SEED_MAX + 1)])
def test_collect_refuses_a_seed_outside_the_range_before_collecting(seed, tmp_path):
    out = tmp_path / "d.h5"
    one_line(run("collect", "--out", out, "--seed", seed, "--positions", "1", "--pairs", "1", *TINY),
             f"--seed {seed}", "whole number from 0 to", "2**63 - 1")
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("args", [
    ["split", "--seed", "-1"], ["train", "--seed", "-1"], ["cv", "--split-seed", "-1"], ["track", "--seed", "-3"],
    ["baseline", "--split-seed", str(2**64)], ["reproduce", "--split-seed", "-1"], ["dagger", "--eval-seed", "-1"],
])
def test_every_command_refuses_a_seed_outside_the_range(args, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    one_line(run(*args), args[1], "whole number from 0 to")
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize(("make", "name"), [
    (lambda seed: CollectConfig(seed=seed), "--seed"),
    (lambda seed: TrainConfig(seed=seed), "--seed"),
    (lambda seed: SplitConfig(seed=seed), "--seed"),
    (lambda seed: CVConfig(split_seed=seed), "--split-seed"),
    (lambda seed: TrackConfig(seed=seed), "--seed"),
    (lambda seed: BaselineConfig(split_seed=seed), "--split-seed"),
    (lambda seed: ReproduceConfig(split_seed=seed), "--split-seed"),
    (lambda seed: DaggerConfig(eval_seed=seed), "--eval-seed"),
])
def test_config_dataclasses_take_seeds_from_0_to_2_63_minus_1(make, name):
    make(0)
    make(SEED_MAX)
    for bad in (-1, SEED_MAX + 1, 1.5, True, "3"):
        with pytest.raises(UserInputError, match=f"{name} .* is not a seed"):
            make(bad)


def test_a_failure_under_a_progress_bar_leaves_only_its_error_line(capsys):
    """Point 8: the bar of work that fails part-way is taken down, so the one Error: line stands alone."""
    from deeptrack_cli.cli.common import ProgressReporter

    with pytest.raises(RuntimeError), ProgressReporter("collect", "pairs") as bar:
        bar(3, 10)
        raise RuntimeError("a worker failed")
    assert capsys.readouterr().err == ""
    with ProgressReporter("collect", "pairs") as bar:  # work that ends well still shows where it ended
        bar(10, 10)
    assert "10/10" in capsys.readouterr().err


def test_opencv_warnings_are_not_printed_before_a_commands_error_line():
    """Point 8: OpenCV's own warnings (a file it cannot read) stay silent under the command line."""
    import subprocess
    import sys

    script = "import deeptrack_cli.cli.main, cv2; cv2.imread('/no/such/image.png'); cv2.VideoCapture('/no/such.mp4')"
    quiet = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, env={
        key: value for key, value in os.environ.items() if key != "OPENCV_LOG_LEVEL"})
    assert quiet.returncode == 0 and quiet.stderr == "", quiet.stderr
