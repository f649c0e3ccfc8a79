"""`track --mode continuous`: both robots move at once (``FollowEnv``), the follower acts at camera rate."""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from deeptrack_cli.configs.track import TrackConfig
from deeptrack_cli.envs.episode import ServoEpisode, WorldEpisode
from deeptrack_cli.envs.follow import FollowEnv
from deeptrack_cli.envs.follow_spec import track_spec
from deeptrack_cli.formats import CONTINUOUS
from deeptrack_cli.track.modes.base import Column, Finished, TrackMode
from deeptrack_cli.track.modes.continuous_metrics import METRICS, episode_metrics
from deeptrack_cli.track.modes.field_metrics import FIELD_METRICS, field_metrics
from deeptrack_cli.track.modes.losses import draw_losses
from deeptrack_cli.viz.servo_errors import plot_errors

TICK_ARRAYS = {"time": None, "distance": None, "bearing": None, "visible": None, "target_command": 2,
               "follower_command": 2, "follower_path": 3, "target_path": 3}  # name: width (None: one value a tick)


def start_ranges(config: TrackConfig) -> dict[str, list[float]]:
    return {"distance_m": list(config.start_distance),
            "bearing_deg": [-config.start_bearing_deg, config.start_bearing_deg],
            "heading_deg": [-config.start_heading_deg, config.start_heading_deg]}


class Continuous(TrackMode):
    name = CONTINUOUS
    world_spec = staticmethod(track_spec)
    metrics = (*METRICS, *FIELD_METRICS)
    csv_columns = (*METRICS, *FIELD_METRICS, "lost_reason", "collided_with", "mislead_time_s", "standoff_m",
                   "relocations")
    name_width = 15
    table = (Column("success", "success", 8, 2), Column("tracked s", "time_tracked_s", 14, 1, spread=True),
             Column("dist err m", "distance_error_m", 14, 3, spread=True),
             Column("bearing deg", "bearing_error_deg", 14, 1, spread=True),
             Column("reward", "reward", 15, 1, spread=True), Column("collide", "collision", 8, 2),
             Column("unseen", "invisible_frames", 8, 1), Column("track", "tracking_rate", 7, 2),
             Column("mislead", "mislead", 8, 2), Column("RTF", "real_time_factor", 7, 1))
    plots = ("trajectories.png", "errors.png")

    @property
    def video_fps(self) -> float:
        return self.config.camera_hz

    def sections(self) -> dict:
        sim = dataclasses.asdict(self.spec.sim)
        return {**super().sections(), "sim": sim, "start_ranges": start_ranges(self.config)}

    def payload_head(self) -> dict:
        return {"mode": CONTINUOUS, "start_ranges": start_ranges(self.config)}

    def environment(self, render_mode: str | None) -> FollowEnv:
        return FollowEnv(self.spec, render_mode)

    def row(self, world: FollowEnv, policy, seconds: float) -> dict:
        """The active-tracking figures and the field's (tracking rate, mislead, what was hit)."""
        config, episode, hfov = self.config, world.episode, self.spec.camera.hfov_deg
        row = episode_metrics(episode, config.distance_band, hfov, seconds)
        planned = int(round(config.seconds * config.camera_hz)) + 1
        row.update(field_metrics(episode, config.distance_band, hfov, config.lost_seconds, 1.0 / config.camera_hz,
                                 planned))
        return row

    def timing(self, finished: dict[str, list[Finished]], wall: float, ran: int) -> dict:
        rows = [item.row for items in finished.values() for item in items]
        simulated = sum(r["time_tracked_s"] if not r["success"] else self.config.seconds for r in rows)
        timing = {"wall_seconds": wall, "episodes_run": ran, "simulated_seconds_all": simulated,
                  "real_time_factor_per_worker": float(np.mean([r["real_time_factor"] for r in rows]))}
        if ran == len(rows) and wall > 0:
            timing["real_time_factor_all_cores"] = simulated / wall
        return timing

    def notes(self, timing: dict) -> list[str]:
        ranges = start_ranges(self.config)
        lines = [f"starts: distance {ranges['distance_m'][0]:g}-{ranges['distance_m'][1]:g} m, "
                 f"bearing +-{ranges['bearing_deg'][1]:g} deg, "
                 f"relative heading +-{ranges['heading_deg'][1]:g} deg; track: tracking rate; "
                 "RTF per worker (simulated s per wall s)"]
        if "real_time_factor_all_cores" in timing:
            lines.append(f"wall {timing['wall_seconds']:.0f} s, real-time factor on all cores "
                         f"{timing['real_time_factor_all_cores']:.1f}")
        return lines

    def draw(self, folder: Path, episodes: dict[str, list[ServoEpisode]]) -> None:
        plot_errors(episodes, self.config.seconds, folder / "errors.png")
        draw_losses(self.spec, folder, episodes)

    @staticmethod
    def encode(episode: ServoEpisode) -> dict[str, np.ndarray]:
        arrays = {name: np.asarray(getattr(episode, name)) if width is None else
                  np.asarray(getattr(episode, name)).reshape(-1, width) for name, width in TICK_ARRAYS.items()}
        if isinstance(episode, WorldEpisode) and episode.distractors:  # (T, K, 3) [forward, left, heading] per tick
            arrays["distractors"] = np.stack([np.asarray(d).reshape(-1, 3) for d in episode.distractors])
        return arrays

    @staticmethod
    def decode(arrays: Mapping[str, np.ndarray], row: dict) -> ServoEpisode:
        kind, extra = ServoEpisode, {}
        if "distractors" in arrays:
            kind, extra = WorldEpisode, {"distractors": list(arrays["distractors"]),
                                         "collided_with": row.get("collided_with") or None}
        episode = kind(standoff=row["standoff_m"], **{name: list(arrays[name]) for name in TICK_ARRAYS},
                       lost_reason=row["lost_reason"] or None, relocations=row["relocations"], **extra)
        episode.lost_time = episode.time[-1] if episode.lost_reason else None
        return episode
