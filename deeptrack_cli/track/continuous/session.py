"""`deeptrack track --mode continuous`: every policy on the same seeded episodes at camera rate.

Episodes run in worker processes, each in a fresh scene; each finished episode is saved on
its own, so ``--resume`` runs only the missing ones and an interrupted run loses at most the
episodes in flight. The table, track.json, track.csv and the plots are made from the saved
episodes, so they are the same whatever the worker count.
"""

from __future__ import annotations

import dataclasses
import json
import multiprocessing as mp
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from deeptrack_cli.backends import open_backend
from deeptrack_cli.configs.backend import BACKEND_FIELDS
from deeptrack_cli.configs.collect import CollectConfig
from deeptrack_cli.configs.pipeline import planner_config
from deeptrack_cli.configs.track import TrackConfig
from deeptrack_cli.envs.episode import ServoEpisode
from deeptrack_cli.envs.follow import FollowEnv
from deeptrack_cli.envs.follow_spec import FollowSpec, track_spec
from deeptrack_cli.envs.rollout import rollout
from deeptrack_cli.errors import UserInputError
from deeptrack_cli.files import write_csv, write_json
from deeptrack_cli.policies import REGISTRY, check_policy_names, make_policy
from deeptrack_cli.policies.base import CONTINUOUS, PolicyContext
from deeptrack_cli.runs import CONFIG_FILE, open_run_folder, write_config
from deeptrack_cli.track.continuous.field_metrics import FIELD_METRICS, field_metrics
from deeptrack_cli.track.continuous.losses import draw_losses
from deeptrack_cli.track.continuous.metrics import METRICS, episode_metrics
from deeptrack_cli.track.continuous.store import episode_path, load_episode, save_episode
from deeptrack_cli.track.metrics import summarize as summarize_metrics
from deeptrack_cli.track.video import FrameVideo
from deeptrack_cli.viz.servo_errors import plot_errors
from deeptrack_cli.viz.trajectories import plot_trajectories
from deeptrack_cli.workers import Backend, in_worker, report, run_in_workers

CHUNK = 5  # episodes a worker job runs
RUN_ONLY = ("workers", "out", "video", "trajectories", *BACKEND_FIELDS)  # may change on --resume


@dataclass
class ServoResult:
    folder: Path
    summary: dict[str, dict[str, dict[str, float]]]  # policy -> metric -> mean/std
    episodes: dict[str, list[dict]]
    timing: dict[str, float]
    start_ranges: dict[str, list[float]]


@dataclass(frozen=True)
class ServoSetup:
    """Everything a worker needs, resolved once in the parent."""

    config: TrackConfig
    spec: FollowSpec


def policy_context(spec: FollowSpec, model_path: str | None, config: TrackConfig | None = None) -> PolicyContext:
    """What a continuous policy is made with (the planner's and the tracker's settings from ``config``);
    ``rollout`` sets each episode's standoff and target box."""
    pipeline = {} if config is None else {"planner": planner_config(config.planner), "tracker": config.tracker}
    return PolicyContext(mode=CONTINUOUS, camera=spec.sim.camera, classes=spec.setting.classes,
                         step_seconds=spec.step_seconds, model_path=model_path, camera_hz=spec.camera_hz,
                         limits=spec.limits, distance_band=spec.distance_band,
                         lost_seconds=spec.lost_seconds, **pipeline)


def start_ranges(config: TrackConfig) -> dict[str, list[float]]:
    return {"distance_m": list(config.start_distance),
            "bearing_deg": [-config.start_bearing_deg, config.start_bearing_deg],
            "heading_deg": [-config.start_heading_deg, config.start_heading_deg]}


