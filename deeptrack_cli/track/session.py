"""`deeptrack track`: every policy on the same seeded episodes; table, JSON, CSV, plots, video."""

from __future__ import annotations

import json
import math
import multiprocessing as mp
import time
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from deeptrack_cli.configs.collect import CollectConfig, collect_config_from_dict, continuous_collect_config
from deeptrack_cli.configs.track import TrackConfig
from deeptrack_cli.data.dataset import open_pairs
from deeptrack_cli.data.episodes.reader import is_episode_file, open_episodes
from deeptrack_cli.errors import UserInputError
from deeptrack_cli.files import write_csv, write_json
from deeptrack_cli.model.checkpoint import check_classes, checkpoint_classes, load_checkpoint
from deeptrack_cli.runs import open_run_folder, write_config
from deeptrack_cli.sim.scene import Scene
from deeptrack_cli.sim.world import find_room
from deeptrack_cli.track.continuous.session import ServoResult, track_continuous
from deeptrack_cli.track.loop import Episode, run_episode
from deeptrack_cli.track.metrics import METRICS, episode_metrics, summarize
from deeptrack_cli.track.policies import check_policy_names, make_policy
from deeptrack_cli.track.policies.base import EpisodeContext
from deeptrack_cli.track.scenarios import class_commands, load_scenario_file, uniform_commands
from deeptrack_cli.track.video import EpisodeVideo
from deeptrack_cli.viz.trajectories import plot_trajectories


@dataclass
class TrackResult:
    folder: Path
    summary: dict[str, dict[str, dict[str, float]]]  # policy -> metric -> mean/std
    episodes: dict[str, list[dict]]  # policy -> per-episode rows
    timing: dict[str, dict[str, float]]  # policy -> seconds per step, network ms per step


def scene_config(config: TrackConfig) -> CollectConfig:
    """The collection config whose scene, step and classes the loop reuses.

    A dataset's (pairs or continuous), else the checkpoint's, else the default of the mode:
    the paper's scene for stop-and-go, the continuous camera and physics rate for continuous.
    """
    if config.data:
        opener = open_episodes if is_episode_file(config.data) else open_pairs
        with opener(config.data) as handle:
            return collect_config_from_dict(json.loads(handle.attrs["config"]))
    if config.model:
        stored = load_checkpoint(config.model).get("collect_config")
        if stored:
            return collect_config_from_dict(stored)
    return continuous_collect_config() if config.mode == "continuous" else CollectConfig()


@dataclass
class EpisodePlan:
    """What an episode starts from: the same for every policy."""

    placement: tuple[float, float]
    start: np.ndarray  # the follower's start pose
    commands: np.ndarray  # (steps, 2) the target's [v, w] per step
    rng: np.random.Generator  # the episode's stream, for relocations


def episode_plan(config: TrackConfig, collect: CollectConfig, episode: int, scripted: np.ndarray | None
                 ) -> EpisodePlan:
    """The placement, start pose and target commands of one episode: the same for every policy."""
    rng = np.random.default_rng([config.seed, episode])
    placements = collect.placements()
    placement = placements[int(rng.integers(len(placements)))]
    start = find_room(rng, collect.sim.arena, collect.sim.robot, np.array([*placement, 0.0]), 0.0,
                      collect.longest_step_m)
    hold = (config.hold_min, config.hold_max)
    if config.scenario == "classes":
        commands = class_commands(rng, config.steps, np.asarray(collect.classes), hold)
    elif config.scenario == "uniform":
        commands = uniform_commands(rng, config.steps, collect.v_range, collect.w_range, hold)
    else:
        commands = scripted[:config.steps]
    return EpisodePlan(placement, start, commands, rng)


def _context(config: TrackConfig, collect: CollectConfig, placement) -> EpisodeContext:
    return EpisodeContext(classes=np.asarray(collect.classes), step_seconds=collect.step_seconds,
                          camera=collect.sim.camera, start_distance=math.hypot(*placement),
                          v_range=collect.v_range, w_range=collect.w_range, model_path=config.model)


@dataclass
class EpisodeResult:
    """One policy's episode: its index, its metrics row, what happened, and what it cost."""

    index: int
    row: dict
    episode: Episode
    seconds: float  # wall time of the episode
    network_seconds: float  # of which in a network


def run_policy_chunk(config: TrackConfig, collect: CollectConfig, policy_name: str, episodes: list[int],
                     scripted: np.ndarray | None, folder: Path) -> list[EpisodeResult]:
    """Episodes of one policy (a worker's job), each in a fresh scene so none depends on another."""
    out = []
    policy = None
    for index in episodes:
        plan = episode_plan(config, collect, index, scripted)
        context = _context(config, collect, plan.placement)
        if policy is None:
            policy = make_policy(policy_name, context)
        policy.context = context
        video = EpisodeVideo(folder / f"video_{policy_name}.mp4", collect) if config.video and index == 0 else None
        network_before, started = policy.network_seconds, time.perf_counter()
        with Scene(collect.sim) as scene:
            episode = run_episode(scene, collect, policy, plan.commands, plan.placement, plan.start, plan.rng,
                                  config.distance_band,
                                  on_frame=video.add if video else None)
        seconds = time.perf_counter() - started
        if video:
            video.close()
        row = episode_metrics(episode, len(plan.commands), collect.sim.camera.hfov_deg, policy.is_classifier)
        out.append(EpisodeResult(index, row, episode, seconds, policy.network_seconds - network_before))
    return out


