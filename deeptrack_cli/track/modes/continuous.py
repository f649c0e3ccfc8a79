"""`track --mode continuous`: both robots move at once (``FollowEnv``), the follower acts at camera rate.

Its figures, in the active-tracking benchmarks' conventions, per episode: success (kept to the end),
time tracked, the mean distance error |d - d*| and bearing error |b| over the ticks while tracked, the
dense reward of AD-VAT / D-VAT summed over those ticks, r = 1 - |d - d*| / d_max - |b| / b_max clipped
at -1 (d_max: the distance band, band * d*; b_max: half the camera's field of view, so r reaches 0 at the
edge of the band or of the image and a loss ends the return), whether the robots touched, the frames in
which the target was not visible, and the real-time factor; beside them the field's (field_metrics.py)."""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from deeptrack_cli.envs.episode import ServoEpisode, WorldEpisode, band_margin, tracking_reward
from deeptrack_cli.envs.follow import FollowEnv
from deeptrack_cli.envs.follow_spec import track_spec
from deeptrack_cli.formats import CONTINUOUS
from deeptrack_cli.track.modes.base import Column, Finished, TrackMode, arrays_of
from deeptrack_cli.track.modes.field_metrics import FIELD_METRICS, field_metrics
from deeptrack_cli.track.modes.losses import draw_losses
from deeptrack_cli.viz.servo_errors import plot_errors

METRICS = ("success", "time_tracked_s", "distance_error_m", "bearing_error_deg", "reward", "reward_per_step",
           "collision", "invisible_frames", "real_time_factor", "band_margin_m")
TICK_ARRAYS = {"time": None, "distance": None, "bearing": None, "visible": None, "target_command": 2,
               "follower_command": 2, "follower_path": 3, "target_path": 3}  # name: width (None: one value a tick)


def episode_metrics(episode: ServoEpisode, distance_band: float, hfov_deg: float, wall_seconds: float) -> dict:
    tracked = len(episode.time) - (1 if episode.lost_reason else 0)  # the losing tick is not tracked
    tracked = max(tracked, 1)
    d = np.asarray(episode.distance[:tracked])
    b = np.asarray(episode.bearing[:tracked])
    rewards = tracking_reward(episode.distance, episode.bearing, episode.standoff, distance_band, hfov_deg)[:tracked]
    simulated = episode.time[-1]
    return {
        "success": float(episode.lost_reason is None),
        "time_tracked_s": float(episode.lost_time if episode.lost_reason else simulated),
        "distance_error_m": float(np.mean(np.abs(d - episode.standoff))),
        "bearing_error_deg": float(np.degrees(np.mean(np.abs(b)))),
        "reward": float(rewards.sum()),
        "reward_per_step": float(rewards.mean()),
        "collision": float(episode.lost_reason == "collision"),  # the follower touched the target, or anything
        "invisible_frames": int(np.sum(~np.asarray(episode.visible))),
        "real_time_factor": float(simulated / wall_seconds) if wall_seconds > 0 else float("nan"),
        "lost_reason": episode.lost_reason or "",
        "standoff_m": float(episode.standoff),
        "relocations": int(episode.relocations),
        "band_margin_m": band_margin(episode, distance_band),
    }


class Continuous(TrackMode):
    name = CONTINUOUS
    world_spec = staticmethod(track_spec)
    environment_class = FollowEnv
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

    @property
    def start_ranges(self) -> dict[str, list[float]]:
        config = self.config
        return {"distance_m": list(config.start_distance),
                "bearing_deg": [-config.start_bearing_deg, config.start_bearing_deg],
                "heading_deg": [-config.start_heading_deg, config.start_heading_deg]}

    def sections(self) -> dict:
        return {**super().sections(), "sim": dataclasses.asdict(self.spec.sim), "start_ranges": self.start_ranges}

    def payload_head(self) -> dict:
        return {"mode": self.name, "start_ranges": self.start_ranges}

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
        (near, far), config = self.config.start_distance, self.config
        lines = [f"starts: distance {near:g}-{far:g} m, bearing +-{config.start_bearing_deg:g} deg, relative heading "
                 f"+-{config.start_heading_deg:g} deg; track: tracking rate; RTF per worker (simulated s per wall s)"]
        if "real_time_factor_all_cores" in timing:
            lines.append(f"wall {timing['wall_seconds']:.0f} s, real-time factor on all cores "
                         f"{timing['real_time_factor_all_cores']:.1f}")
        return lines

    def draw(self, folder: Path, episodes: dict[str, list[ServoEpisode]]) -> None:
        plot_errors(episodes, self.config.seconds, folder / "errors.png")
        draw_losses(self.spec, folder, episodes)

    @staticmethod
    def encode(episode: ServoEpisode) -> dict[str, np.ndarray]:
        arrays = arrays_of(episode, TICK_ARRAYS)
        if isinstance(episode, WorldEpisode) and episode.distractors:  # (T, K, 3) [forward, left, heading] per tick
            arrays["distractors"] = np.stack([np.asarray(d).reshape(-1, 3) for d in episode.distractors])
        return arrays

    @staticmethod
    def decode(arrays: Mapping[str, np.ndarray], row: dict) -> ServoEpisode:
        kind, extra = ServoEpisode, {}
        if "distractors" in arrays:
            kind, extra = WorldEpisode, {"distractors": list(arrays["distractors"]),
                                         "collided_with": row.get("collided_with") or None}
        episode = kind(standoff=row["standoff_m"], lost_reason=row["lost_reason"] or None,
                       relocations=row["relocations"], **{name: list(arrays[name]) for name in TICK_ARRAYS}, **extra)
        episode.lost_time = episode.time[-1] if episode.lost_reason else None
        return episode
