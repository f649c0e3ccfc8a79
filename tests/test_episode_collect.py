"""Continuous datasets: layout, truth per frame, determinism across workers, resume, info."""

from __future__ import annotations

import dataclasses
import math
import os
import signal
import subprocess
import sys
import time

import h5py
import numpy as np
import pytest
from typer.testing import CliRunner

from deeptrack_cli.cli.main import app
from deeptrack_cli.configs.collect import CollectConfig, with_image_size
from deeptrack_cli.configs.episodes import EpisodeSettings
from deeptrack_cli.data.collect import collect
from deeptrack_cli.data.episodes.layout import FORMAT_NAME, FRAMES, TICK_DATASETS
from deeptrack_cli.data.episodes.reader import check_episodes, open_episodes, summarize_episodes
from deeptrack_cli.data.shards import parts_folder
from tests.test_collect_cli import assert_one_line_error

runner = CliRunner()
TINY = ("--image-size", "64x48")
DATASETS = (FRAMES, *TICK_DATASETS)


def episode_config(out, **settings) -> CollectConfig:
    base = CollectConfig(out=str(out), workers=1, mode="continuous",
                         continuous=EpisodeSettings(**{"episodes": 3, "seconds": 3.0, **settings}))
    return dataclasses.replace(base, sim=with_image_size(base.sim, 64, 48))


@pytest.fixture(scope="module")
def episodes_file(tiny_episodes):
    return tiny_episodes


def read_all(path) -> dict[str, dict[str, np.ndarray]]:
    with h5py.File(path, "r") as handle:
        return {name: {d: group[d][()] for d in DATASETS} for name, group in handle["episodes"].items()}


def assert_same_data(a, b) -> None:
    left, right = read_all(a), read_all(b)
    assert left.keys() == right.keys()
    for name in left:
        for d in DATASETS:
            np.testing.assert_array_equal(left[name][d], right[name][d], err_msg=f"{name}/{d}")


def test_layout_every_frame_with_its_truth(episodes_file):
    with h5py.File(episodes_file, "r") as handle:
        assert handle.attrs["format"] == FORMAT_NAME and int(handle.attrs["camera_hz"]) == 10
        assert list(handle["episodes"]) == ["0000", "0001", "0002"]
        episode = handle["episodes/0001"]
        n = episode[FRAMES].shape[0]
        assert episode[FRAMES].shape == (n, 48, 64, 3) and n == 31  # 3 s at 10 Hz, both ends
        np.testing.assert_allclose(episode["time"][()], np.arange(n) / 10, atol=1e-9)
        assert str(episode.attrs["scenario"]) == "classes"  # scenarios are taken in turn
        rel = episode["target_relative"][()]
        distance = np.hypot(rel[:, 0], rel[:, 1])
        assert distance[0] == pytest.approx(float(episode.attrs["standoff_m"]), abs=1e-3)
        assert 0.8 <= distance[0] <= 3.5 and np.all(np.abs(np.diff(distance)) < 0.1)
        poses = episode["follower_pose"][()], episode["target_pose"][()]
        # the stored relative pose is the target's pose seen from the follower's
        dx, dy = poses[1][:, 0] - poses[0][:, 0], poses[1][:, 1] - poses[0][:, 1]
        np.testing.assert_allclose(np.hypot(dx, dy), distance, atol=1e-4)


def test_recorded_episodes_never_repeat_tracked_ones(episodes_file):
    from deeptrack_cli.envs.follow_spec import recording_spec
    from deeptrack_cli.envs.plans import servo_plan
    from deeptrack_cli.streams import BENCHMARK

    spec = recording_spec(episode_config("unused"))
    recorded = spec.plan(0)
    tracked = servo_plan(dataclasses.replace(spec.draw_of(0), stream=BENCHMARK), spec.sim, spec.setting, 0)
    assert not np.allclose(recorded.start_relative, tracked.start_relative)


def test_same_data_whatever_the_worker_count(episodes_file, tmp_path):
    out = tmp_path / "two.h5"
    collect(dataclasses.replace(episode_config(out), workers=2))
    assert_same_data(episodes_file, out)


