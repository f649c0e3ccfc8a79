"""The stages of `deeptrack reproduce`, each the library call of its own subcommand.

A stage whose output exists and was made with the same config is skipped; a tracking stage's
config includes the digest of the model it drives, so a retrained model is tracked again. A
stage that was interrupted resumes (collection and training keep what they finished, tracking
starts its scenario again), so running the command again after a kill continues where it
stopped. A stage whose config changed since its output was made starts again from nothing.
"""

from __future__ import annotations

import dataclasses
import json
import shutil
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from deeptrack_cli.baseline.evaluate import run_baseline
from deeptrack_cli.configs.baseline import BaselineConfig
from deeptrack_cli.configs.presets import preset_config
from deeptrack_cli.configs.reproduce import ReproduceConfig
from deeptrack_cli.configs.train import CVConfig
from deeptrack_cli.data.collect import collect
from deeptrack_cli.data.dataset import class_gallery, open_pairs, summarize
from deeptrack_cli.data.episodes.reader import open_episodes, summarize_episodes
from deeptrack_cli.data.layout import POSITIONS_GROUP, dataset_fingerprint
from deeptrack_cli.data.split import split_payload
from deeptrack_cli.files import write_json
from deeptrack_cli.model.checkpoint import model_digest, write_ensemble
from deeptrack_cli.monitor import StageMonitor
from deeptrack_cli.paths import check_outputs
from deeptrack_cli.provenance import git_commit, provenance
from deeptrack_cli.track.session import track
from deeptrack_cli.train.cross_validation import cross_validate
from deeptrack_cli.train.dagger import dagger
from deeptrack_cli.train.session import train_model
from deeptrack_cli.viz.gallery import save_rgb

STAGES_FILE = "stages.json"


@dataclass
class Paths:
    root: Path

    @property
    def data(self) -> Path:
        return self.root / "data" / "deeptrack.h5"

    @property
    def split(self) -> Path:
        return self.root / "splits.json"

    @property
    def cv(self) -> Path:
        return self.root / "cv"

    @property
    def final(self) -> Path:
        return self.root / "final"

    @property
    def baseline(self) -> Path:
        return self.root / "baseline"

    def track(self, scenario: str) -> Path:
        return self.root / f"track_{scenario}"

    @property
    def follow_data(self) -> Path:
        return self.root / "data" / "follow.h5"

    @property
    def dagger(self) -> Path:
        return self.root / "dagger"

    def follow(self, scenario: str) -> Path:
        return self.root / f"follow_{scenario}"

    def world(self, world: str) -> Path:
        return self.root / f"world_{world}"


class StageBook:
    """stages.json: per stage its config, seconds, peak memory and whether it finished."""

    def __init__(self, root: Path):
        self.path = root / STAGES_FILE
        self.stages: dict = json.loads(self.path.read_text()) if self.path.is_file() else {}

    def finished(self, name: str, config: dict) -> bool:
        entry = self.stages.get(name)
        return bool(entry and entry.get("finished") and entry.get("config") == config)

    def made_with_another(self, name: str, config: dict) -> bool:
        """Whether the stage's output, if any, was made (or begun) with another config."""
        entry = self.stages.get(name)
        return bool(entry) and entry.get("config") != config

    def forget(self, name: str) -> None:
        """Drop a stage whose output another stage replaced, so it runs again when asked for."""
        self.stages.pop(name, None)
        write_json(self.path, self.stages)

    def start(self, name: str, config: dict) -> None:
        self.stages[name] = {"config": config, "finished": False}
        write_json(self.path, self.stages)

    def record(self, name: str, config: dict, monitor: StageMonitor | None, skipped: bool) -> None:
        previous = self.stages.get(name, {})
        self.stages[name] = {
            "config": config, "finished": True, "skipped_last_run": skipped,
            "seconds": previous.get("seconds", 0.0) if skipped else round(monitor.seconds, 1),
            "peak_memory_mb": previous.get("peak_memory_mb", 0.0) if skipped else round(monitor.peak_mb),
            "git_commit": previous.get("git_commit") if skipped else git_commit(),
        }
        write_json(self.path, self.stages)


def _remove(path: Path) -> None:
    if path.is_dir():
        shutil.rmtree(path)
    else:
        path.unlink(missing_ok=True)


def _json(obj) -> dict:
    return json.loads(json.dumps(obj, default=str))


