"""One episode of a finished continuous `track` run played again, as the run played it, with a frame hook; and the
follower's views before a lost or misled episode's moment, as one picture (benchmarks/lost_views.py).

The run folder's config.json gives the run's TrackConfig (read as ``track --resume`` reads it, the flat world
form of older folders folded) and the scene it ran in; an episode is drawn from the run's seed and its index, so
playing it again with the same policy gives the same episode. A replay runs torch on one thread, as the run's
workers did, and says whether it found what track.json says: the lost reason, the loss time and the mislead.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import math
import sys
from collections import deque
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import gymnasium as gym
import numpy as np

from deeptrack_cli.configs.collect import collect_config_from_dict
from deeptrack_cli.configs.loader import config_from_dict
from deeptrack_cli.configs.track import TrackConfig
from deeptrack_cli.envs.overlay import FONT
from deeptrack_cli.envs.rollout import StepHook
from deeptrack_cli.errors import UserInputError, one_line
from deeptrack_cli.files import atomic_path
from deeptrack_cli.policies import REGISTRY, make_policy
from deeptrack_cli.runs import CONFIG_FILE
from deeptrack_cli.track.modes import track_mode
from deeptrack_cli.track.modes.base import Finished, TrackMode
from deeptrack_cli.track.modes.continuous import Continuous
from deeptrack_cli.track.scene import scene_config
from deeptrack_cli.track.session import one_thread, run_episode

TRACK_FILE = "track.json"
VIEWS_FOLDER = "views"
BEFORE_SECONDS = (3.0, 2.0, 1.0, 0.0)  # the strip's frames: this long before the moment, s
TIME_TOLERANCE = 1e-6  # s: a replayed time equal to the run's within this matches
CAPTION_HEIGHT = 46  # px under each frame: its time, and the episode's lost reason
HEADER_HEIGHT = 30  # px above the strip: the episode, and whether the replay matched
CAPTION_SCALE, HEADER_SCALE = 0.5, 0.55
MATCH_COLOR, MISMATCH_COLOR, TEXT_COLOR = (120, 230, 120), (255, 80, 80), (255, 255, 255)  # RGB
BLANK = 40  # grey of a frame before the episode's start


@dataclass(frozen=True)
class TrackRun:
    """A finished continuous run folder: its mode, rebuilt from config.json, and track.json's rows per policy."""

    folder: Path
    mode: TrackMode
    rows: dict[str, list[dict[str, Any]]]

    @property
    def period(self) -> float:
        """Seconds between two frames of an episode."""
        return 1.0 / self.mode.config.camera_hz

    def row(self, policy: str, index: int) -> dict[str, Any]:
        """track.json's row of episode ``index`` of ``policy``."""
        self.check_policy(policy)
        found = [row for row in self.rows[policy] if row.get("episode") == index]
        if not found:
            raise UserInputError(f"run folder {self.folder} has no episode {index} of {policy} (it ran episodes "
                                 f"0..{len(self.rows[policy]) - 1}); pick one of those")
        return found[0]

    def check_policy(self, policy: str) -> None:
        if policy not in self.rows:
            raise UserInputError(f"policy {policy} is not in run folder {self.folder} (it ran "
                                 f"{', '.join(self.rows)}); pick one of those")


def open_track_run(folder: str | Path) -> TrackRun:
    """The finished continuous `track` run in ``folder``; a folder that is not one is a UserInputError naming
    what is wrong and the fix."""
    folder = Path(folder)
    if not folder.is_dir():
        raise UserInputError(f"run folder {one_line(folder)} does not exist; pass the --out folder of a finished "
                             "`deeptrack track --mode continuous` run")
    config_path, track_path = folder / CONFIG_FILE, folder / TRACK_FILE
    stored = _read_json(config_path, "it is not a run folder; pass the --out folder of a `deeptrack track` run")
    if not isinstance(stored, dict) or not isinstance(stored.get("track"), dict):
        raise UserInputError(f"{config_path} holds no track config: {folder} is not a `deeptrack track` run; pass "
                             "the --out folder of a `deeptrack track --mode continuous` run")
    # a replay never films over the run's video
    config = dataclasses.replace(config_from_dict(TrackConfig, stored["track"], source=str(config_path)), video=False)
    collect = stored.get("collect")  # the scene the run ran in, as it stored it
    scene = collect_config_from_dict(collect, f"{config_path} collect") if isinstance(collect, dict) else \
        scene_config(config.data, config.model or config.detector, config.mode)
    mode = track_mode(config, scene)
    if not isinstance(mode, Continuous):  # the mode object says; its episodes are frames in time
        raise UserInputError(f"run folder {folder} is a {mode.name} run, whose episodes are pairs, not frames in "
                             "time; pass a `deeptrack track --mode continuous` run")
    payload = _read_json(track_path, f"the run has not finished; finish it with `deeptrack track --resume --config "
                                     f"{config_path}`")
    episodes = payload.get("episodes") if isinstance(payload, dict) else None
    if not isinstance(episodes, dict) or not all(isinstance(rows, list) for rows in episodes.values()):
        raise UserInputError(f"{track_path} holds no episode rows; run the track again into a new --out")
    return TrackRun(folder, mode, episodes)


