"""`deeptrack track`: every policy on the same seeded episodes, in either mode; table, JSON, CSV, plots, video.

Episodes run in worker processes, a few a job, each in a fresh scene, and each finished one is saved on its
own: ``--resume`` runs only the missing ones, and the outputs, made from the saved episodes, are the same
whatever the worker count. What differs between the modes is asked of the run's mode (track/modes/)."""

from __future__ import annotations

import json
import math
import multiprocessing as mp
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from deeptrack_cli.backends import open_backend
from deeptrack_cli.configs.backend import BACKEND_FIELDS
from deeptrack_cli.configs.track import TrackConfig
from deeptrack_cli.envs.rollout import StepHook, rollout
from deeptrack_cli.errors import UserInputError
from deeptrack_cli.files import write_csv, write_json
from deeptrack_cli.paths import check_outputs
from deeptrack_cli.policies import REGISTRY, check_policy_names, make_policy
from deeptrack_cli.policies.base import Policy
from deeptrack_cli.runs import CONFIG_FILE, changed_settings, open_run_folder, write_config
from deeptrack_cli.track.modes import track_mode
from deeptrack_cli.track.modes.base import Finished, TrackMode, episode_path
from deeptrack_cli.track.scene import scene_config
from deeptrack_cli.track.video import FrameVideo
from deeptrack_cli.viz.trajectories import plot_trajectories
from deeptrack_cli.workers import Backend, in_worker, report, run_in_workers

CHUNK = 5  # episodes a worker job runs
RUN_ONLY = ("workers", "out", "video", "trajectories", *BACKEND_FIELDS)  # may change on --resume


@dataclass
class TrackResult:
    folder: Path
    summary: dict[str, dict[str, dict[str, float]]]  # policy -> metric -> mean/std
    episodes: dict[str, list[dict]]  # policy -> per-episode rows
    timing: dict  # the mode's: stop-and-go per policy, continuous of the whole run
    mode: TrackMode  # what ran: the table's columns and notes, the plots


def track(config: TrackConfig, resume: bool = False, on_progress: Callable[[int, int], None] | None = None
          ) -> TrackResult:
    """Run every policy of ``config`` on the same episodes and write the run folder."""
    check_outputs({}, {"--model": config.model or None, "--detector": config.detector or None,
                       "--data": config.data or None}, folders={"--out": config.out})  # before any is read
    collect = scene_config(config.data, config.model or config.detector, config.mode)
    check_policy_names(config.policies, config.mode)
    mode = track_mode(config, collect)
    for name in config.policies:  # a missing, foreign or unfit checkpoint is refused before any work
        REGISTRY.check_setup(name, mode.context())
    with open_backend(config.backend, config.ray_address, config.workers) as backend:
        folder = _open_folder(config, mode.sections(), resume)
        todo = {name: [k for k in range(config.episodes) if not episode_path(folder, name, k).is_file()]
                for name in config.policies}
        started = time.perf_counter()
        _run_missing(mode, folder, todo, on_progress or (lambda _done, _total: None), backend)
        wall = time.perf_counter() - started
    return _write_outputs(mode, folder, wall, sum(map(len, todo.values())))


def _open_folder(config: TrackConfig, sections: dict, resume: bool) -> Path:
    """The run folder; on --resume it must hold the same run (only run-only options may differ)."""
    existing = Path(config.out) / CONFIG_FILE
    if resume and existing.is_file():
        stored = json.loads(existing.read_text())
        stored["track"] = TrackConfig.upgrade_stored(stored.get("track") or {})  # a folder of the flat world form
        changed = [f"{key}.{name}" for key, section in sections.items()
                   for name in changed_settings(stored.get(key) or {}, section, RUN_ONLY)]
        if changed:
            raise UserInputError(f"run folder {config.out} holds a different {config.mode} run ({', '.join(changed)});"
                                 " resume it with its own options (--config its config.json) or choose another --out")
    folder = open_run_folder(config.out, resume)
    write_config(folder, sections)
    return folder


def _run_missing(mode: TrackMode, folder: Path, todo: dict[str, list[int]], on_progress: Callable[[int, int], None],
                 backend: Backend) -> None:
    total = len(mode.config.policies) * mode.config.episodes
    done = total - sum(map(len, todo.values()))
    on_progress(done, total)
    jobs = [(mode, name, mine[i:i + CHUNK], folder) for name, mine in todo.items() for i in range(0, len(mine), CHUNK)]

    def count(_message) -> None:
        nonlocal done
        done += 1
        on_progress(min(done, total), total)  # a retried job reports its episodes again

    run_in_workers(run_chunk, jobs, min(mode.config.workers or mp.cpu_count(), max(len(jobs), 1)), count, backend,
                   shared=folder)


