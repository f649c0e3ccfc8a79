"""`deeptrack reproduce` on a tiny configuration: every stage, the report, skip, kill and resume."""

from __future__ import annotations

import dataclasses
import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from deeptrack_cli.configs.reproduce import ReproduceConfig
from deeptrack_cli.configs.track import TrackConfig
from deeptrack_cli.configs.train import TrainConfig
from deeptrack_cli.model.checkpoint import load_checkpoint, model_digest
from deeptrack_cli.reproduce.pipeline import reproduce
from deeptrack_cli.reproduce.report import SECTIONS, write_report
from tests.conftest import tiny_config

ROOT = Path(__file__).resolve().parent.parent


def tiny_reproduce(out: Path) -> ReproduceConfig:
    return ReproduceConfig(
        out=str(out), collect=tiny_config(out / "unused.h5", positions=4, pairs=16), folds=2,
        train=TrainConfig(preset="tiny", epochs=3, batch_size=8, threads=1),
        track=TrackConfig(episodes=1, steps=3, workers=1, policies=("oracle", "still", "model")),
        scenarios=("classes",), follow=False,
    )


def figures(root: Path) -> tuple:
    cv = json.loads((root / "cv" / "cv.json").read_text())
    tracked = json.loads((root / "track_classes" / "track.json").read_text())
    return cv["accuracy_per_fold"], json.dumps(tracked["episodes"], sort_keys=True)


@pytest.fixture(scope="module")
def reference_run(tmp_path_factory) -> tuple[Path, list, tuple]:
    """One tiny reproduce run: its folder, the stages it ran and its figures as first made (a test may
    change the folder afterwards; the figures stay those of the uninterrupted first run)."""
    out = tmp_path_factory.mktemp("reproduce") / "run"
    seen = []
    reproduce(tiny_reproduce(out), on_stage=lambda name, skipped: seen.append((name, skipped)))
    return out, seen, figures(out)


def test_every_stage_then_the_report_then_a_skipping_rerun(reference_run):
    out, seen, first = reference_run
    assert [name for name, _ in seen] == ["collect", "split", "baseline", "cv", "train", "track_classes"]
    assert not any(skipped for _, skipped in seen)
    report = write_report(out).read_text()
    commit = json.loads((out / "stages.json").read_text())["cv"]["git_commit"][:7]
    timing = report.split("## Time and memory")[1]
    assert "| stage | seconds | peak memory MB (all processes) | commit |" in timing and f"| {commit} |" in timing
    for section in SECTIONS:
        assert f"## {section}" in report, section
    images = re.findall(r"!\[[^\]]*\]\(([^)]+)\)", report)
    assert len(images) >= 6
    for image in images:
        assert (out / image).is_file(), image
    table1 = report.split("## Table 1")[1].split("\n## ")[0]
    # scored mirror-averaged by default, with the single view's row beside it
    assert "| this run, mirror-averaged |" in table1 and "| this run, single view |" in table1
    assert "| paper |" not in table1  # the paper's row needs its 5 folds
    assert "| baseline (no learning) |" in table1 and "| baseline, v (m/s) |" in table1  # on the same folds
    assert (out / "report.html").read_text().count("data:image/png;base64,") == len(images)
    assert figures(out) == first
    again = []
    reproduce(tiny_reproduce(out), on_stage=lambda name, skipped: again.append((name, skipped)))
    assert all(skipped for _, skipped in again)
    assert figures(out) == first
    # another training schedule: cv and train start again from nothing, and the new model is tracked
    changed = tiny_reproduce(out)
    changed = dataclasses.replace(changed, train=dataclasses.replace(changed.train, epochs=2))
    rerun = []
    reproduce(changed, on_stage=lambda name, skipped: rerun.append((name, skipped)))
    assert dict(rerun) == {"collect": True, "split": True, "baseline": True, "cv": False, "train": False,
                           "track_classes": False}
    history = (out / "final" / "results.csv").read_text().strip().splitlines()
    assert len(history) == 1 + 2  # the header and the 2 epochs, none left from the 3-epoch run
    stages = json.loads((out / "stages.json").read_text())
    assert all(entry["finished"] for entry in stages.values())
    assert stages["track_classes"]["config"]["model_digest"] == model_digest(out / "final" / "weights" / "last.pt")
    # the closed loop driven by the folds' networks as one: nothing trained again, the ensemble tracked
    folds = dataclasses.replace(changed, final_model="folds")
    combined = []
    reproduce(folds, on_stage=lambda name, skipped: combined.append((name, skipped)))
    assert dict(combined) == {"collect": True, "split": True, "baseline": True, "cv": True, "combine": False,
                              "track_classes": False}
    ensemble = load_checkpoint(out / "final" / "weights" / "last.pt")
    assert ensemble["kind"] == "ensemble" and len(ensemble["members"]) == 2
    assert not (out / "final" / "results.csv").exists()  # the trained final model's folder was replaced
    tracked = json.loads((out / "track_classes" / "track.json").read_text())
    assert "model" in tracked["summary"]
    assert "the folds' networks answering as one" in write_report(out).read_text()


