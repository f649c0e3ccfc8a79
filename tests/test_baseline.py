"""The baseline without learning: the arc inversion, the detector's poses, the folds of cv, bad input."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from typer.testing import CliRunner

from deeptrack_cli.baseline.evaluate import run_baseline
from deeptrack_cli.baseline.reading import BASE_BOTTOM, PairReader
from deeptrack_cli.cli.main import app
from deeptrack_cli.configs.baseline import BaselineConfig
from deeptrack_cli.configs.collect import CollectConfig, collect_config_from_dict
from deeptrack_cli.data.collect import collect
from deeptrack_cli.data.dataset import open_pairs, root_config
from deeptrack_cli.data.layout import POSITIONS_GROUP
from deeptrack_cli.data.split import split_payload
from deeptrack_cli.files import write_json
from deeptrack_cli.sim.pose import arc_endpoint, arc_velocity, relative
from tests.test_bad_input import assert_refused

runner = CliRunner()
# The detector's pose against the truth, in pixels of the ground row (depth) and of the image column (lateral):
# at the tiny 64x48 images it is within 1.15 px of both (measured), one row there being 0.08 m of depth at 1 m
# and 1.2 m at 4.5 m. A missing camera offset or a lateral sign costs more than 1.5 px.
POSE_TOLERANCE_PX = 1.5
# At 640x480 (measured: within 0.028 m, 0.002 m/s and 0.015 rad/s on the pairs below) the finer terms show:
# leaving out the base radius, its height above the floor or the drive wheels costs 0.1-0.2 m.
FULL_SIZE_POSE_M = 0.05
FULL_SIZE_VELOCITY = (0.01, 0.03)  # m/s, rad/s


def run(*args):
    return runner.invoke(app, [str(a) for a in args])


@pytest.mark.parametrize("v, w", [(0.3, 0.0), (0.2, 0.3), (0.5, -0.3), (0.05, 0.25), (0.4, 1.5)])
@pytest.mark.parametrize("start", [(0.0, 0.0, 0.0), (1.5, -0.3, 0.0), (-2.0, 1.0, 2.5)])
def test_the_arc_between_two_poses_gives_back_the_velocity_exactly(v, w, start):
    seconds = 4.0
    start = np.asarray(start)
    forward, left, _ = arc_endpoint(v, w, seconds)
    c, s = math.cos(start[2]), math.sin(start[2])
    end = start[:2] + np.array([c * forward - s * left, s * forward + c * left])
    assert arc_velocity(start, end, seconds) == pytest.approx([v, w], abs=1e-12)


def test_the_detected_pose_is_within_a_pixel_and_a_half_of_the_truth(tiny_dataset):
    with open_pairs(tiny_dataset) as handle:
        collect = collect_config_from_dict(root_config(handle))
        reader = PairReader.for_collection(collect, handle.attrs["classes"])
        camera = reader.camera
        checked = 0
        for name in sorted(handle[POSITIONS_GROUP]):
            group = handle[POSITIONS_GROUP][name]
            for i in np.flatnonzero(group["target_visible"][()]):
                reading = reader.read(group["image1"][i], group["image2"][i])
                assert reading.found, (name, i)
                for estimate, key in ((reading.before, "before"), (reading.after, "after")):
                    forward, left, _ = relative(group["follower_pose"][i], group[f"target_pose_{key}"][i])
                    depth = forward - camera.mount_x
                    row = depth ** 2 / (camera.focal_px * (camera.mount_z - BASE_BOTTOM))  # m of depth a row
                    error = estimate - np.array([forward, left])
                    column = depth / camera.focal_px + abs(error[0] * left / depth)  # lateral follows the depth
                    assert abs(error[0]) <= POSE_TOLERANCE_PX * row, (name, i, key, error, row)
                    assert abs(error[1]) <= POSE_TOLERANCE_PX * column, (name, i, key, error, column)
                    checked += 1
    assert checked == 18  # every pair of the tiny dataset shows the target in both frames


@pytest.fixture(scope="module")
def full_size_pairs(tmp_path_factory):
    """2 pairs at the nearest and 2 at the farthest placement, at the paper's 640x480 (a second to collect)."""
    out = tmp_path_factory.mktemp("full") / "full.h5"
    collect(CollectConfig(positions=2, pairs=4, out=str(out), workers=1))
    return out


