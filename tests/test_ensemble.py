"""Several pair networks as one checkpoint (`deeptrack combine`): every consumer averages their answers."""

from __future__ import annotations

import json
import shutil

import h5py
import numpy as np
import pytest
import torch

from deeptrack_cli.errors import UserInputError
from deeptrack_cli.model.checkpoint import (
    load_checkpoint,
    model_digest,
    model_from_checkpoint,
    models_from_checkpoint,
    write_ensemble,
)
from deeptrack_cli.model.ensemble import EnsemblePredictor, average_answers
from deeptrack_cli.model.inference import PairPredictor, class_probabilities, predict_pairs
from deeptrack_cli.model.network import CLASS_LOGITS, VELOCITY
from deeptrack_cli.model.runtime import pick_runtime
from deeptrack_cli.train.pairs import load_pairs
from tests.test_collect_cli import assert_one_line_error, run

FAST = ["--preset", "tiny", "--batch-size", "8", "--threads", "1", "--epochs", "1"]


@pytest.fixture(scope="module")
def members(tiny_dataset, tmp_path_factory):
    """Two tiny networks on the same data: one sees the whole band, one a window around the target."""
    root = tmp_path_factory.mktemp("members")
    with h5py.File(tiny_dataset, "r") as handle:
        held_out = sorted(handle["positions"])[-1]
    paths = []
    for name, extra in (("whole", []), ("window", ["--window", "0.5", "--window-coords"])):
        result = run("train", "--data", tiny_dataset, *FAST, *extra, "--val-positions", held_out,
                     "--out", root / name)
        assert result.exit_code == 0, result.output
        paths.append(root / name / "weights" / "last.pt")
    return paths, held_out


def test_answers_average_as_class_probabilities():
    first = {CLASS_LOGITS: np.log(np.array([[0.7, 0.2, 0.1]], np.float32)), VELOCITY: np.array([[1.0, 0.0]])}
    second = {CLASS_LOGITS: np.log(np.array([[0.1, 0.5, 0.4]], np.float32))}
    mean = average_answers([first, second])
    np.testing.assert_allclose(class_probabilities(mean), [[0.4, 0.35, 0.25]], atol=1e-6)
    assert VELOCITY not in mean  # only what every member answers
    both = average_answers([first, {**second, VELOCITY: np.array([[0.0, 1.0]])}])
    np.testing.assert_allclose(both[VELOCITY], [[0.5, 0.5]])


def test_an_ensemble_rebuilds_every_member_with_its_own_view(members, tmp_path):
    (whole, window), _ = members
    out = tmp_path / "models" / "views.pt"
    result = run("combine", "--models", f"{whole},{window}", "--out", out)
    assert result.exit_code == 0, result.output
    payload = load_checkpoint(out)
    rebuilt = models_from_checkpoint(payload)
    assert [bool(m.config.window) for m in rebuilt] == [False, True]
    for model, source in zip(rebuilt, (whole, window), strict=True):
        original = model_from_checkpoint(load_checkpoint(source))
        for key, value in original.state_dict().items():
            torch.testing.assert_close(model.state_dict()[key], value)
    assert "optimizer" not in payload["members"][0]  # members are kept as releases
    assert model_digest(out) not in (model_digest(whole), model_digest(window))
    write_ensemble([whole, window], tmp_path / "again.pt")
    assert model_digest(tmp_path / "again.pt") == model_digest(out)  # the answers decide it, not the saving
    with pytest.raises(UserInputError, match="2 networks averaged"):
        model_from_checkpoint(payload)  # a consumer of one network is told, not handed the first


def test_evaluate_and_the_loop_average_the_members(members, tiny_dataset, tmp_path):
    (whole, window), held_out = members
    out = tmp_path / "views.pt"
    write_ensemble([whole, window], out)
    result = run("evaluate", "--model", out, "--data", tiny_dataset, "--positions", held_out,
                 "--json", tmp_path / "e.json")
    assert result.exit_code == 0, result.output
    runtime = pick_runtime("fp32", 1)
    answers, labels = [], None
    with h5py.File(tiny_dataset, "r") as handle:
        for source in (whole, window):
            model = model_from_checkpoint(load_checkpoint(source))
            pairs = load_pairs(handle, [held_out], model.config.input_size, rows=model.config.input_rows,
                               window=model.config.window_spec)
            answers.append(class_probabilities(predict_pairs(model, pairs.image1, pairs.image2, runtime,
                                                             np.asarray(handle.attrs["classes"]), True)))
            labels = pairs.label
        frame1, frame2 = handle["positions"][held_out]["image1"][0], handle["positions"][held_out]["image2"][0]
    expected = float((np.mean(answers, axis=0).argmax(1) == labels).mean())
    assert json.loads((tmp_path / "e.json").read_text())["accuracy"] == pytest.approx(expected)
    # the closed loop's predictor: each member cuts the pair its own way, the answers averaged
    loaded = models_from_checkpoint(load_checkpoint(out))
    ensemble = EnsemblePredictor(loaded, runtime)
    alone = [PairPredictor(model, runtime)(frame1, frame2) for model in loaded]
    mean = average_answers([{k: v[None] for k, v in answer.items()} for answer in alone])
    np.testing.assert_allclose(ensemble(frame1, frame2)[CLASS_LOGITS], mean[CLASS_LOGITS][0], atol=1e-5)
    assert ensemble.seconds > 0


