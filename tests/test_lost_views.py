"""benchmarks/lost_views.py and track/replay.py: a lost or misled episode of a tiny continuous run played again,
checked against track.json, and drawn as the follower saw it before the moment."""

from __future__ import annotations

import importlib.util
import json
import os
import subprocess
import sys
from pathlib import Path

import cv2
import pytest
import torch

from deeptrack_cli.configs.collect import continuous_collect_config
from deeptrack_cli.configs.track import TrackConfig
from deeptrack_cli.configs.world import WorldSpec
from deeptrack_cli.track.replay import (
    BEFORE_SECONDS,
    open_track_run,
    replay_episode,
    views_path,
    views_size,
)
from deeptrack_cli.track.session import track

ROOT = Path(__file__).parents[1]
SCRIPT = ROOT / "benchmarks" / "lost_views.py"
FRAME = (360, 480)  # px: a 160x120 camera frame as render() enlarges it
_spec = importlib.util.spec_from_file_location("lost_views", SCRIPT)
lost_views = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(lost_views)


@pytest.fixture(autouse=True)
def _threads():
    """A replay runs torch on one thread and gives the count back: the tests after these run as they would."""
    before = torch.get_num_threads()
    yield
    assert torch.get_num_threads() == before


def tiny_run(out: Path, world: str, seconds: float) -> Path:
    """Two episodes of the visual servo at 160x120: in `single` its episode 1 loses the target at 3.1 s, in
    `ambiguous` (4 s) it follows a look-alike from 1.2 s and is not lost."""
    track(TrackConfig(mode="continuous", policies=("visual-servo",), episodes=2, seconds=seconds, image_size="160x120",
                      workers=1, world=WorldSpec(world), out=str(out)))
    return out


def rows(run: Path) -> list[dict]:
    return json.loads((run / "track.json").read_text())["episodes"]["visual-servo"]


def test_a_lost_episode_replays_as_the_run_lost_it_and_is_drawn(tmp_path, capsys):
    run = tiny_run(tmp_path / "run", "single", 5.0)
    kept, lost = rows(run)
    assert not kept["lost_reason"] and not kept["mislead"] and lost["lost_reason"]  # the setting still loses one
    assert lost_views.main([str(run)]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert len(lines) == 1 and "the replay matches the run" in lines[0]
    assert f"lost ({lost['lost_reason']}) at {lost['time_tracked_s']:.1f} s" in lines[0]
    picture = cv2.imread(str(views_path(run, "visual-servo", 1)))
    assert picture.shape[:2] == views_size(FRAME) == (views_size(FRAME)[0], len(BEFORE_SECONDS) * FRAME[1])
    assert not views_path(run, "visual-servo", 0).exists()  # kept and not misled: nothing to show
    # the replay itself, without frames drawn: the run's reason and loss time
    replayed = replay_episode(open_track_run(run), "visual-servo", 1, render=False).row
    assert (replayed["lost_reason"], replayed["time_tracked_s"]) == (lost["lost_reason"], lost["time_tracked_s"])


def test_a_misled_episode_is_shown_at_its_mislead_and_a_differing_replay_is_said(tmp_path, capsys):
    run = tiny_run(tmp_path / "run", "ambiguous", 4.0)
    misled = rows(run)[1]
    assert misled["mislead"] == 1.0 and not misled["lost_reason"]
    assert lost_views.main([str(run), "--episodes", "1"]) == 0
    line = capsys.readouterr().out.strip()
    assert f"shown at the mislead ({misled['mislead_time_s']:.1f} s)" in line and "matches" in line
    # an older folder's config.json, its world in the flat form, reads as `track --resume` reads it
    config = json.loads((run / "config.json").read_text())
    config["track"].update(config["track"].pop("world"))  # "world": "ambiguous", "obstacles": null, ... beside it
    (run / "config.json").write_text(json.dumps(config))
    # track.json says otherwise: the line says so, and the picture is still drawn
    payload = json.loads((run / "track.json").read_text())
    payload["episodes"]["visual-servo"][1]["mislead_time_s"] += 0.5
    (run / "track.json").write_text(json.dumps(payload))
    views_path(run, "visual-servo", 1).unlink()
    assert lost_views.main([str(run), "--policies", "visual-servo", "--max", "1"]) == 0
    line = capsys.readouterr().out.strip()
    # the replay itself found the same mislead, in the same world: only the stored row was changed
    assert f"THE REPLAY DIFFERS: kept to 4.0 s, misled at {misled['mislead_time_s']:.1f} s" in line
    assert views_path(run, "visual-servo", 1).is_file()
    assert cv2.imread(str(views_path(run, "visual-servo", 1))).shape[:2] == views_size(FRAME)


def write_folder(folder: Path, config: TrackConfig | None, track_json: bool = True) -> Path:
    """A run folder written by hand: config.json of ``config`` (None: a collect run's) and a track.json."""
    folder.mkdir()
    sections = {"collect": continuous_collect_config().to_dict()}
    if config is not None:
        sections["track"] = config.to_dict()
    (folder / "config.json").write_text(json.dumps(sections))
    if track_json:
        row = {"episode": 0, "lost_reason": "distance", "time_tracked_s": 2.0, "mislead": 0.0,
               "mislead_time_s": float("nan")}
        (folder / "track.json").write_text(json.dumps({"episodes": {"expert": [row]}}))
    return folder


@pytest.mark.parametrize(("case", "said"), [
    ("missing", "does not exist"), ("collect", "is not a `deeptrack track` run"),
    ("stop-and-go", "is a stop-and-go run"), ("unfinished", "track --resume"),
    ("policy", "policy still is not in run folder"), ("episode", "has no episode 7 of expert"),
])
def test_a_bad_run_folder_is_one_line_and_exit_code_2(tmp_path, capsys, case, said):
    continuous = TrackConfig(mode="continuous", policies=("expert",), episodes=1, seconds=2.0)
    folder = {"missing": lambda: tmp_path / "none",
              "collect": lambda: write_folder(tmp_path / "run", None),
              "stop-and-go": lambda: write_folder(tmp_path / "run", TrackConfig(policies=("still",), episodes=1)),
              "unfinished": lambda: write_folder(tmp_path / "run", continuous, track_json=False),
              }.get(case, lambda: write_folder(tmp_path / "run", continuous))()
    extra = {"policy": ["--policies", "still"], "episode": ["--episodes", "7"]}.get(case, [])
    assert lost_views.main([str(folder), *extra]) == 2
    captured = capsys.readouterr()
    assert not captured.out and captured.err.startswith("Error: ") and len(captured.err.splitlines()) == 1
    assert said in captured.err


def test_the_script_exits_2_from_the_command_line(tmp_path):
    result = subprocess.run([sys.executable, str(SCRIPT), str(tmp_path / "none")], capture_output=True, text=True,
                            cwd=ROOT, env={**os.environ, "PYTHONPATH": str(ROOT)}, timeout=120)
    assert result.returncode == 2 and not result.stdout
    assert result.stderr.splitlines() == [result.stderr.strip()] and "does not exist" in result.stderr
