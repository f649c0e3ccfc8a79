"""Split, train, checkpoints, resume, cross-validation and evaluation on tiny datasets."""

from __future__ import annotations

import csv
import json
import pickle
import shutil

import h5py
import numpy as np
import pytest
import torch
from typer.testing import CliRunner

from deeptrack_cli.cli.main import app
from deeptrack_cli.configs.train import TrainConfig
from deeptrack_cli.data.split import make_folds
from deeptrack_cli.errors import UserInputError
from deeptrack_cli.model.checkpoint import load_checkpoint, model_from_checkpoint
from deeptrack_cli.model.network import CLASS_LOGITS
from deeptrack_cli.train.session import train_model
from tests.test_collect_cli import assert_one_line_error

runner = CliRunner()
FAST = ["--preset", "tiny", "--batch-size", "8", "--threads", "1", "--lr-start", "0.05", "--lr-end", "0.005"]


def run(*args):
    return runner.invoke(app, [str(a) for a in args])


def tiny_train(data, out, **changes) -> TrainConfig:
    base = dict(data=str(data), out=str(out), preset="tiny", epochs=3, batch_size=8, threads=1,
                lr_start=0.05, lr_end=0.005)
    return TrainConfig(**{**base, **changes})


def test_folds_cover_every_position_once_with_equal_sizes():
    positions = [f"{i:02d}" for i in range(20)]
    folds = make_folds(positions, 5, seed=3)
    flat = [p for fold in folds for p in fold]
    assert sorted(flat) == positions and len(set(flat)) == 20
    assert [len(f) for f in folds] == [4] * 5
    assert make_folds(positions, 5, seed=3) == folds and make_folds(positions, 5, seed=4) != folds


def test_split_command_writes_the_fingerprint(learnable_dataset, tmp_path):
    out = tmp_path / "s.json"
    result = run("split", "--data", learnable_dataset, "--folds", "2", "--seed", "1", "--out", out)
    assert result.exit_code == 0, result.output
    payload = json.loads(out.read_text())
    assert payload["seed"] == 1 and len(payload["folds"]) == 2 and len(payload["fingerprint"]) == 16
    assert_one_line_error(run("split", "--data", learnable_dataset, "--folds", "5", "--out", out),
                          "more than the 4 positions")


def test_a_tiny_model_learns_a_tiny_dataset(learnable_dataset, tmp_path):
    result = train_model(tiny_train(learnable_dataset, tmp_path / "run", epochs=20))
    losses = [row["train_loss"] for row in result.history]
    assert np.mean(losses[-3:]) < 0.75 * np.mean(losses[:3])
    assert result.final["train_accuracy"] >= 0.8  # chance is 0.5
    folder = tmp_path / "run"
    for name in ("config.json", "results.csv", "curves.png", "weights/best.pt", "weights/last.pt"):
        assert (folder / name).is_file(), name
    assert not (folder / "velocity_scatter.png").exists()  # no held-out positions, nothing to plot
    config = json.loads((folder / "config.json").read_text())
    assert config["train"]["seed"] == 0 and "git_commit" in config["provenance"]
    assert "torch" in config["provenance"]["packages"]
    with open(folder / "results.csv") as handle:
        assert len(list(csv.DictReader(handle))) == 20


def test_checkpoint_rebuilds_the_model_alone(learnable_dataset, tmp_path):
    result = train_model(tiny_train(learnable_dataset, tmp_path / "run", epochs=1))
    payload = load_checkpoint(tmp_path / "run" / "weights" / "last.pt")
    for key in ("state_dict", "model_config", "classes", "input_size", "preset", "train_config",
                "dataset_fingerprint", "package_version"):
        assert key in payload, key
    rebuilt = model_from_checkpoint(payload)
    x = torch.randint(0, 255, (2, 3, 48, 48), dtype=torch.uint8)
    result.model.eval()
    with torch.no_grad():
        torch.testing.assert_close(rebuilt(x, x)[CLASS_LOGITS], result.model(x, x)[CLASS_LOGITS])


class Exploit:
    def __reduce__(self):
        return (print, ("this ran code",))


