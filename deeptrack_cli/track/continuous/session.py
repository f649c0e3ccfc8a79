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

from deeptrack_cli.configs.collect import CollectConfig, parse_image_size, with_image_size
from deeptrack_cli.configs.sim import SimConfig
from deeptrack_cli.configs.track import TrackConfig
from deeptrack_cli.errors import UserInputError
from deeptrack_cli.files import write_csv, write_json
from deeptrack_cli.runs import CONFIG_FILE, open_run_folder, write_config
from deeptrack_cli.sim.scene import Scene
from deeptrack_cli.track.continuous.episodes import (
    EpisodeDraw,
    ServoPlan,
    TargetSetting,
    episode_path,
    load_episode,
    relocation_rng,
    save_episode,
    servo_plan,
)
from deeptrack_cli.track.continuous.loop import LossRules, ServoEpisode, run_servo_episode
from deeptrack_cli.track.continuous.metrics import METRICS, episode_metrics, summarize
from deeptrack_cli.track.continuous.motion import load_motion_file
from deeptrack_cli.track.continuous.policies import REGISTRY, check_policy_names, make_policy
from deeptrack_cli.track.continuous.policies.base import FollowerLimits, ServoContext
from deeptrack_cli.track.continuous.video import ServoVideo
from deeptrack_cli.track.continuous.world import ServoWorld, camera_substeps
from deeptrack_cli.viz.servo_errors import plot_errors
from deeptrack_cli.viz.trajectories import plot_trajectories
from deeptrack_cli.workers import in_worker, report, run_in_workers

CHUNK = 5  # episodes a worker job runs
ROOM_REACH = 0.3  # m, room either robot must keep before the pair is relocated
RUN_ONLY = ("workers", "out", "video", "trajectories")  # may change on --resume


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
    sim: SimConfig
    setting: TargetSetting
    step_seconds: float


def servo_setup(config: TrackConfig, collect: CollectConfig) -> ServoSetup:
    """The scene (with --image-size/--physics-hz), the target's ranges and a scripted file, checked.

    The scene is the one its episodes were recorded in (a continuous dataset's or a follower
    checkpoint's, physics rate included), or the continuous default (track.session.scene_config).
    """
    sim = collect.world_sim
    if config.image_size:
        sim = with_image_size(sim, *parse_image_size(config.image_size))
    if config.physics_hz:
        sim = dataclasses.replace(sim, physics_hz=config.physics_hz)
    camera_substeps(sim.physics_hz, config.camera_hz)
    v_range = config.v_range or collect.v_range
    w_range = config.w_range or collect.w_range
    if v_range[1] > sim.robot.max_linear_speed:
        raise UserInputError(f"--v-range {v_range} exceeds the robot's top speed {sim.robot.max_linear_speed} m/s")
    scripted = load_motion_file(config.scenario_file, v_range, w_range) if config.scenario == "file" else None
    setting = TargetSetting(tuple(v_range), tuple(w_range), np.asarray(collect.classes), scripted)
    return ServoSetup(config, sim, setting, collect.step_seconds)


def start_ranges(config: TrackConfig) -> dict[str, list[float]]:
    return {"distance_m": list(config.start_distance),
            "bearing_deg": [-config.start_bearing_deg, config.start_bearing_deg],
            "heading_deg": [-config.start_heading_deg, config.start_heading_deg]}


def track_continuous(config: TrackConfig, collect: CollectConfig, resume: bool = False,
                     on_progress: Callable[[int, int], None] | None = None) -> ServoResult:
    """Run every policy of ``config`` on the same continuous episodes and write the run folder."""
    check_policy_names(config.policies)
    setup = servo_setup(config, collect)
    for name in config.policies:  # a missing or unfit checkpoint is refused before any work
        REGISTRY[name].check_setup(config.model, setup.setting.classes)
    sections = {"track": config.to_dict(), "collect": collect.to_dict(), "sim": dataclasses.asdict(setup.sim),
                "start_ranges": start_ranges(config)}
    folder = _open_folder(config, sections, resume)
    todo = [(name, k) for name in config.policies for k in range(config.episodes)
            if not episode_path(folder, name, k).is_file()]
    started = time.perf_counter()
    _run_missing(setup, folder, todo, on_progress)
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
                 on_progress: Callable[[int, int], None] | None) -> None:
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
            on_progress(done, total)

    run_in_workers(run_servo_chunk, jobs, workers, count)


