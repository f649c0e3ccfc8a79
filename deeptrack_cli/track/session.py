"""`deeptrack track`: every policy on the same seeded episodes; table, JSON, CSV, plots, video."""

from __future__ import annotations

import math
import multiprocessing as mp
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from deeptrack_cli.backends import open_backend
from deeptrack_cli.configs.collect import CollectConfig
from deeptrack_cli.configs.track import TrackConfig
from deeptrack_cli.envs.limits import top_speeds
from deeptrack_cli.envs.rollout import rollout
from deeptrack_cli.envs.stop_and_go import StopAndGoEnv, StopAndGoSpec, stop_and_go_spec
from deeptrack_cli.envs.stop_and_go_episode import Episode
from deeptrack_cli.files import write_csv, write_json
from deeptrack_cli.paths import check_outputs
from deeptrack_cli.policies import REGISTRY, check_policy_names, make_policy
from deeptrack_cli.policies.base import STOP_AND_GO, PolicyContext
from deeptrack_cli.runs import open_run_folder, write_config
from deeptrack_cli.track.continuous.session import ServoResult, track_continuous
from deeptrack_cli.track.metrics import METRICS, episode_metrics, summarize
from deeptrack_cli.track.scene import scene_config
from deeptrack_cli.track.video import FrameVideo
from deeptrack_cli.viz.trajectories import plot_trajectories
from deeptrack_cli.workers import Backend, report, run_in_workers

VIDEO_FPS = 2.0  # stop-and-go frames a second of video: one a protocol step, slow enough to read


@dataclass
class TrackResult:
    folder: Path
    summary: dict[str, dict[str, dict[str, float]]]  # policy -> metric -> mean/std
    episodes: dict[str, list[dict]]  # policy -> per-episode rows
    timing: dict[str, dict[str, float]]  # policy -> seconds per step, network ms per step


def policy_context(spec: StopAndGoSpec, model_path: str | None) -> PolicyContext:
    """What a stop-and-go policy is made with; ``rollout`` sets each episode's start distance."""
    collect = spec.collect
    return PolicyContext(mode=STOP_AND_GO, camera=collect.sim.camera, classes=np.asarray(collect.classes),
                         step_seconds=collect.step_seconds, model_path=model_path, v_range=collect.v_range,
                         w_range=collect.w_range, limits=top_speeds(collect.sim.robot))


@dataclass
class EpisodeResult:
    """One policy's episode: its index, its metrics row, what happened, and what it cost."""

    index: int
    row: dict
    episode: Episode
    seconds: float  # wall time of the episode
    network_seconds: float  # of which in a network


def run_policy_chunk(config: TrackConfig, spec: StopAndGoSpec, policy_name: str, episodes: list[int],
                     folder: Path) -> list[EpisodeResult]:
    """Episodes of one policy (a worker's job), each in a fresh scene so none depends on another."""
    out = []
    policy = make_policy(policy_name, policy_context(spec, config.model))
    env = StopAndGoEnv(spec, render_mode="rgb_array" if config.video else None)
    try:
        for index in episodes:
            video = FrameVideo(folder / f"video_{policy_name}.mp4", VIDEO_FPS) if config.video and index == 0 else None
            network_before, started = policy.network_seconds, time.perf_counter()
            episode = rollout(env, policy, episode=index,
                              on_step=(lambda world, _action, video=video: video.add(world.render())) if video
                              else None)
            seconds = time.perf_counter() - started
            if video:
                video.close()
            row = episode_metrics(episode, len(env.unwrapped.plan.commands), spec.collect.sim.camera.hfov_deg,
                                  policy.is_classifier)
            out.append(EpisodeResult(index, row, episode, seconds, policy.network_seconds - network_before))
            report(index)
    finally:
        env.close()
    return out


def track(config: TrackConfig, resume: bool = False, on_progress: Callable[[int, int], None] | None = None
          ) -> TrackResult | ServoResult:
    """Run every policy of ``config`` on the same episodes and write the run folder."""
    check_outputs({}, {"--model": config.model or None, "--data": config.data or None},
                  folders={"--out": config.out})  # before a checkpoint or a dataset is read
    collect = scene_config(config.data, config.model, config.mode)
    if config.mode == "continuous":
        return track_continuous(config, collect, resume, on_progress)
    check_policy_names(config.policies, STOP_AND_GO)
    spec = stop_and_go_spec(config, collect)
    for name in config.policies:  # a missing, foreign or unsafe checkpoint is refused before any work
        REGISTRY.check_setup(name, policy_context(spec, config.model))
    with open_backend(config.backend, config.ray_address, config.workers) as backend:
        folder = open_run_folder(config.out, resume)
        write_config(folder, {"track": config.to_dict(), "collect": collect.to_dict()})
        results = _run_all(config, spec, folder, on_progress, backend)
    return _write_outputs(config, collect, folder, results)


def _run_all(config: TrackConfig, spec: StopAndGoSpec, folder: Path, on_progress, backend: Backend
             ) -> dict[str, list[EpisodeResult]]:
    """Every policy's episodes in chunks (policy, every ``workers``-th episode), one chunk a job."""
    workers = config.workers or mp.cpu_count()
    chunks = [(name, list(range(k, config.episodes, workers))) for name in config.policies for k in range(workers)]
    chunks = [(name, eps) for name, eps in chunks if eps]
    total = len(config.policies) * config.episodes
    done = 0

    def count(_index: int) -> None:
        nonlocal done
        done += 1
        if on_progress:
            on_progress(min(done, total), total)  # a retried job reports its episodes again

    jobs = [(config, spec, name, eps, folder) for name, eps in chunks]
    chunk_results = run_in_workers(run_policy_chunk, jobs, min(workers, len(jobs)), count, backend, shared=folder)
    results: dict[str, list[EpisodeResult]] = {name: [] for name in config.policies}
    for (name, _eps), items in zip(chunks, chunk_results, strict=True):
        results[name] += items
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