def test_pickled_code_is_refused(tmp_path):
    bad = tmp_path / "evil.pt"
    torch.save({"format": "deeptrack-checkpoint", "payload": Exploit()}, bad)
    with pytest.raises(UserInputError, match="needs pickled code"):
        load_checkpoint(bad)
    raw = tmp_path / "raw.pt"
    raw.write_bytes(pickle.dumps(Exploit()))
    with pytest.raises(UserInputError):
        load_checkpoint(raw)


def test_truncated_and_foreign_checkpoints(learnable_dataset, tmp_path):
    train_model(tiny_train(learnable_dataset, tmp_path / "run", epochs=1))
    good = tmp_path / "run" / "weights" / "last.pt"
    cut = tmp_path / "cut.pt"
    cut.write_bytes(good.read_bytes()[:1000])
    assert_one_line_error(run("evaluate", "--model", cut, "--data", learnable_dataset), "not a readable checkpoint")
    foreign = tmp_path / "foreign.pt"
    torch.save({"weights": torch.zeros(3)}, foreign)
    assert_one_line_error(run("evaluate", "--model", foreign, "--data", learnable_dataset),
                          "not a deeptrack checkpoint")


class Interrupted(Exception):
    pass


def interrupt_at(step: int):
    def on_progress(done, total, **_):
        if done >= step:
            raise Interrupted
    return on_progress


def test_resume_equals_uninterrupted(learnable_dataset, tmp_path):
    full = train_model(tiny_train(learnable_dataset, tmp_path / "full", epochs=4))
    config = tiny_train(learnable_dataset, tmp_path / "killed", epochs=4)
    with pytest.raises(Interrupted):  # 6 steps an epoch: stopped inside epoch 3
        train_model(config, on_progress=interrupt_at(14))
    assert load_checkpoint(tmp_path / "killed" / "weights" / "last.pt")["epoch"] == 2
    resumed = train_model(config, resume=True)
    assert [r["train_loss"] for r in resumed.history] == pytest.approx([r["train_loss"] for r in full.history])
    a = load_checkpoint(tmp_path / "full" / "weights" / "last.pt")["state_dict"]
    b = load_checkpoint(tmp_path / "killed" / "weights" / "last.pt")["state_dict"]
    for key in a:
        torch.testing.assert_close(a[key], b[key], msg=key)


def test_resume_with_another_config_is_refused(learnable_dataset, tmp_path):
    train_model(tiny_train(learnable_dataset, tmp_path / "run", epochs=1))
    with pytest.raises(UserInputError, match=r"other settings \(seed\)"):
        train_model(tiny_train(learnable_dataset, tmp_path / "run", epochs=1, seed=5), resume=True)
    # the thread count changes how it runs, not what it learns: a longer schedule goes on under 2
    with pytest.raises(UserInputError, match=r"other settings \(epochs\)"):
        train_model(tiny_train(learnable_dataset, tmp_path / "run", epochs=2, threads=2), resume=True)
    again = train_model(tiny_train(learnable_dataset, tmp_path / "run", epochs=1, threads=2), resume=True)
    assert len(again.history) == 1


def test_train_cli_refuses_an_existing_folder_and_resumes(learnable_dataset, tmp_path):
    out = tmp_path / "run"
    first = run("train", "--data", learnable_dataset, "--out", out, "--epochs", "1", *FAST)
    assert first.exit_code == 0, first.output
    assert_one_line_error(run("train", "--data", learnable_dataset, "--out", out, "--epochs", "1", *FAST),
                          "exists", "--resume")
    more = run("train", "--data", learnable_dataset, "--out", out, "--epochs", "1", "--resume", *FAST)
    assert more.exit_code == 0, more.output


@pytest.mark.parametrize(("args", "words"), [
    (["--preset", "huge"], ["unknown preset 'huge'"]),
    (["--val-positions", "07"], ["position 07 is not in the dataset"]),
    (["--epochs", "0"], ["--epochs must be at least 1"]),
    (["--label-softness", "-0.1"], ["--label-softness must be 0 or more"]),
])
def test_bad_train_options(learnable_dataset, tmp_path, args, words):
    base = ["train", "--data", learnable_dataset, "--out", tmp_path / "run", *FAST]
    assert_one_line_error(run(*base, *args), *words)
    assert not (tmp_path / "run").exists()