def run_servo_chunk(setup: ServoSetup, policy_name: str, indices: list[int], folder: Path) -> None:
    """Episodes of one policy (a job), each in a fresh scene, saved and ``report``ed when done."""
    draw = EpisodeDraw.of_track(setup.config)
    policy = None
    for index in indices:
        plan = servo_plan(draw, setup.sim, setup.setting, index)
        context = _context(setup, plan)
        if policy is None:
            policy = make_policy(policy_name, context)
            if "torch" in sys.modules and in_worker():
                sys.modules["torch"].set_num_threads(1)  # one core a worker
        policy.context = context
        episode, seconds = _run_one(setup, policy, plan, draw, folder if index == 0 else None)
        row = episode_metrics(episode, setup.config.distance_band, setup.sim.camera.hfov_deg, seconds)
        save_episode(episode_path(folder, policy_name, index), episode, row)
        report(index)


def _context(setup: ServoSetup, plan: ServoPlan) -> ServoContext:
    config = setup.config
    limits = FollowerLimits(config.follower_v_range[0], config.follower_v_range[1], config.follower_w_max)
    return ServoContext(camera=setup.sim.camera, camera_hz=config.camera_hz, standoff=plan.standoff,
                        limits=limits, classes=setup.setting.classes, step_seconds=setup.step_seconds,
                        model_path=config.model)


def _run_one(setup: ServoSetup, policy, plan: ServoPlan, draw: EpisodeDraw,
             video_folder: Path | None) -> tuple[ServoEpisode, float]:
    config = setup.config
    rules = LossRules(plan.standoff, config.distance_band, config.lost_seconds)
    video = ServoVideo(video_folder / f"video_{policy.name}.mp4", config.camera_hz) \
        if config.video and video_folder else None
    started = time.perf_counter()
    with Scene(setup.sim) as scene:
        world = ServoWorld(scene, config.camera_hz, relocation_rng(draw, plan.index), ROOM_REACH)
        episode = run_servo_episode(world, policy, plan.motion, config.seconds, rules, plan.follower_start,
                                    plan.target_start, on_frame=video.add if video else None)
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
        summary[name] = summarize([row for _, row in loaded])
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
              fieldnames=["policy", "episode", *METRICS, "lost_reason", "standoff_m", "relocations"])
    plot_trajectories({name: eps[:config.trajectories] for name, eps in drawn.items()}, folder / "trajectories.png")
    plot_errors(drawn, config.seconds, folder / "errors.png")
    return ServoResult(folder, summary, rows, timing, start_ranges(config))


def format_servo_table(result: ServoResult) -> str:
    head = (f"{'policy':<15}{'success':>8}{'tracked s':>14}{'dist err m':>14}{'bearing deg':>14}"
            f"{'reward':>15}{'collide':>8}{'unseen':>8}{'RTF':>7}")
    lines = [head]
    for name, s in result.summary.items():
        lines.append(
            f"{name:<15}{s['success']['mean']:>8.2f}"
            f"{s['time_tracked_s']['mean']:>8.1f}±{s['time_tracked_s']['std']:<5.1f}"
            f"{s['distance_error_m']['mean']:>8.3f}±{s['distance_error_m']['std']:<5.3f}"
            f"{s['bearing_error_deg']['mean']:>8.1f}±{s['bearing_error_deg']['std']:<5.1f}"
            f"{s['reward']['mean']:>9.1f}±{s['reward']['std']:<5.1f}"
            f"{s['collision']['mean']:>8.2f}{s['invisible_frames']['mean']:>8.1f}"
            f"{s['real_time_factor']['mean']:>7.1f}")
    ranges = result.start_ranges
    lines += ["", f"starts: distance {ranges['distance_m'][0]:g}-{ranges['distance_m'][1]:g} m, "
                  f"bearing +-{ranges['bearing_deg'][1]:g} deg, "
                  f"relative heading +-{ranges['heading_deg'][1]:g} deg; RTF per worker (simulated s per wall s)"]
    timing = result.timing
    if "real_time_factor_all_cores" in timing:
        lines.append(f"wall {timing['wall_seconds']:.0f} s, real-time factor on all cores "
                     f"{timing['real_time_factor_all_cores']:.1f}")
    return "\n".join(lines)