def track_continuous(config: TrackConfig, collect: CollectConfig, resume: bool = False,
                     on_progress: Callable[[int, int], None] | None = None) -> ServoResult:
    """Run every policy of ``config`` on the same continuous episodes and write the run folder."""
    check_policy_names(config.policies, CONTINUOUS)
    setup = ServoSetup(config, track_spec(config, collect))
    for name in config.policies:  # a missing or unfit checkpoint is refused before any work
        REGISTRY.check_setup(name, policy_context(setup.spec, config.model, config))
    sections = {"track": config.to_dict(), "collect": collect.to_dict(), "sim": dataclasses.asdict(setup.spec.sim),
                "start_ranges": start_ranges(config)}
    with open_backend(config.backend, config.ray_address, config.workers) as backend:
        folder = _open_folder(config, sections, resume)
        todo = [(name, k) for name in config.policies for k in range(config.episodes)
                if not episode_path(folder, name, k).is_file()]
        started = time.perf_counter()
        _run_missing(setup, folder, todo, on_progress, backend)
        wall = time.perf_counter() - started
    return _write_outputs(setup, folder, wall, len(todo))


def _open_folder(config: TrackConfig, sections: dict, resume: bool) -> Path:
    """The run folder; on --resume it must hold the same run (only run-only options may differ)."""
    existing = Path(config.out) / CONFIG_FILE
    if resume and existing.is_file():
        stored = json.loads(existing.read_text())
        same = all(_comparable(stored.get(key)) == _comparable(json.loads(json.dumps(value)))
                   for key, value in sections.items())
        if not same:
            raise UserInputError(f"run folder {config.out} holds a different continuous run; "
                                 "resume it with its own options (--config its config.json) or choose another --out")
    folder = open_run_folder(config.out, resume)
    write_config(folder, sections)
    return folder


def _comparable(section):
    if isinstance(section, dict):
        return {k: v for k, v in section.items() if k not in RUN_ONLY}
    return section


def _run_missing(setup: ServoSetup, folder: Path, todo: list[tuple[str, int]],
                 on_progress: Callable[[int, int], None] | None, backend: Backend) -> None:
    total = len(setup.config.policies) * setup.config.episodes
    done = total - len(todo)
    if on_progress:
        on_progress(done, total)
    jobs = []
    for name in setup.config.policies:
        mine = [k for policy, k in todo if policy == name]
        jobs += [(setup, name, mine[i:i + CHUNK], folder) for i in range(0, len(mine), CHUNK)]
    workers = min(setup.config.workers or mp.cpu_count(), max(len(jobs), 1))

    def count(_message) -> None:
        nonlocal done
        done += 1
        if on_progress:
            on_progress(min(done, total), total)  # a retried job reports its episodes again

    run_in_workers(run_servo_chunk, jobs, workers, count, backend, shared=folder)


def run_servo_chunk(setup: ServoSetup, policy_name: str, indices: list[int], folder: Path) -> None:
    """Episodes of one policy (a job), each in a fresh scene, saved and ``report``ed when done."""
    policy = make_policy(policy_name, policy_context(setup.spec, setup.config.model, setup.config))
    if "torch" in sys.modules and in_worker():
        sys.modules["torch"].set_num_threads(1)  # one core a worker
    env = FollowEnv(setup.spec, render_mode="rgb_array" if setup.config.video else None)
    try:
        for index in indices:
            episode, seconds = _run_one(setup, env, policy, index, folder if index == 0 else None)
            row = _row(setup, episode, seconds)
            save_episode(episode_path(folder, policy_name, index), episode, row)
            report(index)
    finally:
        env.close()


def _row(setup: ServoSetup, episode: ServoEpisode, seconds: float) -> dict:
    """The episode's figures: the active-tracking ones and the field's (tracking rate, mislead, what was hit)."""
    config, hfov = setup.config, setup.spec.sim.camera.hfov_deg
    row = episode_metrics(episode, config.distance_band, hfov, seconds)
    planned = int(round(config.seconds * config.camera_hz)) + 1
    row.update(field_metrics(episode, config.distance_band, hfov, config.lost_seconds, 1.0 / config.camera_hz,
                             planned))
    return row


def _run_one(setup: ServoSetup, env: FollowEnv, policy, index: int, video_folder: Path | None
             ) -> tuple[ServoEpisode, float]:
    video = FrameVideo(video_folder / f"video_{policy.name}.mp4", setup.config.camera_hz) \
        if setup.config.video and video_folder else None
    started = time.perf_counter()
    episode = rollout(env, policy, episode=index,
                      on_step=(lambda world, _action: video.add(world.render())) if video else None)
    seconds = time.perf_counter() - started
    if video:
        video.close()
    return episode, seconds


