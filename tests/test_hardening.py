"""The cases a new user and a robot found: each answered with one 'Error:' line, exit 2, nothing changed."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import h5py
import pytest
from typer.testing import CliRunner

from deeptrack_cli.cli.main import app
from deeptrack_cli.configs.train import DaggerConfig, TrainConfig
from deeptrack_cli.runs import write_config
from tests.test_bad_input import assert_refused, snapshot

runner = CliRunner()
ROOT = Path(__file__).resolve().parents[1]
FOLLOWER = ROOT / "models" / "follower.pt"


def run(*args):
    return runner.invoke(app, [str(a) for a in args])


def one_line(result, *words: str) -> str:
    """Exit 2 and exactly one 'Error:' line on stderr, holding ``words``; no traceback."""
    assert result.exit_code == 2, result.output
    assert isinstance(result.exception, SystemExit), result.exception
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("Error:"), result.stderr
    for word in words:
        assert word in lines[0], lines[0]
    assert "Traceback" not in result.output
    return lines[0]


# -- parse errors and the banner -------------------------------------------------------------


@pytest.mark.parametrize(("args", "words"), [
    (["train", "--bogus"], ["--bogus", "deeptrack train --help"]),
    (["collect", "--episodes", "abc"], ["--episodes", "deeptrack collect --help"]),
    (["track", "--seconds", "soon"], ["--seconds"]),
    (["frobnicate"], ["frobnicate", "--help"]),
    (["info"], ["Missing argument"]),
])
def test_a_parse_error_is_one_line_not_a_box(args, words):
    result = runner.invoke(app, args, prog_name="deeptrack")
    line = one_line(result, *words)
    assert "╭" not in result.output and "Usage:" not in result.output, line


def test_no_command_prints_no_banner_and_version_is_one_line():
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    for args in (["--version"], ["info", "/nonexistent.h5"]):
        done = subprocess.run([sys.executable, "-m", "deeptrack_cli.cli.main", *args], capture_output=True,
                              text=True, env=env, cwd=ROOT, timeout=120)
        assert "pybullet" not in done.stdout + done.stderr, done
    assert done.returncode == 2 and len(done.stderr.strip().splitlines()) == 1, done.stderr


def test_the_simulator_import_is_silent_on_both_streams():
    code = "import deeptrack_cli.sim.bullet as b; print('ok', b.p.getAPIVersion() > 0)"
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          env={**os.environ, "PYTHONPATH": str(ROOT)}, cwd=ROOT, timeout=120)
    assert done.stdout == "ok True\n" and done.stderr == "", done


# -- export ----------------------------------------------------------------------------------


def test_export_refuses_an_existing_file_unless_overwrite(tmp_path):
    pytest.importorskip("onnxscript")
    out = tmp_path / "f.onnx"
    out.write_bytes(b"keep me")
    one_line(run("export", "--model", FOLLOWER, "--out", out), "exists", "--overwrite")
    assert out.read_bytes() == b"keep me"
    done = run("export", "--model", FOLLOWER, "--out", out, "--overwrite")
    assert done.exit_code == 0, done.output
    assert out.stat().st_size > 10_000
    assert done.stderr == "" and len(done.stdout.splitlines()) == 1, done.output  # no exporter chatter


@pytest.mark.parametrize("case", ["under a file", "a folder", "read-only folder"])
def test_export_refuses_an_out_it_cannot_write(case, tmp_path, monkeypatch):
    if case == "under a file":
        (tmp_path / "plain").write_text("x")
        out, word = tmp_path / "plain" / "f.onnx", "is a file"
    elif case == "a folder":
        out, word = tmp_path, "is a folder"
    else:
        (tmp_path / "ro").mkdir()
        out, word = tmp_path / "ro" / "f.onnx", "not writable"
        real_access = os.access
        monkeypatch.setattr(os, "access", lambda p, mode: Path(p) != tmp_path / "ro" and real_access(p, mode))
    before = snapshot(tmp_path)
    one_line(run("export", "--model", FOLLOWER, "--out", out), word, "--out")
    assert snapshot(tmp_path) == before


def test_a_run_folder_under_a_file_is_refused(tmp_path):
    (tmp_path / "plain").write_text("x")
    one_line(run("track", "--policy", "still", "--episodes", "1", "--steps", "1", "--out", tmp_path / "plain" / "t"),
             "is a file", "--out")
    assert (tmp_path / "plain").read_text() == "x"


# -- dagger --resume compares before it writes ------------------------------------------------


@pytest.mark.parametrize(("option", "value", "setting"), [
    ("--seed", "5", "train.seed"), ("--preset", "follower-tiny", "train.preset"), ("--episodes", "3", "episodes"),
])
def test_dagger_resume_with_other_settings_is_refused_before_anything_is_written(option, value, setting,
                                                                                  tiny_episodes, tmp_path):
    folder = tmp_path / "d"
    stored = DaggerConfig(data=str(tiny_episodes), out=str(folder), episodes=2,
                          train=TrainConfig(preset="follower", batch_size=8))
    folder.mkdir()
    write_config(folder, {"dagger": stored.to_dict()})
    before = snapshot(folder)
    result = run("dagger", "--data", tiny_episodes, "--out", folder, "--episodes", "2", "--batch-size", "8",
                 "--resume", option, value)
    line = one_line(result, setting, "other settings")
    assert "--overwrite" not in line
    assert snapshot(folder) == before  # config.json still says what the folder holds


def test_dagger_resume_with_a_foreign_config_is_refused(tiny_episodes, tmp_path):
    folder = tmp_path / "d"
    folder.mkdir()
    (folder / "config.json").write_text(json.dumps({"train": {}}))
    one_line(run("dagger", "--data", tiny_episodes, "--out", folder, "--resume"), "not a DAgger run")


# -- a continuous file with an episode removed -----------------------------------------------


def test_train_refuses_a_continuous_file_missing_an_episode(tiny_episodes, tmp_path):
    damaged = tmp_path / "follow.h5"
    shutil.copy(tiny_episodes, damaged)
    with h5py.File(damaged, "a") as handle:
        del handle["episodes"]["0001"]
    out = tmp_path / "run"
    assert_refused(run("train", "--data", damaged, "--out", out, "--preset", "follower-tiny", "--epochs", "1"),
                   damaged, "2 episodes, the config asks for 3")
    assert not out.exists()
    assert_refused(run("evaluate", "--model", FOLLOWER, "--data", damaged), damaged, "2 episodes")
    check = run("info", damaged, "--check")  # info opens it, to list what is wrong
    assert check.exit_code == 1 and "2 episodes, the config asks for 3" in check.stderr, check.output
