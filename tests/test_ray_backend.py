"""The Ray backend on a local Ray instance of 2 CPUs: the same bytes and figures as local processes.

A collection on Ray equals the local one in every dataset and attribute but the run-only
config fields and the provenance; closed-loop episodes equal the local ones but for wall-clock
figures; a worker killed in the middle of a job is retried and the file equals an uninterrupted
run's, and so does the file a killed driver's collection resumes to. Bad backend input is one
line and exit code 2, nothing written.

The instance has a fresh home and Ray temp folder, and every test another fresh home, so a
command a test starts finds no token (``~/.ray/auth_token``) the instance's ``ray.init`` made.
"""

from __future__ import annotations

import json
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
from deeptrack_cli.configs.collect import content_fields
from deeptrack_cli.data import collect as collect_module
from deeptrack_cli.data.collect import collect, write_shard
from deeptrack_cli.data.shards import parts_folder
from deeptrack_cli.track.session import track
from deeptrack_cli.workers import report
from tests.conftest import TINY_H, TINY_W, tiny_config
from tests.ray_env import fresh_ray_env
from tests.test_collect_cli import assert_one_line_error
from tests.test_continuous import _same_but_timing, servo
from tests.test_track import tiny_track
from tests.test_train import FAST

runner = CliRunner()
TINY = ["--image-size", f"{TINY_W}x{TINY_H}", "--workers", "1"]


@pytest.fixture(scope="module")
def ray_instance(tmp_path_factory):
    """One local Ray instance of 2 CPUs for this module's tests, in a fresh home, shut down after them."""
    ray = pytest.importorskip("ray")
    with pytest.MonkeyPatch.context() as monkeypatch, \
            fresh_ray_env(monkeypatch, tmp_path_factory.mktemp("ray-home")) as temp:
        ray.init(address="local", num_cpus=2, include_dashboard=False, log_to_driver=False, _temp_dir=str(temp))
        try:
            yield ray
        finally:
            ray.shutdown()


@pytest.fixture(autouse=True)
def fresh_home(tmp_path_factory, monkeypatch):
    """A fresh home for every test (not under tmp_path, which some tests check is left empty)."""
    with fresh_ray_env(monkeypatch, tmp_path_factory.mktemp("home")):
        yield


def file_contents(path) -> dict:
    """Every dataset's bytes and every attribute of a dataset file, without what may differ:
    the provenance (creation time, host) and the config's run-only fields (out, workers, backend)."""
    contents = {}
    with h5py.File(path, "r") as handle:
        for key, value in handle.attrs.items():
            if key == "config":
                value = json.dumps(content_fields(json.loads(value)), sort_keys=True)
            if key != "provenance":
                contents[f"@{key}"] = np.asarray(value).tobytes()

        def visit(name, item) -> None:
            for key, value in item.attrs.items():
                contents[f"{name}@{key}"] = np.asarray(value).tobytes()
            if isinstance(item, h5py.Dataset):
                contents[name] = np.ascontiguousarray(item[()]).tobytes()

        handle.visititems(visit)
    return contents


def test_a_collection_on_ray_equals_the_local_one(ray_instance, tiny_dataset, tmp_path):
    out = tmp_path / "ray.h5"
    collect(tiny_config(out, workers=2, backend="ray"))
    assert file_contents(out) == file_contents(tiny_dataset)
    assert json.loads(h5py.File(out, "r").attrs["config"])["backend"] == "ray"


def _killed_once(config, position, world, parts):
    """The collection's job, but its worker kills itself after the second pair of position 1, once."""
    marker = parts.parent / f"killed_{position}"

    def on_pair(index: int) -> None:
        report(index)
        if position == 1 and not marker.exists() and any(parts.glob(f"position_{position:02d}.h5.*.tmp")):
            marker.touch()
            os.kill(os.getpid(), signal.SIGKILL)

    write_shard(config, position, parts, on_pair=on_pair, world=world)
    return position


def test_a_worker_killed_mid_job_is_retried_and_the_file_equals_an_uninterrupted_run(
        ray_instance, tiny_dataset, tmp_path, monkeypatch):
    ray_instance.cloudpickle.register_pickle_by_value(sys.modules[__name__])  # workers need not import tests
    monkeypatch.setattr(collect_module, "_worker", _killed_once)
    out = tmp_path / "killed.h5"
    collect(tiny_config(out, workers=2, backend="ray"))
    assert (tmp_path / "killed_1").exists()  # the worker did die mid-position
    assert file_contents(out) == file_contents(tiny_dataset)