def test_sigkilled_continuous_collection_resumes_to_the_uninterrupted_result(episodes_file, tmp_path):
    out = tmp_path / "killed.h5"
    command = [sys.executable, "-m", "deeptrack_cli.cli.main", "collect", "--mode", "continuous", "--episodes", "3",
               "--seconds", "3", *TINY, "--workers", "1", "--out", str(out)]
    process = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    first_shard = parts_folder(out) / "episode_0000.h5"
    deadline = time.monotonic() + 120
    while not first_shard.exists() and process.poll() is None and time.monotonic() < deadline:
        time.sleep(0.02)
    os.kill(process.pid, signal.SIGKILL)
    process.wait()
    assert first_shard.exists() and not out.exists(), "the kill should land mid-collection"
    result = collect(episode_config(out))
    assert result.positions_resumed >= 1
    assert_same_data(episodes_file, out)
    assert not parts_folder(out).exists()


def dying_collection(command: list[str], module: str, name: str, target: str) -> subprocess.CompletedProcess:
    """``deeptrack`` run in a process that dies (exit 9) where it would call ``module.name`` on ``target``."""
    script = (
        f"import os, {module}\n"
        f"real = {module}.{name}\n"
        f"def dying(path, *args, **kwargs):\n"
        f"    if str(args[0] if {name!r} == 'replace' else path) == {target!r}:\n"
        f"        os._exit(9)\n"
        f"    return real(path, *args, **kwargs)\n"
        f"{module}.{name} = dying\n"
        "from deeptrack_cli.cli.main import app\n"
        f"app({command!r})\n"
    )
    return subprocess.run([sys.executable, "-c", script], capture_output=True, text=True)


def test_a_collection_killed_around_its_merge_resumes_to_a_clean_folder(episodes_file, tmp_path):
    out = tmp_path / "merged.h5"
    command = ["collect", "--mode", "continuous", "--episodes", "3", "--seconds", "3", *TINY, "--workers", "1",
               "--out", str(out)]
    # killed during the merge, before the merged file's rename: its temporary file and the shards stay
    killed = dying_collection(command, "os", "replace", str(out))
    assert killed.returncode == 9, killed.stderr
    assert not out.exists() and parts_folder(out).is_dir() and list(tmp_path.glob("merged.h5.*.tmp"))
    # run again, killed after its merge, before it removed the shards: the dead writer's file is gone
    killed = dying_collection(command, "shutil", "rmtree", str(parts_folder(out)))
    assert killed.returncode == 9, killed.stderr
    assert out.is_file() and parts_folder(out).is_dir() and not list(tmp_path.glob("*.tmp"))
    collect(episode_config(out))
    assert_same_data(episodes_file, out)
    assert sorted(p.name for p in tmp_path.iterdir()) == [out.name]


def test_the_perturbed_driver_leaves_the_standoff_and_the_centre(tmp_path):
    out = tmp_path / "wide.h5"
    collect(episode_config(out, episodes=2, seconds=12.0, excursion_rate=0.5, scenarios=("uniform",)))
    with open_episodes(out) as handle:
        summary = summarize_episodes(handle)
        assert check_episodes(handle) == []
    low, _, high = summary.ranges["bearing_deg"]
    assert high - low > 10  # excursions swing the target across the view
    assert summary.visible_fraction > 0.5 and not math.isnan(summary.ranges["distance_m"][1])


def test_info_understands_a_continuous_dataset(episodes_file, tmp_path):
    result = runner.invoke(app, ["info", str(episodes_file), "--check", "--gallery", str(tmp_path / "g" / "g.png")])
    assert result.exit_code == 0, result.output
    assert "continuous episodes" in result.output and "check: ok" in result.output
    assert (tmp_path / "g" / "g.png").stat().st_size > 1000


def test_a_damaged_continuous_dataset_fails_the_check(episodes_file, tmp_path):
    damaged = tmp_path / "damaged.h5"
    damaged.write_bytes(episodes_file.read_bytes())
    with h5py.File(damaged, "r+") as handle:
        del handle["episodes/0002"]
        handle["episodes/0001/time"][3] = 9.0
    result = runner.invoke(app, ["info", str(damaged), "--check"])
    assert result.exit_code == 1
    assert "2 episodes, the config asks for 3" in result.output and "timestamps" in result.output


@pytest.mark.parametrize("args, words", [
    (("--scenarios", "uniform,spiral"), ("spiral",)),
    (("--camera-hz", "7"), ("--camera-hz 7",)),
    (("--episodes", "0"), ("--episodes",)),
    (("--mode", "video"), ("--mode", "continuous")),
])
def test_bad_continuous_collection_options(tmp_path, args, words):
    result = runner.invoke(app, ["collect", "--mode", "continuous", *TINY, "--out", str(tmp_path / "f.h5"), *args])
    assert_one_line_error(result, *words)
    assert not (tmp_path / "f.h5").exists()
