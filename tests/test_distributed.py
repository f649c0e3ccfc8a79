"""Data-parallel training under torchrun: two gloo ranks on the CPU write one run folder; bad worlds refused."""

from __future__ import annotations

import csv
import json
import subprocess
import sys

import numpy as np
import torch
from typer.testing import CliRunner

from deeptrack_cli.cli.main import app
from deeptrack_cli.train import distributed
from tests.test_collect_cli import assert_one_line_error

FAST = ["--preset", "tiny", "--batch-size", "8", "--threads", "1", "--lr-start", "0.05", "--lr-end", "0.005"]


def torchrun_train(ranks: int, *args) -> subprocess.CompletedProcess:
    command = [sys.executable, "-m", "torch.distributed.run", "--standalone", "--nproc-per-node", str(ranks),
               "-m", "deeptrack_cli", "train", *[str(a) for a in args]]
    return subprocess.run(command, capture_output=True, text=True, timeout=600)


def test_two_gloo_ranks_write_one_run_folder_that_resumes(learnable_dataset, tmp_path):
    runs = tmp_path / "runs"
    out = runs / "ddp"
    args = ["--data", learnable_dataset, *FAST, "--val-positions", "3", "--out", out]
    # `train --nproc 2` starts torchrun itself
    done = subprocess.run([sys.executable, "-m", "deeptrack_cli", "train", *[str(a) for a in args], "--epochs", "2",
                           "--nproc", "2"], capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-3000:]
    assert [p.name for p in runs.iterdir()] == ["ddp"]  # one run folder, written by rank 0
    config = json.loads((out / "config.json").read_text())
    assert config["distributed"] == {"world_size": 2, "process_group": "gloo", "batch_size_per_rank": 4}
    rows = list(csv.DictReader((out / "results.csv").open()))
    assert [row["epoch"] for row in rows] == ["1", "2"] and all(np.isfinite(float(r["val_accuracy"])) for r in rows)
    assert done.stdout.count("run folder") == 1  # rank 0 alone prints
    first = torch.load(out / "weights" / "last.pt", weights_only=True)
    assert first["epoch"] == 2 and (out / "weights" / "best.pt").is_file() and (out / "curves.png").is_file()
    # resumable under a hand-started torchrun: the same settings continue from weights/last.pt
    again = torchrun_train(2, *args, "--epochs", "2", "--resume")
    assert again.returncode == 0, again.stderr[-3000:]
    assert list(csv.DictReader((out / "results.csv").open())) == rows


def test_each_rank_trains_its_own_shard_of_the_seeded_order(monkeypatch):
    order = np.random.default_rng(0).permutation(7)
    shards = []
    for rank in range(3):
        monkeypatch.setenv("WORLD_SIZE", "3")
        monkeypatch.setenv("RANK", str(rank))
        shards.append(distributed.shard(order))
    assert all(len(s) == distributed.rank_count(7) == 3 for s in shards)
    assert set(np.concatenate(shards)) == set(order)  # every pair is trained, 2 of them twice (padding)


def test_more_ranks_than_training_positions_is_one_line_and_nothing_written(learnable_dataset, tmp_path,
                                                                           monkeypatch):
    monkeypatch.setenv("WORLD_SIZE", "3")
    monkeypatch.setenv("RANK", "0")
    out = tmp_path / "run"
    result = CliRunner().invoke(app, ["train", "--data", str(learnable_dataset), *FAST, "--train-positions", "0,1",
                                      "--out", str(out)])
    assert_one_line_error(result, "3 ranks", "2 training positions", "--nproc-per-node 2")
    assert not out.exists()
    odd = CliRunner().invoke(app, ["train", "--data", str(learnable_dataset), *FAST, "--batch-size", "10",
                                   "--out", str(out)])
    assert_one_line_error(odd, "--batch-size 10", "3 ranks")
    assert not out.exists()


def test_nproc_checks_the_world_before_any_rank_starts(learnable_dataset, tmp_path):
    out = tmp_path / "run"
    base = ["train", "--data", str(learnable_dataset), *FAST, "--out", str(out)]
    too_many = CliRunner().invoke(app, [*base, "--train-positions", "0,1", "--nproc", "3"])
    assert_one_line_error(too_many, "--nproc asks for 3 ranks", "2 training positions", "--nproc 2")
    odd = CliRunner().invoke(app, [*base, "--batch-size", "10", "--nproc", "3"])
    assert_one_line_error(odd, "--batch-size 10", "3 ranks")
    none = CliRunner().invoke(app, [*base, "--nproc", "0"])
    assert_one_line_error(none, "--nproc 0", "1 or more")
    assert not out.exists()
    out.mkdir()
    taken = CliRunner().invoke(app, [*base, "--nproc", "2"])
    assert_one_line_error(taken, "exists", "--resume")
    assert list(out.iterdir()) == []


def test_nproc_under_torchrun_is_refused(learnable_dataset, tmp_path, monkeypatch):
    monkeypatch.setenv("WORLD_SIZE", "2")
    monkeypatch.setenv("RANK", "0")
    out = tmp_path / "run"
    result = CliRunner().invoke(app, ["train", "--data", str(learnable_dataset), *FAST, "--nproc", "2",
                                      "--out", str(out)])
    assert_one_line_error(result, "--nproc starts torchrun itself", "leave it out")
    assert not out.exists()