def test_a_driver_killed_mid_collection_resumes_on_ray_to_the_uninterrupted_file(ray_instance, tiny_dataset,
                                                                                tmp_path):
    out = tmp_path / "killed.h5"
    command = [sys.executable, "-m", "deeptrack_cli", "collect", "--positions", "3", "--pairs", "9",
               "--image-size", f"{TINY_W}x{TINY_H}", "--workers", "2", "--backend", "ray", "--out", str(out)]
    process = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 180
    while not list(parts_folder(out).glob("position_*.h5")) and process.poll() is None \
            and time.monotonic() < deadline:
        time.sleep(0.02)
    os.kill(process.pid, signal.SIGKILL)  # the driver; its Ray instance goes down with it
    process.wait()
    assert list(parts_folder(out).glob("position_*.h5")) and not out.exists(), "the kill should land mid-collection"
    result = collect(tiny_config(out, workers=2, backend="ray"))
    assert result.positions_resumed >= 1
    assert file_contents(out) == file_contents(tiny_dataset)
    assert not parts_folder(out).exists()


def test_continuous_episodes_on_ray_equal_the_local_ones(ray_instance, tmp_path):
    local = track(servo(tmp_path / "local", policies=("expert", "copy"), seconds=4.0))
    on_ray = track(servo(tmp_path / "ray", policies=("expert", "copy"), seconds=4.0, workers=2, backend="ray"))
    assert _same_but_timing(local.episodes, on_ray.episodes)
    assert local.summary.keys() == on_ray.summary.keys()


def test_stop_and_go_episodes_on_ray_equal_the_local_ones(ray_instance, tiny_dataset, tmp_path):
    local = track(tiny_track(tiny_dataset, tmp_path / "local", policies=("oracle", "visual-servo")))
    on_ray = track(tiny_track(tiny_dataset, tmp_path / "ray", policies=("oracle", "visual-servo"), workers=2,
                              backend="ray"))
    assert json.dumps(local.episodes, sort_keys=True) == json.dumps(on_ray.episodes, sort_keys=True)


def run(*args):
    return runner.invoke(app, [str(a) for a in args])


def test_cv_folds_on_ray_equal_the_local_ones(ray_instance, learnable_dataset, tmp_path):
    args = ["cv", "--data", learnable_dataset, "--folds", "2", "--epochs", "2", *FAST, "--jobs", "2"]
    for backend in ("local", "ray"):
        result = run(*args, "--backend", backend, "--out", tmp_path / backend)
        assert result.exit_code == 0, result.output
    local, on_ray = (json.loads((tmp_path / name / "cv.json").read_text()) for name in ("local", "ray"))
    assert on_ray["accuracy_per_fold"] == local["accuracy_per_fold"] and on_ray["overall"] == local["overall"]
    for k in (1, 2):
        assert (json.loads((tmp_path / "ray" / f"fold_{k}" / "fold_result.json").read_text())
                == json.loads((tmp_path / "local" / f"fold_{k}" / "fold_result.json").read_text()))


def test_an_unknown_backend_is_one_line_and_nothing_written(tmp_path):
    out = tmp_path / "x.h5"
    result = run("collect", "--positions", "1", "--pairs", "1", *TINY, "--backend", "spark", "--out", out)
    assert_one_line_error(result, "--backend 'spark'", "local, ray")
    assert not list(tmp_path.iterdir())


def test_ray_asked_for_without_ray_installed_names_the_extra(tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "ray", None)  # import ray now fails as where it is not installed
    result = run("track", "--mode", "continuous", "--episodes", "1", "--seconds", "2", "--image-size", "64x48",
                 "--backend", "ray", "--out", tmp_path / "t")
    assert_one_line_error(result, "needs Ray", ".[ray]")
    assert not list(tmp_path.iterdir())


def test_an_unreachable_ray_address_is_one_line_and_nothing_written(tmp_path):
    pytest.importorskip("ray")
    out = tmp_path / "x.h5"
    result = run("collect", "--positions", "1", "--pairs", "1", *TINY, "--backend", "ray",
                 "--ray-address", "127.0.0.1:9", "--out", out)
    assert_one_line_error(result, "cannot reach the Ray cluster at 127.0.0.1:9", "ray start --head")
    assert not list(tmp_path.iterdir())


def test_a_ray_address_without_the_ray_backend_is_refused(tmp_path):
    result = run("collect", "--positions", "1", "--pairs", "1", *TINY, "--ray-address", "auto",
                 "--out", tmp_path / "x.h5")
    assert_one_line_error(result, "--ray-address", "--backend ray")
    assert not list(tmp_path.iterdir())