def test_track_drives_an_ensemble(members, tmp_path):
    (whole, window), _ = members
    out = tmp_path / "views.pt"
    write_ensemble([whole, window], out)
    result = run("track", "--model", out, "--policy", "model", "--episodes", "1", "--steps", "2", "--workers", "1",
                 "--out", tmp_path / "t")
    assert result.exit_code == 0, result.output
    assert (tmp_path / "t" / "track.json").is_file()


def test_bad_ensembles_are_one_line(members, tiny_follower, tiny_dataset, tmp_path):
    (whole, window), _ = members
    alone = run("combine", "--models", str(whole), "--out", tmp_path / "e.pt")
    assert_one_line_error(alone, "at least two checkpoints")
    follower = run("combine", "--models", f"{whole},{tiny_follower}", "--out", tmp_path / "e.pt")
    assert_one_line_error(follower, "follower checkpoint", "pair networks")
    assert not (tmp_path / "e.pt").exists()
    kept = tmp_path / "kept.pt"
    kept.write_text("an earlier file\n")
    exists = run("combine", "--models", f"{whole},{window}", "--out", kept)
    assert_one_line_error(exists, "exists", "--overwrite")
    assert kept.read_text() == "an earlier file\n"
    write_ensemble([whole, window], tmp_path / "views.pt")
    exported = run("export", "--model", tmp_path / "views.pt", "--out", tmp_path / "v.onnx")
    assert_one_line_error(exported, "2 networks averaged", "one of the checkpoints")
    init = run("train", "--data", tiny_dataset, *FAST, "--init", tmp_path / "views.pt", "--out", tmp_path / "r")
    assert_one_line_error(init, "2 networks averaged", "one of the checkpoints")
    with pytest.raises(UserInputError, match="not a follower checkpoint"):
        from deeptrack_cli.follower import Follower

        Follower.load(tmp_path / "views.pt")


def test_a_damaged_ensemble_is_refused(members, tmp_path):
    (whole, window), _ = members
    write_ensemble([whole, window], tmp_path / "views.pt")
    payload = torch.load(tmp_path / "views.pt", weights_only=True)
    payload["members"] = payload["members"][:1]
    torch.save(payload, tmp_path / "one.pt")
    with pytest.raises(UserInputError, match="at least two networks"):
        load_checkpoint(tmp_path / "one.pt")
    payload = torch.load(tmp_path / "views.pt", weights_only=True)
    payload["members"][1]["classes"] = payload["members"][1]["classes"][:-1]
    torch.save(payload, tmp_path / "classes.pt")
    with pytest.raises(UserInputError, match="class table"):
        load_checkpoint(tmp_path / "classes.pt")
    payload = torch.load(tmp_path / "views.pt", weights_only=True)
    payload["collect_config"] = {"positions": "many"}
    torch.save(payload, tmp_path / "scene.pt")
    with pytest.raises(UserInputError, match="collect_config differs"):
        load_checkpoint(tmp_path / "scene.pt")
    assert load_checkpoint(tmp_path / "views.pt")["dataset_fingerprint"] == \
        load_checkpoint(whole)["dataset_fingerprint"]


@pytest.fixture(scope="module")
def two_cross_validations(learnable_dataset, tmp_path_factory):
    """Two finished 2-fold cross-validations of the same split: the whole band and a window."""
    root = tmp_path_factory.mktemp("cvs")
    for name, extra in (("whole", []), ("window", ["--window", "0.5", "--window-coords"])):
        result = run("cv", "--data", learnable_dataset, "--folds", "2", *FAST, "--epochs", "4", *extra,
                     "--out", root / name)
        assert result.exit_code == 0, result.output
    return root / "whole", root / "window"