def track(config: TrackConfig, resume: bool = False, on_progress: Callable[[int, int], None] | None = None
          ) -> TrackResult | ServoResult:
    """Run every policy of ``config`` on the same episodes and write the run folder."""
    collect = scene_config(config)
    if config.mode == "continuous":
        return track_continuous(config, collect, resume, on_progress)
    check_policy_names(config.policies)
    if "model" in config.policies:
        if not config.model:
            raise UserInputError("policy 'model' needs --model with a checkpoint made by `deeptrack train`")
        # a missing, foreign or unsafe file, or one for other classes, is refused before any work
        check_classes(checkpoint_classes(load_checkpoint(config.model)), np.asarray(collect.classes), config.model,
                      config.data or "the checkpoint's scene")
    scripted = None
    if config.scenario == "file":
        scripted = load_scenario_file(config.scenario_file, collect.v_range, collect.w_range)
    folder = open_run_folder(config.out, resume)
    write_config(folder, {"track": config.to_dict(), "collect": collect.to_dict()})
    results = _run_all(config, collect, scripted, folder, on_progress)
    return _write_outputs(config, collect, folder, results)


def _run_all(config, collect, scripted, folder, on_progress) -> dict[str, list[EpisodeResult]]:
    workers = config.workers or mp.cpu_count()
    chunks = [(name, list(range(k, config.episodes, workers))) for name in config.policies for k in range(workers)]
    chunks = [(name, eps) for name, eps in chunks if eps]
    results: dict[str, list[EpisodeResult]] = {name: [] for name in config.policies}
    done = 0
    if workers <= 1:
        for name, eps in chunks:
            for item in run_policy_chunk(config, collect, name, eps, scripted, folder):
                results[name].append(item)
                done += 1
                if on_progress:
                    on_progress(done, len(config.policies) * config.episodes)
        return results
    with ProcessPoolExecutor(workers, mp_context=mp.get_context("spawn")) as pool:
        futures = {pool.submit(run_policy_chunk, config, collect, name, eps, scripted, folder): name
                   for name, eps in chunks}
        for future in as_completed(futures):
            items = future.result()
            results[futures[future]] += items
            done += len(items)
            if on_progress:
                on_progress(done, len(config.policies) * config.episodes)
    return results


def _write_outputs(config: TrackConfig, collect: CollectConfig, folder: Path,
                   results: dict[str, list[EpisodeResult]]) -> TrackResult:
    summary, rows, timing, drawn = {}, {}, {}, {}
    for name, items in results.items():
        items.sort(key=lambda item: item.index)
        rows[name] = [{"episode": item.index, **item.row} for item in items]
        summary[name] = summarize([item.row for item in items])
        steps = sum(len(item.episode.relative) for item in items)
        timing[name] = {"seconds_per_step": sum(item.seconds for item in items) / max(steps, 1),
                        "network_ms_per_step": 1000 * sum(item.network_seconds for item in items) / max(steps, 1)}
        drawn[name] = [item.episode for item in items[:config.trajectories]]
    payload = {"config": config.to_dict(), "summary": summary, "timing": timing, "episodes": rows}
    write_json(folder / "track.json", payload)
    table = [{"policy": name, **row} for name, policy_rows in rows.items() for row in policy_rows]
    write_csv(folder / "track.csv", table, fieldnames=["policy", "episode", *METRICS, "lost_reason"])
    plot_trajectories(drawn, folder / "trajectories.png")
    return TrackResult(folder, summary, rows, timing)


def format_table(result: TrackResult) -> str:
    head = (f"{'policy':<14}{'success':>9}{'steps':>13}{'dist err m':>15}{'bearing err deg':>17}"
            f"{'reward':>15}{'step acc':>10}")
    lines = [head]
    for name, s in result.summary.items():
        acc = s["step_accuracy"]["mean"]
        lines.append(
            f"{name:<14}{s['success']['mean']:>9.2f}"
            f"{s['steps_tracked']['mean']:>7.1f}±{s['steps_tracked']['std']:<5.1f}"
            f"{s['distance_error_m']['mean']:>9.3f}±{s['distance_error_m']['std']:<5.3f}"
            f"{s['bearing_error_deg']['mean']:>11.2f}±{s['bearing_error_deg']['std']:<5.2f}"
            f"{s['reward']['mean']:>9.1f}±{s['reward']['std']:<5.1f}"
            f"{'' if math.isnan(acc) else f'{acc:.3f}':>10}")
    lines.append("")
    lines.append("time per step: " + ", ".join(
        f"{name} {t['seconds_per_step'] * 1000:.0f} ms (network {t['network_ms_per_step']:.1f} ms)"
        for name, t in result.timing.items()))
    return "\n".join(lines)