def _read_json(path: Path, fix: str) -> Any:
    if not path.is_file():
        raise UserInputError(f"{path} does not exist: {fix}")
    try:
        return json.loads(path.read_text())
    except (ValueError, UnicodeDecodeError) as err:
        raise UserInputError(f"{path} is not JSON ({one_line(err)[:100]}); {fix}") from None


def misled(row: dict[str, Any]) -> bool:
    return row.get("mislead") == 1.0


def lost_or_misled(row: dict[str, Any]) -> bool:
    """Whether an episode's row says it was lost or followed a distractor: an episode to look at."""
    return bool(row.get("lost_reason")) or misled(row)


def episodes_to_draw(run: TrackRun, policies: Sequence[str] | None = None, episodes: Sequence[int] | None = None,
                     most: int | None = None) -> dict[str, list[int]]:
    """Per policy (every one of the run's by default), the lost or misled episodes among ``episodes`` (all by
    default), the first ``most`` of them; a policy that cannot be made now (its checkpoint gone) is refused here,
    before any replay."""
    if most is not None and most < 1:
        raise UserInputError(f"--max {most}: at least 1 picture a policy; pass --max 1 or more")
    chosen = list(run.rows) if policies is None else list(dict.fromkeys(policies))
    for policy in chosen:
        run.check_policy(policy)
    picked = {}
    for policy in chosen:
        rows = run.rows[policy] if episodes is None else [run.row(policy, index) for index in episodes]
        indices = [row["episode"] for row in rows if lost_or_misled(row)]
        picked[policy] = indices if most is None else indices[:most]
        if picked[policy]:
            REGISTRY.check_setup(policy, run.mode.context())
    return picked


def replay_episode(run: TrackRun, policy: str, index: int, on_step: StepHook | None = None, render: bool = True
                   ) -> Finished:
    """Episode ``index`` of ``policy`` played again as the run played it; ``on_step(world, action)`` sees every
    frame (``world.render()`` draws the follower's view with its overlay when ``render``). Its row is the run's
    row of the replay, to compare with track.json's (``same_outcome``)."""
    run.check_policy(policy)
    mode = run.mode
    made = make_policy(policy, mode.context())
    with _one_thread():  # as the run's workers: another thread count moves a network's last bits
        env: gym.Env = mode.environment("rgb_array" if render else None)
        try:
            return run_episode(mode, env, made, index, run.folder, on_step)
        finally:
            env.close()


@contextlib.contextmanager
def _one_thread() -> Iterator[None]:
    """Torch (when loaded) on one thread inside the block, as the session's workers run; the caller's count after."""
    torch = sys.modules.get("torch")
    threads = torch.get_num_threads() if torch is not None else None
    one_thread()
    try:
        yield
    finally:
        if threads is not None:
            sys.modules["torch"].set_num_threads(threads)


def _same_time(a: Any, b: Any) -> bool:
    a, b = float(a), float(b)
    return (math.isnan(a) and math.isnan(b)) or abs(a - b) <= TIME_TOLERANCE


def same_outcome(replayed: dict[str, Any], stored: dict[str, Any]) -> bool:
    """Whether a replayed row found what the run's did: the lost reason, the loss time (or the end, kept), the
    mislead and its time."""
    return (replayed["lost_reason"] == stored.get("lost_reason") and
            _same_time(replayed["time_tracked_s"], stored.get("time_tracked_s", math.nan)) and
            misled(replayed) == misled(stored) and
            _same_time(replayed["mislead_time_s"], stored.get("mislead_time_s", math.nan)))


def outcome(row: dict[str, Any]) -> str:
    """What a row says happened, in words: 'lost (out of view) at 3.1 s, misled at 1.2 s'."""
    said = [f"lost ({row['lost_reason']}) at {row['time_tracked_s']:.1f} s" if row.get("lost_reason") else
            f"kept to {row['time_tracked_s']:.1f} s"]
    if misled(row):
        said.append(f"misled at {row['mislead_time_s']:.1f} s")
    return ", ".join(said)


class FrameKeeper:
    """An ``on_step`` hook keeping rendered frames: the last ``span`` s of the episode, and the frame nearest each
    of the ``wanted`` times."""

    def __init__(self, period: float, span: float, wanted: Sequence[float] = ()):
        self.period = period
        self.recent: deque[tuple[float, np.ndarray]] = deque(maxlen=int(round(span / period)) + 2)
        self.wanted = {float(t): (math.inf, None) for t in wanted}  # time -> (how far, (time, frame))

    def __call__(self, world: gym.Env, _action: Any) -> None:
        now, frame = float(world.time), world.render()
        self.recent.append((now, frame))
        for t, (gap, _) in self.wanted.items():
            if abs(now - t) < gap:
                self.wanted[t] = (abs(now - t), (now, frame))

    @property
    def end(self) -> float:
        """The time of the last frame seen."""
        return self.recent[-1][0]

    def frame_at(self, t: float) -> tuple[float, np.ndarray] | None:
        """The kept frame nearest ``t`` (its time and image), or None when none lies within half a frame of it."""
        kept = [*self.recent, *(found for _, found in self.wanted.values() if found is not None)]
        best = min(kept, key=lambda item: abs(item[0] - t), default=None)
        return best if best is not None and abs(best[0] - t) <= self.period / 2 + TIME_TOLERANCE else None


