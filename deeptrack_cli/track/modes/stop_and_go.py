"""`track --mode stop-and-go`: the paper's protocol (``StopAndGoEnv``), one pair a step."""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from deeptrack_cli.envs.stop_and_go import StopAndGoEnv, stop_and_go_spec
from deeptrack_cli.envs.stop_and_go_episode import Episode
from deeptrack_cli.formats import STOP_AND_GO
from deeptrack_cli.track.modes.base import Column, Finished, TrackMode
from deeptrack_cli.track.modes.stop_and_go_metrics import METRICS, episode_metrics

NO_ANSWER = -1  # the class stored for a step the policy answered no class
STEP_ARRAYS = {"commands": 2, "actions": 2, "relative": 3, "follower_path": 3, "target_path": 3}  # name: width


class StopAndGo(TrackMode):
    name = STOP_AND_GO
    world_spec = staticmethod(stop_and_go_spec)
    metrics = METRICS
    csv_columns = (*METRICS, "lost_reason")
    name_width = 14
    table = (Column("success", "success", 9, 2), Column("steps", "steps_tracked", 13, 1, spread=True),
             Column("dist err m", "distance_error_m", 15, 3, spread=True),
             Column("bearing err deg", "bearing_error_deg", 17, 2, spread=True),
             Column("reward", "reward", 15, 1, spread=True), Column("step acc", "step_accuracy", 10, 3))
    video_fps = 2.0  # frames a second of video: one a protocol step, slow enough to read

    def environment(self, render_mode: str | None) -> StopAndGoEnv:
        return StopAndGoEnv(self.spec, render_mode)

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
        steps = {name: np.asarray(getattr(episode, name)).reshape(-1, width) for name, width in STEP_ARRAYS.items()}
        return {**steps, "placement": np.asarray(episode.placement),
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