def test_split_file_of_another_dataset(learnable_dataset, tiny_dataset, tmp_path):
    split = tmp_path / "s.json"
    assert run("split", "--data", tiny_dataset, "--folds", "2", "--out", split).exit_code == 0
    result = run("cv", "--data", learnable_dataset, "--split", split, "--out", tmp_path / "cv", *FAST)
    assert_one_line_error(result, "made for another dataset")
    result = run("train", "--data", learnable_dataset, "--split", split, "--out", tmp_path / "t", *FAST)
    assert_one_line_error(result, "made for another dataset")


def test_cv_with_two_folds_writes_its_table_and_files(learnable_dataset, tmp_path):
    out = tmp_path / "cv"
    result = run("cv", "--data", learnable_dataset, "--folds", "2", "--epochs", "2", "--out", out, *FAST)
    assert result.exit_code == 0, result.output
    # by default each held-out pair is scored mirror-averaged, with the single view's row beside it
    assert "Table 1" in result.output and "mirror-averaged" in result.output and "single view" in result.output
    for name in ("cv.json", "cv.csv", "per_class.csv", "confusion.png", "misclassified.png", "split.json",
                 "config.json", "fold_1/weights/last.pt", "fold_2/results.csv"):
        assert (out / name).is_file(), name
    payload = json.loads((out / "cv.json").read_text())
    assert len(payload["accuracy_per_fold"]) == 2
    assert payload["mean"] == pytest.approx(np.mean(payload["accuracy_per_fold"]))
    assert payload["test_mirror"] and len(payload["single_view_accuracy_per_fold"]) == 2
    assert np.sum(payload["overall"]["confusion"]) == 48
    assert_one_line_error(run("cv", "--data", learnable_dataset, "--folds", "5", "--out", tmp_path / "cv5", *FAST),
                          "more than the 4 positions")


def test_cv_without_test_mirror_scores_the_single_view(learnable_dataset, tmp_path):
    out = tmp_path / "cv"
    result = run("cv", "--data", learnable_dataset, "--folds", "2", "--epochs", "1", "--no-test-mirror",
                 "--out", out, *FAST)
    assert result.exit_code == 0, result.output
    assert "this run" in result.output and "single view" not in result.output
    payload = json.loads((out / "cv.json").read_text())
    assert payload["test_mirror"] is False and payload["single_view_accuracy_per_fold"] is None


def test_cv_resumes_at_the_fold_it_stopped_in(learnable_dataset, tmp_path):
    out = tmp_path / "cv"
    args = ["cv", "--data", learnable_dataset, "--folds", "2", "--epochs", "2", "--out", out, *FAST]
    assert run(*args).exit_code == 0
    reference = json.loads((out / "cv.json").read_text())
    shutil.rmtree(out / "fold_2")  # as if killed before the second fold
    (out / "fold_1" / "results.csv").rename(out / "fold_1" / "results.kept")
    resumed = run(*args, "--resume")
    assert resumed.exit_code == 0, resumed.output
    assert not (out / "fold_1" / "results.csv").exists(), "fold 1 was finished: it must not train again"
    assert json.loads((out / "cv.json").read_text())["accuracy_per_fold"] == reference["accuracy_per_fold"]


def test_cv_resumed_with_other_settings_is_refused(learnable_dataset, tmp_path, monkeypatch):
    """Folds finished under other settings must not be mixed into a new table."""
    from deeptrack_cli.configs import presets

    out = tmp_path / "cv"
    args = ["cv", "--data", learnable_dataset, "--folds", "2", "--epochs", "1", "--out", out, *FAST]
    assert run(*args).exit_code == 0
    shutil.rmtree(out / "fold_2")  # as if killed before the second fold
    before = (out / "fold_1" / "fold_result.json").read_text()
    assert_one_line_error(run(*args, "--resume", "--no-test-mirror"), "other settings", "test_mirror")
    tiny = presets.PRESETS["tiny"]  # the same preset name building another network (a preset changed)
    monkeypatch.setitem(presets.PRESETS, "tiny", presets.Preset({**tiny.network, "input_rows": (0.2, 0.9)},
                                                               tiny.schedule))
    assert_one_line_error(run(*args, "--resume"), "other settings", "network of fold_1")
    assert (out / "fold_1" / "fold_result.json").read_text() == before and not (out / "fold_2").exists()