def run_chunk(mode: TrackMode, policy_name: str, indices: list[int], folder: Path) -> None:
    """Episodes of one policy (a job), each in a fresh scene, saved and ``report``ed when done."""
    policy = make_policy(policy_name, mode.context())
    if in_worker():
        one_thread()  # one core a worker
    env = mode.environment("rgb_array" if mode.config.video else None)
    try:
        for index in indices:
            mode.save(episode_path(folder, policy_name, index), run_episode(mode, env, policy, index, folder))
            report(index)
    finally:
        env.close()


def one_thread() -> None:
    """Torch, when it is loaded, on one thread, as a worker runs its episodes (a replay of a run's episode runs so
    too: another thread count moves a network's last bits, and the episode goes another way)."""
    if "torch" in sys.modules:
        sys.modules["torch"].set_num_threads(1)


def run_episode(mode: TrackMode, env: gym.Env, policy: Policy, index: int, folder: Path,
                on_step: StepHook | None = None) -> Finished:
    """Episode ``index``; with --video the first of each policy is filmed into ``folder``; ``on_step`` sees every
    frame as ``rollout``'s does (a replay's, track/replay.py)."""
    video = FrameVideo(folder / f"video_{policy.name}.mp4", mode.video_fps) if mode.config.video and index == 0 \
        else None

    def step(world: gym.Env, action: Any) -> None:
        if video:
            video.add(world.render())
        if on_step:
            on_step(world, action)

    network_before, started = policy.network_seconds, time.perf_counter()
    episode = rollout(env, policy, episode=index, on_step=step if video or on_step else None)
    seconds = time.perf_counter() - started
    if video:
        video.close()
    return Finished(episode, mode.row(env.unwrapped, policy, seconds), seconds,
                    policy.network_seconds - network_before)


def _write_outputs(mode: TrackMode, folder: Path, wall: float, ran: int) -> TrackResult:
    config = mode.config
    finished = {name: [mode.load(episode_path(folder, name, k)) for k in range(config.episodes)]
                for name in config.policies}
    rows = {name: [{"episode": k, **item.row} for k, item in enumerate(items)] for name, items in finished.items()}
    summary = {name: summarize([item.row for item in items], mode.metrics) for name, items in finished.items()}
    timing = mode.timing(finished, wall, ran)
    payload = {"config": config.to_dict(), **mode.payload_head(), "summary": summary, "timing": timing,
               "episodes": rows}
    write_json(folder / "track.json", payload)
    table = [{"policy": name, **row} for name, policy_rows in rows.items() for row in policy_rows]
    write_csv(folder / "track.csv", table, fieldnames=["policy", "episode", *mode.csv_columns])
    drawn = {name: [item.episode for item in items] for name, items in finished.items()}
    plot_trajectories({name: episodes[:config.trajectories] for name, episodes in drawn.items()},
                      folder / "trajectories.png")
    mode.draw(folder, drawn)
    return TrackResult(folder, summary, rows, timing, mode)


def summarize(rows: list[dict], metrics: tuple[str, ...]) -> dict[str, dict[str, float]]:
    """Mean and standard deviation of every metric over episodes (NaN entries, and rows stored before a metric was
    added, left out)."""
    out = {}
    for name in metrics:
        values = np.array([r.get(name, math.nan) for r in rows], dtype=float)
        values = values[~np.isnan(values)]
        out[name] = {"mean": float(values.mean()) if len(values) else float("nan"),
                     "std": float(values.std(ddof=1)) if len(values) > 1 else 0.0}
    return out


def format_table(result: TrackResult) -> str:
    """The console table, in the columns of the run's mode, and the mode's notes under it."""
    mode = result.mode
    lines = [f"{'policy':<{mode.name_width}}" + "".join(f"{column.heading:>{column.width}}" for column in mode.table)]
    lines += [f"{name:<{mode.name_width}}" + "".join(column.cell(figures) for column in mode.table)
              for name, figures in result.summary.items()]
    return "\n".join([*lines, "", *mode.notes(result.timing)])
