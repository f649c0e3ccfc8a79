"""The collector: file layout, labels, motion, visibility, determinism, resume."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import h5py
import numpy as np
import pytest

from deeptrack_cli.configs.collect import CollectConfig
from deeptrack_cli.configs.sim import SimConfig
from deeptrack_cli.data.collect import collect
from deeptrack_cli.data.dataset import check, open_pairs, summarize
from deeptrack_cli.data.layout import FORMAT_NAME, PAIR_DATASETS
from deeptrack_cli.data.shards import parts_folder
from deeptrack_cli.domain.classes import PAPER_CLASSES, nearest_class
from deeptrack_cli.sim.pose import arc_endpoint, relative
from deeptrack_cli.sim.scene import Scene
from tests.conftest import TINY_H, TINY_W, tiny_config


def read_all(path) -> dict[str, dict[str, np.ndarray]]:
    with h5py.File(path, "r") as handle:
        return {name: {d: group[d][()] for d in PAIR_DATASETS} for name, group in handle["positions"].items()}


def assert_same_data(a, b) -> None:
    left, right = read_all(a), read_all(b)
    assert left.keys() == right.keys()
    for name in left:
        for d in PAIR_DATASETS:
            np.testing.assert_array_equal(left[name][d], right[name][d], err_msg=f"{name}/{d}")


def test_layout_and_attributes(tiny_dataset):
    with h5py.File(tiny_dataset, "r") as f:
        assert f.attrs["format"] == FORMAT_NAME and f.attrs["format_version"] == 1
        config = json.loads(f.attrs["config"])
        assert config["positions"] == 3 and config["pairs"] == 9 and f.attrs["seed"] == 0
        np.testing.assert_allclose(f.attrs["classes"], PAPER_CLASSES)
        assert f.attrs["camera_intrinsics"].shape == (3, 3)
        assert json.loads(f.attrs["camera_pose"])["xyz_m"] == [-0.087, 0.0, 0.297]
        assert f.attrs["step_seconds"] == CollectConfig().step_seconds and "package_version" in f.attrs
        assert "git_commit" in json.loads(f.attrs["provenance"])
        assert sorted(f["positions"]) == ["00", "01", "02"]
        for group in f["positions"].values():
            assert {"forward_m", "lateral_m"} <= set(group.attrs)
            for name in ("image1", "image2"):
                assert group[name].shape == (3, TINY_H, TINY_W, 3) and group[name].dtype == np.uint8
                assert group[name].chunks == (1, TINY_H, TINY_W, 3) and group[name].compression == "gzip"
            assert group["label"].shape == (3,) and group["velocity"].shape == (3, 2)
            for name in ("follower_pose", "target_pose_before", "target_pose_after"):
                assert group[name].shape == (3, 3) and group[name].dtype == np.float32
            assert group["target_visible"].dtype == bool
    assert not parts_folder(tiny_dataset).exists()


def test_labels_are_the_nearest_class(tiny_dataset):
    with h5py.File(tiny_dataset, "r") as f:
        for group in f["positions"].values():
            np.testing.assert_array_equal(group["label"][()], nearest_class(PAPER_CLASSES, group["velocity"][()]))
            v, w = group["velocity"][()].T
            assert np.all((v > 0) & (v <= 0.5) & (w >= -0.3) & (w <= 0.3))


def test_check_passes_and_summary_counts(tiny_dataset):
    with open_pairs(tiny_dataset) as handle:
        assert check(handle) == []
        summary = summarize(handle)
    assert summary.pairs == 9 and summary.positions == 3 and summary.histogram.sum() == 9
    assert summary.visible_fraction == 1.0


def test_target_moves_by_v_t_and_turns_by_w_t(tiny_dataset):
    with h5py.File(tiny_dataset, "r") as f:
        step = f.attrs["step_seconds"]
        for group in f["positions"].values():
            for before, after, (v, w) in zip(group["target_pose_before"], group["target_pose_after"],
                                             group["velocity"], strict=True):
                moved = relative(before, after)
                np.testing.assert_allclose(moved, arc_endpoint(v, w, step), atol=0.01)
                assert moved[2] == pytest.approx(w * step, abs=0.01)


def test_target_placed_back_at_the_relative_placement(tiny_dataset):
    with h5py.File(tiny_dataset, "r") as f:
        for group in f["positions"].values():
            placement = [group.attrs["forward_m"], group.attrs["lateral_m"], 0.0]
            for follower, target in zip(group["follower_pose"], group["target_pose_before"], strict=True):
                np.testing.assert_allclose(relative(follower, target), placement, atol=2e-3)


def test_visibility_mask_follows_the_target():
    with Scene(SimConfig()) as scene:
        scene.follower.place(np.array([0.0, 0.0, 0.0]))
        scene.place_target_relative(1.5, 0.0)
        assert scene.capture()[1].any()
        scene.place_target_relative(-1.5, 0.0)  # behind the camera
        assert not scene.capture()[1].any()


def test_same_seed_same_data_whatever_the_worker_count(tiny_dataset, tmp_path):
    out = tmp_path / "two_workers.h5"
    collect(tiny_config(out, workers=2))
    assert_same_data(tiny_dataset, out)


def test_another_seed_gives_other_data(tiny_dataset, tmp_path):
    out = tmp_path / "seed1.h5"
    collect(tiny_config(out, seed=1, positions=1, pairs=3))
    with h5py.File(tiny_dataset, "r") as a, h5py.File(out, "r") as b:
        assert not np.array_equal(a["positions/00/velocity"][()], b["positions/00/velocity"][()])


def test_sigkilled_collection_resumes_to_the_uninterrupted_result(tiny_dataset, tmp_path):
    out = tmp_path / "killed.h5"
    command = [sys.executable, "-m", "deeptrack_cli.cli.main", "collect", "--positions", "3", "--pairs", "9",
               "--image-size", f"{TINY_W}x{TINY_H}", "--workers", "1", "--out", str(out)]
    process = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    first_shard = parts_folder(out) / "position_00.h5"
    deadline = time.monotonic() + 120
    while not first_shard.exists() and process.poll() is None and time.monotonic() < deadline:
        time.sleep(0.02)
    os.kill(process.pid, signal.SIGKILL)
    process.wait()
    assert first_shard.exists() and not out.exists(), "the kill should land mid-collection"
    result = collect(tiny_config(out))
    assert result.positions_resumed >= 1
    assert_same_data(tiny_dataset, out)
    assert not parts_folder(out).exists()


def test_class_sampling_sends_exact_class_velocities(tmp_path):
    out = tmp_path / "classes.h5"
    collect(tiny_config(out, sampling="classes", positions=1, pairs=4))
    with h5py.File(out, "r") as f:
        velocity, labels = f["positions/00/velocity"][()], f["positions/00/label"][()]
    np.testing.assert_allclose(velocity, np.asarray(PAPER_CLASSES, dtype=np.float32)[labels])