def test_train_resumed_with_another_network_is_refused(learnable_dataset, tmp_path, monkeypatch):
    from deeptrack_cli.configs import presets

    args = ["train", "--data", learnable_dataset, "--epochs", "2", "--out", tmp_path / "run", *FAST]
    assert run(*args).exit_code == 0
    tiny = presets.PRESETS["tiny"]
    monkeypatch.setitem(presets.PRESETS, "tiny", presets.Preset({**tiny.network, "input_rows": (0.2, 0.9)},
                                                               tiny.schedule))
    assert_one_line_error(run(*args, "--resume"), "another network")


def test_evaluate_gives_figures_json_and_gallery(learnable_dataset, tmp_path):
    train_model(tiny_train(learnable_dataset, tmp_path / "run", epochs=2))
    model = tmp_path / "run" / "weights" / "last.pt"
    result = run("evaluate", "--model", model, "--data", learnable_dataset, "--positions", "0,1",
                 "--json", tmp_path / "e.json", "--gallery", tmp_path / "wrong.png", "--confusion", tmp_path / "c.png")
    assert result.exit_code == 0, result.output
    payload = json.loads((tmp_path / "e.json").read_text())
    assert payload["pairs"] == 24 and payload["positions"] == ["00", "01"]
    assert (tmp_path / "wrong.png").is_file() and (tmp_path / "c.png").is_file()


def test_evaluate_refuses_another_class_table(learnable_dataset, tiny_dataset, tmp_path):
    train_model(tiny_train(learnable_dataset, tmp_path / "run", epochs=1))
    result = run("evaluate", "--model", tmp_path / "run" / "weights" / "last.pt", "--data", tiny_dataset)
    assert_one_line_error(result, "class table", "differs")


def test_the_trainers_mirror_flips_images_and_relabels_turning_pairs():
    from deeptrack_cli.domain.classes import PAPER_CLASSES
    from deeptrack_cli.train.task import Batch, ClassTask, mirror_batch

    rng = np.random.default_rng(0)
    images = rng.integers(0, 255, (3, 8, 8, 3), dtype=np.uint8)
    velocity = np.array([[0.2, 0.2], [0.4, -0.3], [0.5, 0.0]], dtype=np.float32)
    batch = Batch(images, images[::-1].copy(), np.array([2, 3, 6]), velocity)
    flip = np.array([True, True, False])
    mirrored = mirror_batch(batch, flip, [ClassTask(np.asarray(PAPER_CLASSES), 0.0)])
    assert mirrored.label.tolist() == [0, 4, 6]  # the nearest class of (v, -w); an unflipped pair keeps its label
    np.testing.assert_array_equal(mirrored.velocity[:, 1], np.float32([-0.2, 0.3, 0.0]))
    np.testing.assert_array_equal(mirrored.image1[0], images[0, :, ::-1])
    np.testing.assert_array_equal(mirrored.image2[1], images[::-1][1, :, ::-1])
    np.testing.assert_array_equal(mirrored.image1[2], images[2])
    assert batch.label.tolist() == [2, 3, 6]  # the pairs in memory are untouched


def test_soft_labels_peak_at_the_papers_label_and_widen_near_a_border():
    from deeptrack_cli.domain.classes import PAPER_CLASSES, nearest_class
    from deeptrack_cli.train.task import Batch, ClassTask

    classes = np.asarray(PAPER_CLASSES)
    rng = np.random.default_rng(0)
    velocity = np.c_[rng.uniform(0.0, 0.5, 200), rng.uniform(-0.3, 0.3, 200)]
    labels = nearest_class(classes, velocity)
    cpu = torch.device("cpu")

    def targets(softness, label, vel):
        return ClassTask(classes, softness).targets(Batch(None, None, label, vel), cpu)

    soft = targets(0.05, labels, velocity).numpy()
    assert soft.shape == (200, 8) and np.allclose(soft.sum(axis=1), 1.0, atol=1e-5)
    assert (soft.argmax(axis=1) == labels).all()
    at_class, at_border = targets(0.05, labels[:2], np.array([[0.2, 0.0], [0.2, 0.099]])).numpy()
    assert at_class[1] > 0.95 and 0.4 < at_border[1] < 0.6 and 0.4 < at_border[2] < 0.6
    hard = targets(0.0, labels, velocity)
    assert hard.dtype == torch.int64 and hard.tolist() == labels.tolist()