def _write_outputs(setup: ServoSetup, folder: Path, wall: float, ran: int) -> ServoResult:
    config = setup.config
    rows, summary, drawn = {}, {}, {}
    for name in config.policies:
        loaded = [load_episode(episode_path(folder, name, k)) for k in range(config.episodes)]
        rows[name] = [{"episode": k, **row} for k, (_, row) in enumerate(loaded)]
        summary[name] = summarize_metrics([row for _, row in loaded], (*METRICS, *FIELD_METRICS))
        drawn[name] = [episode for episode, _ in loaded]
    simulated = sum(r["time_tracked_s"] if not r["success"] else config.seconds for policy_rows in rows.values()
                    for r in policy_rows)
    timing = {"wall_seconds": wall, "episodes_run": ran,
              "simulated_seconds_all": simulated,
              "real_time_factor_per_worker": float(np.mean([r["real_time_factor"] for p in rows.values() for r in p]))}
    if ran == len(config.policies) * config.episodes and wall > 0:
        timing["real_time_factor_all_cores"] = simulated / wall
    payload = {"config": config.to_dict(), "mode": "continuous", "start_ranges": start_ranges(config),
               "summary": summary, "timing": timing, "episodes": rows}
    write_json(folder / "track.json", payload)
    table = [{"policy": name, **row} for name, policy_rows in rows.items() for row in policy_rows]
    write_csv(folder / "track.csv", table,
              fieldnames=["policy", "episode", *METRICS, *FIELD_METRICS, "lost_reason", "collided_with",
                          "mislead_time_s", "standoff_m", "relocations"])
    plot_trajectories({name: eps[:config.trajectories] for name, eps in drawn.items()}, folder / "trajectories.png")
    plot_errors(drawn, config.seconds, folder / "errors.png")
    draw_losses(setup.spec, folder, drawn)
    return ServoResult(folder, summary, rows, timing, start_ranges(config))


def format_servo_table(result: ServoResult) -> str:
    head = (f"{'policy':<15}{'success':>8}{'tracked s':>14}{'dist err m':>14}{'bearing deg':>14}"
            f"{'reward':>15}{'collide':>8}{'unseen':>8}{'track':>7}{'mislead':>8}{'RTF':>7}")
    lines = [head]
    for name, s in result.summary.items():
        lines.append(
            f"{name:<15}{s['success']['mean']:>8.2f}"
            f"{s['time_tracked_s']['mean']:>8.1f}±{s['time_tracked_s']['std']:<5.1f}"
            f"{s['distance_error_m']['mean']:>8.3f}±{s['distance_error_m']['std']:<5.3f}"
            f"{s['bearing_error_deg']['mean']:>8.1f}±{s['bearing_error_deg']['std']:<5.1f}"
            f"{s['reward']['mean']:>9.1f}±{s['reward']['std']:<5.1f}"
            f"{s['collision']['mean']:>8.2f}{s['invisible_frames']['mean']:>8.1f}"
            f"{s['tracking_rate']['mean']:>7.2f}{s['mislead']['mean']:>8.2f}"
            f"{s['real_time_factor']['mean']:>7.1f}")
    ranges = result.start_ranges
    lines += ["", f"starts: distance {ranges['distance_m'][0]:g}-{ranges['distance_m'][1]:g} m, "
                  f"bearing +-{ranges['bearing_deg'][1]:g} deg, "
                  f"relative heading +-{ranges['heading_deg'][1]:g} deg; track: tracking rate; "
                  "RTF per worker (simulated s per wall s)"]
    timing = result.timing
    if "real_time_factor_all_cores" in timing:
        lines.append(f"wall {timing['wall_seconds']:.0f} s, real-time factor on all cores "
                     f"{timing['real_time_factor_all_cores']:.1f}")
    return "\n".join(lines)