def test_at_full_size_the_pose_is_within_centimetres_and_the_velocity_close(full_size_pairs):
    with open_pairs(full_size_pairs) as handle:
        reader = PairReader.for_collection(collect_config_from_dict(root_config(handle)), handle.attrs["classes"])
        for name in sorted(handle[POSITIONS_GROUP]):
            group = handle[POSITIONS_GROUP][name]
            for i in range(group["label"].shape[0]):
                reading = reader.read(group["image1"][i], group["image2"][i])
                for estimate, key in ((reading.before, "before"), (reading.after, "after")):
                    truth = relative(group["follower_pose"][i], group[f"target_pose_{key}"][i])[:2]
                    assert np.abs(estimate - truth).max() <= FULL_SIZE_POSE_M, (name, i, key, estimate, truth)
                error = np.abs(reading.velocity - group["velocity"][i])
                assert (error <= FULL_SIZE_VELOCITY).all(), (name, i, reading.velocity, group["velocity"][i])
                assert reading.label == group["label"][i]


def test_the_baseline_scores_every_fold_and_writes_its_run_folder(tiny_dataset, tmp_path):
    result = run_baseline(BaselineConfig(data=str(tiny_dataset), folds=3, split_seed=0, out=str(tmp_path / "b")))
    assert len(result.per_fold) == 3 and sum(f.pairs for f in result.per_fold) == result.overall.pairs == 9
    for figures in [*result.per_fold, result.overall]:
        assert 0.0 <= figures.accuracy <= 1.0 and 0.0 <= figures.not_found <= 1.0
        assert math.isfinite(figures.v_rmse) and math.isfinite(figures.w_rmse)
    assert result.overall.accuracy > 0.5  # 6 of 9 measured; the fallback alone would answer one class
    for name in ("baseline.json", "baseline.csv", "pairs.csv", "confusion.png", "split.json", "config.json"):
        assert (tmp_path / "b" / name).stat().st_size > 0
    payload = json.loads((tmp_path / "b" / "baseline.json").read_text())
    assert payload["accuracy_per_fold"] == result.accuracies and len(payload["per_fold"]) == 3
    assert json.loads((tmp_path / "b" / "config.json").read_text())["baseline"]["folds"] == 3


def test_the_folds_are_those_of_cv_for_the_same_seed(tiny_dataset, tmp_path, monkeypatch):
    from deeptrack_cli.train import cross_validation

    def no_training(config, info, folds, k, train, test, folder, on_progress=None):  # cv's folds, not its network
        write_json(folder / f"fold_{k + 1}" / cross_validation.FOLD_RESULT,
                   {"held_out": folds[k], "predicted": [0] * len(test), "accuracy": 0.0})

    monkeypatch.setattr(cross_validation, "train_fold", no_training)
    cv = run("cv", "--data", tiny_dataset, "--folds", 3, "--split-seed", 1, "--preset", "tiny", "--out",
             tmp_path / "cv")
    assert cv.exit_code == 0, cv.output
    cv_folds = json.loads((tmp_path / "cv" / "split.json").read_text())["folds"]
    seeded = run("baseline", "--data", tiny_dataset, "--folds", 3, "--split-seed", 1, "--out", tmp_path / "seeded")
    assert seeded.exit_code == 0, seeded.output
    assert "baseline" in seeded.output and "paper (5 folds)" in seeded.output and "w RMSE" in seeded.output
    split = tmp_path / "split.json"
    assert run("split", "--data", tiny_dataset, "--folds", 3, "--seed", 1, "--out", split).exit_code == 0
    from_file = run("baseline", "--data", tiny_dataset, "--split", split, "--out", tmp_path / "from_file")
    assert from_file.exit_code == 0, from_file.output
    for out in ("seeded", "from_file"):
        assert json.loads((tmp_path / out / "baseline.json").read_text())["folds"] == cv_folds


def test_bad_input_is_one_line_and_exit_2(tiny_dataset, tiny_episodes, tmp_path):
    out = tmp_path / "out"
    assert_refused(run("baseline", "--data", tmp_path / "none.h5", "--out", out), tmp_path / "none.h5",
                   "does not exist")
    assert_refused(run("baseline", "--data", tiny_episodes, "--out", out), tiny_episodes, "continuous")
    foreign = tmp_path / "foreign.json"
    with open_pairs(tiny_dataset) as handle:
        positions = sorted(handle[POSITIONS_GROUP])
    write_json(foreign, split_payload(positions, 3, 0, "another.h5", "0123456789abcdef"))
    assert_refused(run("baseline", "--data", tiny_dataset, "--split", foreign, "--out", out), foreign,
                   "another dataset")
    assert not out.exists()  # refused before anything was written
    out.mkdir()
    line = assert_refused(run("baseline", "--data", tiny_dataset, "--out", out), out, "exists")
    assert "--resume" not in line  # baseline has none to suggest