def test_soft_labels_train_and_are_recorded(learnable_dataset, tmp_path):
    result = train_model(tiny_train(learnable_dataset, tmp_path / "run", epochs=20, label_softness=0.1))
    assert result.final["train_accuracy"] >= 0.8  # chance is 0.5
    config = json.loads((tmp_path / "run" / "config.json").read_text())
    assert config["train"]["label_softness"] == 0.1


def test_a_moved_copy_keeps_its_fingerprint_and_split(learnable_dataset, tmp_path):
    split = tmp_path / "s.json"
    assert run("split", "--data", learnable_dataset, "--folds", "2", "--out", split).exit_code == 0
    copy = tmp_path / "elsewhere" / "copy.h5"
    copy.parent.mkdir()
    shutil.copy(learnable_dataset, copy)
    with h5py.File(copy, "r+") as f:  # a collection run from another folder records another `out`
        config = json.loads(f.attrs["config"])
        f.attrs["config"] = json.dumps({**config, "out": str(copy), "workers": 7})
    result = run("train", "--data", copy, "--out", tmp_path / "run", "--split", split, "--epochs", "1", *FAST)
    assert result.exit_code == 0, result.output


def test_cv_folds_in_parallel_equal_folds_one_after_another(learnable_dataset, tmp_path):
    args = ["cv", "--data", learnable_dataset, "--folds", "2", "--epochs", "2", *FAST]
    assert run(*args, "--out", tmp_path / "serial").exit_code == 0
    result = run(*args, "--out", tmp_path / "parallel", "--jobs", "2")
    assert result.exit_code == 0, result.output
    serial, parallel = (json.loads((tmp_path / name / "cv.json").read_text()) for name in ("serial", "parallel"))
    assert parallel["accuracy_per_fold"] == serial["accuracy_per_fold"]
    for k in (1, 2):
        assert (json.loads((tmp_path / "parallel" / f"fold_{k}" / "fold_result.json").read_text())["predicted"]
                == json.loads((tmp_path / "serial" / f"fold_{k}" / "fold_result.json").read_text())["predicted"])


@pytest.mark.parametrize(("todo", "jobs", "together"), [
    ([0, 1, 2, 3, 4], 2, [0, 1, 2, 3]),  # the fifth fold trains alone on every thread
    ([0, 1, 2, 3, 4], 5, [0, 1, 2, 3, 4]),
    ([2, 3, 4], 4, [2, 3, 4]),
    ([0, 1, 2, 3, 4], 1, []),
    ([4], 2, []),
])
def test_cv_trains_folds_together_only_in_full_groups(todo, jobs, together):
    from deeptrack_cli.train.cross_validation import _folds_together

    assert _folds_together(todo, jobs) == together


def test_table1_shows_the_papers_mean_whatever_the_number_of_folds():
    from deeptrack_cli.train.cross_validation import PAPER_MEAN, CVResult, format_table1

    four = format_table1(CVResult(None, [0.8, 0.9, 0.85, 0.75], None, [], [(0.05, 0.04)] * 4))
    paper = next(line for line in four.splitlines() if line.startswith("paper"))
    assert f"{PAPER_MEAN:.3f}" in paper and "0.783" not in paper  # the mean, not the paper's per-fold row
    five = format_table1(CVResult(None, [0.8, 0.9, 0.85, 0.75, 0.8], None, [], [(0.05, 0.04)] * 5))
    assert "0.783" in next(line for line in five.splitlines() if line.startswith("paper"))


def test_provenance_names_this_distribution():
    from deeptrack_cli import __version__
    from deeptrack_cli.provenance import DISTRIBUTION, package_versions

    versions = package_versions()
    assert DISTRIBUTION == "deeptrack-cli" and versions[DISTRIBUTION] == __version__
    assert "deeptrack" not in versions  # the unrelated package of that name is never asked
