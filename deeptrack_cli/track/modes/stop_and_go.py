"""`track --mode stop-and-go`: the paper's protocol (``StopAndGoEnv``), one pair a step, and its figures."""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np

from deeptrack_cli.envs.stop_and_go import StopAndGoEnv, stop_and_go_spec
from deeptrack_cli.envs.stop_and_go_episode import Episode, bearing, step_reward
from deeptrack_cli.formats import STOP_AND_GO
from deeptrack_cli.track.modes.base import Column, Finished, TrackMode, arrays_of

METRICS = ("steps_tracked", "success", "distance_error_m", "bearing_error_deg", "reward", "step_accuracy")
STEP_ARRAYS = {"commands": 2, "actions": 2, "relative": 3, "follower_path": 3, "target_path": 3}  # name: width
NO_ANSWER = -1  # the class stored for a step the policy answered no class


def episode_metrics(episode: Episode, steps: int, hfov_deg: float, is_classifier: bool) -> dict:
    placement = np.array([*episode.placement, 0.0])
    rho0, theta0 = math.hypot(*episode.placement), bearing(placement)
    rel = np.asarray(episode.relative)
    rho = np.hypot(rel[:, 0], rel[:, 1])
    theta = np.arctan2(rel[:, 1], rel[:, 0])
    rewards = [step_reward(r, rho0, theta0, math.radians(hfov_deg)) for r in rel]
    if episode.lost_at is not None:
        rewards[-1] = -1.0  # losing the target is the worst a step can do
    tracked = episode.lost_at - 1 if episode.lost_at is not None else len(rel)
    row = {
        "steps_tracked": tracked,
        "success": float(episode.lost_at is None and len(rel) == steps),
        "distance_error_m": float(np.mean(np.abs(rho - rho0))),
        "bearing_error_deg": float(np.degrees(np.mean(np.abs(theta - theta0)))),
        "reward": float(np.sum(rewards)),
        "step_accuracy": float("nan"),
        "lost_reason": episode.lost_reason or "",
    }
    if is_classifier:
        answered = [(p, t) for p, t in zip(episode.predicted, episode.true_class, strict=True) if p is not None]
        if answered:
            row["step_accuracy"] = float(np.mean([p == t for p, t in answered]))
    return row


class StopAndGo(TrackMode):
    name = STOP_AND_GO
    world_spec = staticmethod(stop_and_go_spec)
    environment_class = StopAndGoEnv
    metrics = METRICS
    csv_columns = (*METRICS, "lost_reason")
    name_width = 14
    table = (Column("success", "success", 9, 2), Column("steps", "steps_tracked", 13, 1, spread=True),
             Column("dist err m", "distance_error_m", 15, 3, spread=True),
             Column("bearing err deg", "bearing_error_deg", 17, 2, spread=True),
             Column("reward", "reward", 15, 1, spread=True), Column("step acc", "step_accuracy", 10, 3))
    video_fps = 2.0  # one frame a protocol step, slow enough to read

    def row(self, world: StopAndGoEnv, policy, seconds: float) -> dict:
        return episode_metrics(world.episode, len(world.plan.commands), self.spec.camera.hfov_deg,
                               policy.is_classifier)

    def timing(self, finished: dict[str, list[Finished]], wall: float, ran: int) -> dict:
        """Per policy: wall seconds a step, and milliseconds of it in a network."""
        out = {}
        for name, items in finished.items():
            steps = max(sum(len(item.episode.relative) for item in items), 1)
            out[name] = {"seconds_per_step": sum(item.seconds for item in items) / steps,
                         "network_ms_per_step": 1000 * sum(item.network_seconds for item in items) / steps}
        return out

    def notes(self, timing: dict) -> list[str]:
        return ["time per step: " + ", ".join(
            f"{name} {t['seconds_per_step'] * 1000:.0f} ms (network {t['network_ms_per_step']:.1f} ms)"
            for name, t in timing.items())]

    @staticmethod
    def encode(episode: Episode) -> dict[str, np.ndarray]:
        return {**arrays_of(episode, STEP_ARRAYS), "placement": np.asarray(episode.placement),
                "predicted": np.array([NO_ANSWER if k is None else k for k in episode.predicted], dtype=np.int64),
                "true_class": np.asarray(episode.true_class, dtype=np.int64),
                "lost_at": np.array(episode.lost_at or 0)}  # 1-based: 0 is never lost

    @staticmethod
    def decode(arrays: Mapping[str, np.ndarray], row: dict) -> Episode:
        steps = {name: list(arrays[name]) for name in STEP_ARRAYS}
        return Episode(placement=tuple(float(x) for x in arrays["placement"]), **steps,
                       predicted=[None if k == NO_ANSWER else int(k) for k in arrays["predicted"]],
                       true_class=[int(k) for k in arrays["true_class"]], lost_reason=row["lost_reason"] or None,
                       lost_at=int(arrays["lost_at"]) or None)
