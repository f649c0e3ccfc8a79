"""`deeptrack dagger`: the learned follower drives, the simulator's truth labels where it went.

Round 0 trains on the first dataset (the perturbed expert's). Round r records ``episodes``
new episodes with round r-1's follower driving (a share of them by the perturbed expert, as
DAgger's mixture), aggregates them with every earlier episode, and trains from round r-1's
weights for ``round_epochs``. Every round's follower is judged on ``eval_episodes`` episodes
of seed ``eval_seed``, which no reported figure uses; the best round (success, then distance
error) is copied to ``follower.pt``. Every stage leaves its files in the run folder, so an
interrupted run resumes at the stage it stopped in. ``world`` names the world every round
records and is evaluated in (the first dataset may come from another one); with ``worlds`` a
round records ``episodes`` and is evaluated on ``eval_episodes`` in each of them, each world
from its own seed, and a round's figures are the means over the worlds (each world's success
beside them).
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from deeptrack_cli.backends import open_backend
from deeptrack_cli.configs.collect import CollectConfig, collect_config_from_dict
from deeptrack_cli.configs.track import TrackConfig
from deeptrack_cli.configs.train import DaggerConfig
from deeptrack_cli.configs.world import WorldSpec
from deeptrack_cli.data.collect import collect, draw_worlds
from deeptrack_cli.data.episodes.aggregate import aggregate_episodes
from deeptrack_cli.data.episodes.reader import open_episodes
from deeptrack_cli.errors import UserInputError
from deeptrack_cli.files import write_csv, write_json
from deeptrack_cli.model.checkpoint import write_release
from deeptrack_cli.runs import CONFIG_FILE, changed_settings, open_run_folder, write_config
from deeptrack_cli.streams import dagger_seed
from deeptrack_cli.track.session import track
from deeptrack_cli.train.session import train_model

RUN_ONLY_FIELDS = ("out", "workers", "train.threads")  # where and how fast a run goes, not what it finds
EVAL_FIGURES = ("success", "time_tracked_s", "distance_error_m", "bearing_error_deg")


@dataclass
class DaggerResult:
    folder: Path
    rounds: list[dict]  # per round: episodes trained on, evaluation figures
    best: int


def dagger(config: DaggerConfig, resume: bool = False, on_stage: Callable[[str], None] | None = None) -> DaggerResult:
    with open_backend(config.backend, config.ray_address, config.workers):  # one Ray instance for every round
        return _dagger(config, resume, on_stage)


def _dagger(config: DaggerConfig, resume: bool, on_stage: Callable[[str], None] | None) -> DaggerResult:
    with open_episodes(config.data) as handle:
        first = collect_config_from_dict(json.loads(handle.attrs["config"]))
    for world in config.round_worlds:  # before anything is written
        draw_worlds(recording_config(config, first, None, 1, Path(config.out) / "unused.h5", world))
    folder = open_run_folder(config.out, resume)
    check_resumable(folder, config)
    write_config(folder, {"dagger": config.to_dict()})
    data, model, rows = config.data, None, []
    for r in range(config.rounds + 1):
        stage = folder / f"round_{r}"
        if r > 0:
            _say(on_stage, f"round {r}: recording {config.episodes} episodes driven by round {r - 1}'s follower")
            recorded = _record(config, first, model, r, stage)
            data = str(aggregate_episodes([data, *recorded], stage / "aggregate.h5"))
        _say(on_stage, f"round {r}: training on {data}")
        model = _train(config, data, stage / "train", model)
        _say(on_stage, f"round {r}: evaluating")
        rows.append({"round": r, "episodes": _count(data), **_evaluate(config, model, stage)})
        write_csv(folder / "rounds.csv", rows)
    best = max(rows, key=lambda row: (row["success"], -row["distance_error_m"]))["round"]
    write_release(folder / f"round_{best}" / "train" / "weights" / "last.pt", folder / "follower.pt")
    write_json(folder / "dagger.json", {"rounds": rows, "best": best})
    return DaggerResult(folder, rows, best)


def check_resumable(folder: Path, config: DaggerConfig) -> None:
    """A resumed run continues only the run it was: its stored config is compared before anything is written.

    Without this, a resume with another seed or preset would find every stage done, report the
    old rounds and rewrite config.json to claim the new settings.
    """
    stored_file = folder / CONFIG_FILE
    if not stored_file.is_file():
        return
    try:
        stored = json.loads(stored_file.read_text())
    except (ValueError, UnicodeDecodeError):
        stored = None
    if not isinstance(stored, dict) or not isinstance(stored.get("dagger"), dict):
        raise UserInputError(f"{stored_file} is not a DAgger run's config; choose another --out")
    stored = stored["dagger"]
    changed = changed_settings(stored, config.to_dict(), RUN_ONLY_FIELDS)
    if changed:
        raise UserInputError(f"{folder} holds a DAgger run made with other settings ({', '.join(changed)}); "
                             "resume it with the same ones, or choose another --out to start afresh")


def _say(on_stage, text: str) -> None:
    if on_stage:
        on_stage(text)


def recording_config(config: DaggerConfig, first: CollectConfig, model: str | None, r: int, out: Path,
                     world: WorldSpec | None = None) -> CollectConfig:
    """Round ``r``'s recording in ``world`` (the run's first world by default): the first dataset's collection,
    driven by ``model``. The i-th of several worlds records from seed 1000 + r + 100 i (``streams.dagger_seed``),
    so no two worlds draw the same plans and rooms."""
    worlds = config.round_worlds
    world = world or worlds[0]
    settings = dataclasses.replace(first.continuous, episodes=config.episodes, seconds=config.seconds,
                                   driver_model=model, expert_share=config.expert_share)
    return dataclasses.replace(first, continuous=settings, seed=dagger_seed(r, worlds.index(world)),
                               out=str(out), world=world, workers=config.workers, backend=config.backend,
                               ray_address=config.ray_address, overwrite=False)


def _record(config: DaggerConfig, first: CollectConfig, model: str, r: int, stage: Path) -> list[str]:
    files = []
    for world in config.round_worlds:
        out = stage / _per_world("episodes", world, config).with_suffix(".h5")
        collect(recording_config(config, first, model, r, out, world))
        files.append(str(out))
    return files


def _per_world(stem: str, world: WorldSpec, config: DaggerConfig) -> Path:
    """A round's file or folder for ``world``: ``stem`` alone when the run has one world (as before there were
    several), else ``stem_<world>``."""
    return Path(stem if not config.worlds else f"{stem}_{world.world}")


def _train(config: DaggerConfig, data: str, out: Path, previous: str | None) -> str:
    epochs = {"epochs": config.round_epochs} if previous else {}
    train = dataclasses.replace(config.train, data=data, out=str(out), init=previous, **epochs)
    last = out / "weights" / "last.pt"
    if not (last.is_file() and (out / "curves.png").is_file()):
        train_model(train, resume=out.exists())
    return str(last)


def _evaluate(config: DaggerConfig, model: str, stage: Path) -> dict:
    """The round's follower in every world of the run: each world's figures, and their means."""
    figures = {}
    for world in config.round_worlds:
        out = stage / _per_world("eval", world, config)
        result = track(TrackConfig(mode="continuous", policies=("follower",), model=model,
                                   episodes=config.eval_episodes, seconds=config.eval_seconds, seed=config.eval_seed,
                                   scenario=config.eval_scenario, workers=config.workers, backend=config.backend,
                                   ray_address=config.ray_address, out=str(out), world=world),
                       resume=out.exists())
        s = result.summary["follower"]
        figures[world.world] = {name: s[name]["mean"] for name in EVAL_FIGURES}
    row = {name: sum(f[name] for f in figures.values()) / len(figures) for name in EVAL_FIGURES}
    if config.worlds:
        row.update({f"success_{name}": f["success"] for name, f in figures.items()})
    return row


def _count(data: str) -> int:
    with open_episodes(data) as handle:
        return len(handle["episodes"])