def reproduce(config: ReproduceConfig, on_stage: Callable[[str, bool], None] | None = None,
              progress: Callable[[str], Callable] | None = None) -> Path:
    """Run every stage of ``config`` under ``config.out``; returns the folder."""
    detector = config.follow_world_detector if config.follow and config.follow_worlds else ""
    check_outputs({}, {"--data": config.data, "--follow-world-detector": detector or None},
                  folders={"--out": config.out})  # before anything is made
    root = Path(config.out)
    paths = Paths(root)
    paths.data.parent.mkdir(parents=True, exist_ok=True)  # with the run folder and its parents
    book = StageBook(root)
    write_json(root / "provenance.json", provenance())  # the code that runs now
    report = progress or (lambda _name: None)
    data = Path(config.data) if config.data else paths.data

    def stage(name: str, stage_config: dict, run: Callable[[], None], output: Path | None = None) -> None:
        stage_config = _json(stage_config)
        done = book.finished(name, stage_config)
        if on_stage:
            on_stage(name, done)
        if done:
            book.record(name, stage_config, None, skipped=True)
            return
        if output is not None and book.made_with_another(name, stage_config):
            _remove(output)  # resuming it would be refused (cv, train) or mix two configs (tracking)
        book.start(name, stage_config)
        with StageMonitor() as monitor:
            run()
        book.record(name, stage_config, monitor, skipped=False)

    collect_config = dataclasses.replace(config.collect, out=str(data))
    if config.data is None:
        stage("collect", collect_config.content_dict(), lambda: collect(collect_config, report("collect")))
    with open_pairs(data) as handle:
        fingerprint = dataset_fingerprint(handle)
        positions = sorted(handle[POSITIONS_GROUP])
        classes = np.asarray(handle.attrs["classes"])
        if not (root / "gallery.png").is_file():
            save_rgb(root / "gallery.png", class_gallery(handle))
        write_json(root / "dataset.json", dataclasses.asdict(summarize(handle)))

    def write_split() -> None:
        payload = split_payload(positions, config.folds, config.split_seed, str(data), fingerprint)
        write_json(paths.split, payload)

    stage("split", {"folds": config.folds, "seed": config.split_seed, "fingerprint": fingerprint}, write_split)
    baseline = BaselineConfig(data=str(data), folds=config.folds, split=str(paths.split), out=str(paths.baseline))

    def run_baseline_stage() -> None:
        shutil.rmtree(paths.baseline, ignore_errors=True)  # nothing to resume: it takes a minute or two
        run_baseline(baseline, on_progress=report("baseline"))

    stage("baseline", {**baseline.to_dict(), "fingerprint": fingerprint}, run_baseline_stage)
    train = dataclasses.replace(config.train, data=str(data))
    cv = CVConfig(folds=config.folds, split=str(paths.split), out=str(paths.cv), jobs=config.cv_jobs, train=train)
    network = train.resolved().network_config(len(classes)).to_dict()  # a preset's may change
    stage("cv", {**cv.to_dict(), "network": network, "fingerprint": fingerprint},
          lambda: cross_validate(cv, resume=paths.cv.exists(), on_progress=report("cv")), paths.cv)
    model = paths.final / "weights" / "last.pt"
    other = "train" if config.final_model == "folds" else "combine"
    if book.stages.get(other):  # the final folder holds the other way's model: made again from nothing
        _remove(paths.final)
        book.forget(other)
    if config.final_model == "folds":
        members = [paths.cv / f"fold_{k}" / "weights" / "last.pt" for k in range(1, config.folds + 1)]
        stage("combine", {"members": [str(m) for m in members], "digests": [model_digest(m) for m in members]},
              lambda: write_ensemble(members, model), paths.final)
    else:
        final = dataclasses.replace(train, out=str(paths.final))
        stage("train", {**final.to_dict(), "network": network, "fingerprint": fingerprint},
              lambda: train_model(final, resume=paths.final.exists(), on_progress=report("train")), paths.final)
    digest = model_digest(model)  # what the tracking stages drive: they rerun when it changes
    for scenario in config.scenarios:
        track_config = dataclasses.replace(config.track, model=str(model), data=str(data), scenario=scenario,
                                           out=str(paths.track(scenario)))
        stage(f"track_{scenario}", {**track_config.to_dict(), "fingerprint": fingerprint, "model_digest": digest},
              lambda track_config=track_config: track(track_config, resume=Path(track_config.out).exists(),
                                                      on_progress=report(f"track {track_config.scenario}")),
              Path(track_config.out))
    if config.follow:
        follow_part(config, paths, stage, report)
    write_json(root / "config.json", config.to_dict())
    return root


def follow_part(config: ReproduceConfig, paths: Paths, stage: Callable, report: Callable) -> None:
    """Continuous following: the perturbed expert's episodes, the follower's DAgger rounds, every policy."""
    collect_config = dataclasses.replace(config.follow_collect, out=str(paths.follow_data))
    stage("follow_collect", collect_config.content_dict(), lambda: collect(collect_config, report("follow collect")))
    with open_episodes(paths.follow_data) as handle:
        write_json(paths.root / "follow_dataset.json", dataclasses.asdict(summarize_episodes(handle)))
        classes = np.asarray(handle.attrs["classes"])
    dagger_config = dataclasses.replace(config.dagger, data=str(paths.follow_data), out=str(paths.dagger))
    train = dagger_config.train
    network = preset_config(train.preset or "follower", len(classes), train.heads).to_dict()
    stage("follow_dagger", {**dagger_config.to_dict(), "network": network},
          lambda: dagger(dagger_config, resume=paths.dagger.exists()), paths.dagger)
    model = paths.dagger / "follower.pt"
    digest = model_digest(model)
    runs = [(f"follow_{scenario}", dataclasses.replace(config.follow_track, scenario=scenario,
                                                       out=str(paths.follow(scenario))), f"follow {scenario}")
            for scenario in config.follow_scenarios]
    world_track = config.follow_world_track
    if config.follow_world_detector:  # the detector follower beside the network follower, on the same episodes
        world_track = dataclasses.replace(world_track, detector=config.follow_world_detector,
                                          policies=("detector-follower", *world_track.policies))
    runs += [(f"world_{world}", dataclasses.replace(world_track, world=world, out=str(paths.world(world))),
              f"world {world}") for world in config.follow_worlds]
    for name, track_config, label in runs:  # the follower on each scenario, then in each harder world
        track_config = dataclasses.replace(track_config, model=str(model), video=True)
        stage(name, {**track_config.to_dict(), "model_digest": digest},
              lambda track_config=track_config, label=label: track(
                  track_config, resume=Path(track_config.out).exists(), on_progress=report(label)),
              Path(track_config.out))