@dataclass(frozen=True)
class Views:
    """One episode's picture: where it went, the moment it shows, and how the replay compared with the run."""

    path: Path
    policy: str
    index: int
    moment: str  # 'loss' or 'mislead'
    moment_s: float  # the time the strip ends at, s: the replay's loss, or the run's mislead
    matched: bool
    replayed: dict[str, Any]  # the replay's row
    stored: dict[str, Any]  # track.json's row


def views_path(folder: Path, policy: str, index: int) -> Path:
    return folder / VIEWS_FOLDER / f"{policy}_{index:04d}.png"


def draw_views(run: TrackRun, policy: str, index: int) -> Views:
    """Replay episode ``index`` of ``policy`` and write RUN/views/POLICY_NNNN.png: the follower's view
    ``BEFORE_SECONDS`` before the loss (or the mislead, for a misled episode) and at it, each frame labelled with
    its time and the lost reason, under a line saying whether the replay found what the run did."""
    stored = run.row(policy, index)
    moment = "mislead" if misled(stored) else "loss"
    wanted = [float(stored["mislead_time_s"]) - s for s in BEFORE_SECONDS] if moment == "mislead" else []
    keeper = FrameKeeper(run.period, max(BEFORE_SECONDS), wanted)
    replayed = replay_episode(run, policy, index, keeper).row
    matched = same_outcome(replayed, stored)
    # a loss ends the episode: the replay's own end; a mislead is shown where the run found it
    moment_s = keeper.end if moment == "loss" else float(stored["mislead_time_s"])
    shape = keeper.recent[-1][1].shape
    hit = f" with the {stored['collided_with']}" if stored.get("collided_with") not in (None, "", "target") else ""
    reason = f"lost: {stored['lost_reason']}{hit}" if stored.get("lost_reason") else "not lost"
    tiles = [_tile(keeper.frame_at(moment_s - s), shape, moment_s - s, _when(moment, s), reason)
             for s in BEFORE_SECONDS]
    header = f"{policy}, episode {index}: {outcome(stored)}; " + \
        ("the replay matches the run" if matched else f"THE REPLAY DIFFERS: {outcome(replayed)}")
    strip = np.hstack(tiles)
    picture = np.vstack([_band(strip.shape[1], HEADER_HEIGHT, [header], HEADER_SCALE,
                               MATCH_COLOR if matched else MISMATCH_COLOR), strip])
    path = views_path(run.folder, policy, index)
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(path) as tmp:
        if not cv2.imwrite(str(tmp), cv2.cvtColor(picture, cv2.COLOR_RGB2BGR)):
            raise OSError(f"could not write {path}")
    return Views(path, policy, index, moment, moment_s, matched, replayed, stored)


def views_size(frame_shape: Sequence[int]) -> tuple[int, int]:
    """(height, width) px of an episode's picture whose frames are ``frame_shape`` (the rendered view's)."""
    return HEADER_HEIGHT + frame_shape[0] + CAPTION_HEIGHT, len(BEFORE_SECONDS) * frame_shape[1]


def _when(moment: str, before: float) -> str:
    return f"at the {moment}" if before == 0 else f"{moment} -{before:g} s"


def _tile(found: tuple[float, np.ndarray] | None, shape: Sequence[int], t: float, when: str,
          reason: str) -> np.ndarray:
    """One frame of the strip with its caption under it (its time, and the lost reason); a grey frame where the
    replay has none (before the episode's start)."""
    if found is None:
        frame = np.full(tuple(shape), BLANK, np.uint8)
        shown = f"({when}) before the start" if t < -TIME_TOLERANCE else f"t {t:.1f} s ({when}): no frame"
    else:
        frame, shown = found[1], f"t {found[0]:.1f} s ({when})"
    return np.vstack([frame, _band(shape[1], CAPTION_HEIGHT, [shown, reason], CAPTION_SCALE, TEXT_COLOR)])


def _band(width: int, height: int, lines: Sequence[str], scale: float, color: tuple[int, int, int]) -> np.ndarray:
    """A black band ``width`` x ``height`` px with ``lines`` written on it, one under the other."""
    band = np.zeros((height, width, 3), np.uint8)
    step = height // max(len(lines), 1)
    for k, text in enumerate(lines):
        cv2.putText(band, text, (8, step * (k + 1) - 7), FONT, scale, color, 1, cv2.LINE_AA)
    return band