def test_killed_mid_stage_then_started_again_gives_the_same_figures(tmp_path, reference_run):
    out = tmp_path / "killed"
    script = (f"import sys; sys.path.insert(0, {str(ROOT)!r}); from pathlib import Path; "
              "from tests.test_reproduce import tiny_reproduce; from deeptrack_cli.reproduce.pipeline import "
              f"reproduce; reproduce(tiny_reproduce(Path({str(out)!r})))")
    process = subprocess.Popen([sys.executable, "-c", script], cwd=ROOT, stdout=subprocess.DEVNULL,
                               stderr=subprocess.DEVNULL)
    marker = out / "cv" / "fold_1" / "weights" / "last.pt"
    deadline = time.monotonic() + 300
    while not marker.exists() and process.poll() is None and time.monotonic() < deadline:
        time.sleep(0.02)
    os.kill(process.pid, signal.SIGKILL)
    process.wait()
    assert marker.exists() and not (out / "cv" / "cv.json").exists(), "the kill should land inside the cv stage"
    stages = []
    reproduce(tiny_reproduce(out), on_stage=lambda name, skipped: stages.append((name, skipped)))
    assert dict(stages)["collect"] and dict(stages)["split"] and not dict(stages)["cv"]
    assert figures(out) == reference_run[2]


def test_reproduce_cli_replays_a_config_file_into_new_folders(tmp_path, monkeypatch):
    """`--config` replays a run's config.json; the run folder and its parents are created."""
    from typer.testing import CliRunner

    from deeptrack_cli.cli.main import app
    from deeptrack_cli.files import write_json

    monkeypatch.chdir(tmp_path)
    write_json(tmp_path / "tiny.json", tiny_reproduce(tmp_path / "ignored").to_dict())
    result = CliRunner().invoke(app, ["reproduce", "--config", "tiny.json", "--out", "a/b/run"])
    assert result.exit_code == 0, result.output
    assert (tmp_path / "a" / "b" / "run" / "report.md").is_file()
    replayed = json.loads((tmp_path / "a" / "b" / "run" / "config.json").read_text())
    assert replayed["train"]["preset"] == "tiny" and replayed["folds"] == 2 and replayed["out"] == "a/b/run"


def test_the_following_part_runs_after_the_papers_and_reports(tmp_path):
    import dataclasses

    from deeptrack_cli.configs.collect import continuous_collect_config
    from deeptrack_cli.configs.detector import DetectorConfig
    from deeptrack_cli.configs.episodes import EpisodeSettings
    from deeptrack_cli.configs.train import DaggerConfig
    from deeptrack_cli.model.detector import RobotDetector
    from deeptrack_cli.model.detector_checkpoint import save_detector
    from deeptrack_cli.reproduce.report import FOLLOW_SECTION, WORLDS_SECTION

    out = tmp_path / "run"
    detector = tmp_path / "detector.pt"  # an untrained one at the run's frame size: the row's plumbing, not its skill
    save_detector(detector, RobotDetector(DetectorConfig(width=64, height=48, channels=(8, 8, 16, 16),
                                                         head_channels=8)))
    base = continuous_collect_config(episodes=3, seconds=3.0)
    follow_collect = dataclasses.replace(base, workers=1, continuous=EpisodeSettings(episodes=3, seconds=3.0),
                                         sim=dataclasses.replace(base.sim, camera=dataclasses.replace(
                                             base.sim.camera, width=64, height=48)))
    config = dataclasses.replace(
        tiny_reproduce(out), follow=True, follow_collect=follow_collect, follow_scenarios=("circle",),
        dagger=DaggerConfig(rounds=1, episodes=1, seconds=2.0, round_epochs=1, eval_episodes=1, eval_seconds=2.0,
                            workers=1, train=TrainConfig(preset="follower-tiny", epochs=2, batch_size=8)),
        follow_track=TrackConfig(mode="continuous", policies=("follower", "expert"), episodes=1, seconds=2.0,
                                 workers=1),
        follow_worlds=("ambiguous",),
        follow_world_track=TrackConfig(mode="continuous", policies=("follower", "expert"), episodes=1, seconds=2.0,
                                       workers=1),
        follow_world_detector=str(detector))
    seen = []
    reproduce(config, on_stage=lambda name, skipped: seen.append(name))
    assert seen[-4:] == ["follow_collect", "follow_dagger", "follow_circle", "world_ambiguous"]
    report = write_report(out).read_text()
    section, worlds = report.split(f"## {FOLLOW_SECTION}")[1].split(f"## {WORLDS_SECTION}")
    assert "| follower |" in section and "| expert |" in section and "DAgger rounds" in section
    assert "### World 'ambiguous'" in worlds and "| follower |" in worlds and "mislead" in worlds
    assert "| detector-follower |" in worlds
    for image in re.findall(r"!\[[^\]]*\]\(([^)]+)\)", section + worlds):
        assert (out / image).is_file(), image
