"""The collector: file layout, labels, motion, visibility, determinism, resume."""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time

import h5py
import numpy as np
import pytest

from deeptrack_cli.configs.collect import CollectConfig, with_image_size
from deeptrack_cli.configs.sim import SimConfig
from deeptrack_cli.data.collect import collect
from deeptrack_cli.data.dataset import check, open_pairs, summarize
from deeptrack_cli.data.layout import FORMAT_NAME, PAIR_DATASETS, PAIR_LABEL_DATASETS, PAIR_LABELS, dataset_fingerprint
from deeptrack_cli.data.protocol import frame_labels
from deeptrack_cli.data.robot_labels import ROBOT_COLUMNS
from deeptrack_cli.data.shards import parts_folder
from deeptrack_cli.domain.classes import PAPER_CLASSES, nearest_class
from deeptrack_cli.perception.truth import mask_box
from deeptrack_cli.sim.pose import arc_endpoint, relative
from deeptrack_cli.sim.scene import Scene
from deeptrack_cli.sim.silhouette import Silhouettes
from deeptrack_cli.sim.world import scene_robots, target_half
from tests.conftest import TINY_H, TINY_W, tiny_config


def read_all(path) -> dict[str, dict[str, np.ndarray]]:
    """Every dataset of every position (the robot labels too)."""
    with h5py.File(path, "r") as handle:
        return {name: {d: group[d][()] for d in group} for name, group in handle["positions"].items()}


def assert_same_data(a, b) -> None:
    left, right = read_all(a), read_all(b)
    assert left.keys() == right.keys()
    for name in left:
        assert left[name].keys() == right[name].keys() >= {*PAIR_DATASETS, *PAIR_LABEL_DATASETS}, name
        for d in left[name]:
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


def label_columns(rows: np.ndarray) -> dict[str, np.ndarray]:
    return {name: np.asarray(rows)[:, k] for k, name in enumerate(ROBOT_COLUMNS)}


def test_a_constructed_pair_labels_its_target_in_both_frames():
    """The target ahead drives one step of the protocol: each frame labels it, identity 0, with the box of its
    own pixels inside the frame, its true place and the command it drives; behind the camera nothing is labelled."""
    sim = with_image_size(SimConfig(), TINY_W, TINY_H)
    command = np.array([0.3, 0.1])
    with Scene(sim) as scene, Silhouettes(sim) as silhouettes:
        scene.follower.place(np.array([0.5, -0.3, 0.4]))
        before = scene.place_target_relative(1.5, 0.2)
        step = target_half(scene, command, 2.0)
        for ids, robots, target in ((step.ids1, step.robots1, before), (step.ids2, step.robots2, step.target_after)):
            row = label_columns(frame_labels(scene, ids, robots, silhouettes))
            mask = ids == scene.target.body
            assert list(row["identity"]) == [0] and row["pixels"][0] == mask.sum() > 20
            box = tuple(float(row[name][0]) for name in ("box_x", "box_y", "box_width", "box_height"))
            assert box == mask_box(mask)
            assert box[0] >= 0 and box[1] >= 0 and box[0] + box[2] <= TINY_W and box[1] + box[3] <= TINY_H
            place = [row[name][0] for name in ("forward", "left", "heading")]
            np.testing.assert_allclose(place, relative(step.follower_pose, target), atol=2e-3)
            np.testing.assert_allclose([row["v"][0], row["w"][0]], command)
            assert row["visible_share"][0] == 1.0  # nothing in the empty world stands in front of it
        scene.place_target_relative(-1.5, 0.0)  # behind the camera
        _, ids = scene.capture_ids()
        assert frame_labels(scene, ids, scene_robots(scene), silhouettes) == []


def test_every_pair_labels_the_target_in_both_frames(tiny_dataset):
    with h5py.File(tiny_dataset, "r") as f:
        for group in f["positions"].values():
            for (labels, counts), pose in zip(PAIR_LABELS, ("target_pose_before", "target_pose_after"), strict=True):
                np.testing.assert_array_equal(group[counts][()], 1)  # the empty world: the target, always in view
                row = label_columns(group[labels][()])
                assert np.all(row["identity"] == 0) and np.all(row["pixels"] >= 1)
                truth = [relative(f, t) for f, t in zip(group["follower_pose"], group[pose], strict=True)]
                np.testing.assert_allclose(np.stack([row["forward"], row["left"]], 1), np.array(truth)[:, :2],
                                           atol=1e-4)  # the placed pose, and the one the physics reads back
                np.testing.assert_allclose(np.stack([row["v"], row["w"]], 1), group["velocity"][()])
    with open_pairs(tiny_dataset) as handle:
        labels = summarize(handle).robot_labels
    assert labels == {"positions": 3, "frames": 18, "sightings": 18, "target": 18, "partly_hidden": 0,
                      "distractors": 0, "frames_with_target": 1.0, "frames_with_distractor": 0.0}


def test_a_file_collected_before_the_robot_labels_reads_as_before(tiny_dataset, tmp_path):
    older = tmp_path / "older.h5"
    shutil.copy(tiny_dataset, older)
    with h5py.File(older, "r+") as handle:
        for group in handle["positions"].values():
            for name in PAIR_LABEL_DATASETS:
                del group[name]
    with open_pairs(older) as handle, open_pairs(tiny_dataset) as labelled:
        assert check(handle) == []
        summary = summarize(handle)
        assert summary.robot_labels is None and summary.fingerprint == dataset_fingerprint(labelled)
        assert summary.histogram.tolist() == summarize(labelled).histogram.tolist()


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
