"""The stop-and-go figures of an episode (the paper's protocol), summarised over episodes by the session."""

from __future__ import annotations

import math

import numpy as np

from deeptrack_cli.envs.stop_and_go_episode import Episode, bearing, step_reward

METRICS = ("steps_tracked", "success", "distance_error_m", "bearing_error_deg", "reward", "step_accuracy")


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