def test_cross_validations_combine_fold_by_fold(two_cross_validations, learnable_dataset, tmp_path):
    whole, window = two_cross_validations
    out = tmp_path / "views"
    result = run("combine", "--runs", f"{whole},{window}", "--out", out)
    assert result.exit_code == 0, result.output
    table = json.loads((out / "cv.json").read_text())
    folds = json.loads((out / "split.json").read_text())["folds"]
    assert folds == json.loads((whole / "split.json").read_text())["folds"]
    for k, held_out in enumerate(folds, start=1):
        checkpoint = load_checkpoint(out / f"fold_{k}" / "weights" / "last.pt")
        assert len(models_from_checkpoint(checkpoint)) == 2
        # the combined table's fold is what `evaluate` reads of that fold's ensemble
        evaluated = run("evaluate", "--model", out / f"fold_{k}" / "weights" / "last.pt", "--data", learnable_dataset,
                        "--positions", ",".join(held_out), "--json", tmp_path / f"e{k}.json")
        assert evaluated.exit_code == 0, evaluated.output
        accuracy = json.loads((tmp_path / f"e{k}.json").read_text())["accuracy"]
        assert table["accuracy_per_fold"][k - 1] == pytest.approx(accuracy)
    assert table["single_view_accuracy_per_fold"] is not None
    assert "Table 1: accuracy on the held-out fold" in result.output and f"{table['mean']:.3f}" in result.output
    assert json.loads((out / "config.json").read_text())["combine"]["runs"] == [str(whole), str(window)]


def test_bad_combinations_of_runs_are_one_line(two_cross_validations, learnable_dataset, members, tmp_path):
    whole, window = two_cross_validations
    (model, _), _ = members
    both = run("combine", "--runs", f"{whole},{window}", "--models", f"{model},{model}", "--out", tmp_path / "x")
    assert_one_line_error(both, "--models and --runs")
    alone = run("combine", "--runs", str(whole), "--out", tmp_path / "x")
    assert_one_line_error(alone, "at least two cross-validation folders")
    other = tmp_path / "other"
    assert run("cv", "--data", learnable_dataset, "--folds", "2", "--split-seed", "1", *FAST,
               "--out", other).exit_code == 0
    split = run("combine", "--runs", f"{whole},{other}", "--out", tmp_path / "x")
    assert_one_line_error(split, "another split or dataset")
    (other / "fold_2" / "fold_result.json").unlink()
    unfinished = run("combine", "--runs", f"{whole},{other}", "--out", tmp_path / "x")
    assert_one_line_error(unfinished, "unfinished folds (2)", "--resume")
    mirrored = tmp_path / "mirrored"
    shutil.copytree(window, mirrored)
    stored = json.loads((mirrored / "config.json").read_text())
    stored["cv"]["test_mirror"] = not stored["cv"]["test_mirror"]
    (mirrored / "config.json").write_text(json.dumps(stored))
    scored_otherwise = run("combine", "--runs", f"{whole},{mirrored}", "--out", tmp_path / "x")
    assert_one_line_error(scored_otherwise, "test_mirror", "scored the same way")
    not_cv = run("combine", "--runs", f"{whole},{model.parent.parent}", "--out", tmp_path / "x")
    assert_one_line_error(not_cv, "not a cross-validation folder")
    assert not (tmp_path / "x").exists()
    (tmp_path / "x").mkdir()
    exists = run("combine", "--runs", f"{whole},{window}", "--out", tmp_path / "x")
    assert_one_line_error(exists, "exists", "--resume")
    strange = run("combine", "--runs", f"{whole},{window}", "--out", tmp_path / "x", "--resume")
    assert_one_line_error(strange, "no combination of the runs")


def test_an_interrupted_combination_resumes_to_the_same_table(two_cross_validations, tmp_path):
    whole, window = two_cross_validations
    out = tmp_path / "views"
    assert run("combine", "--runs", f"{whole},{window}", "--out", out).exit_code == 0
    table = json.loads((out / "cv.json").read_text())
    (out / "fold_2" / "fold_result.json").unlink()  # as if killed while scoring fold 2
    (out / "cv.json").unlink()
    resumed = run("combine", "--runs", f"{whole},{window}", "--out", out, "--resume")
    assert resumed.exit_code == 0, resumed.output
    assert "fold 1/2" not in resumed.output and "fold 2/2" in resumed.output
    assert json.loads((out / "cv.json").read_text())["accuracy_per_fold"] == table["accuracy_per_fold"]
