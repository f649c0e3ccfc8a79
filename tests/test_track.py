"""The closed loop: oracle keeps the placement, still loses it, metrics, scripts, bad input."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import torch
from typer.testing import CliRunner

from deeptrack_cli.cli.main import app
from deeptrack_cli.configs.collect import CollectConfig, continuous_collect_config
from deeptrack_cli.configs.track import TrackConfig
from deeptrack_cli.envs.follow_spec import track_spec
from deeptrack_cli.envs.limits import top_speeds
from deeptrack_cli.envs.stop_and_go import PairSpec
from deeptrack_cli.envs.stop_and_go_episode import Episode, step_reward
from deeptrack_cli.policies.base import policy_context
from deeptrack_cli.track.modes import MODES
from deeptrack_cli.track.modes.base import Finished, episode_path
from deeptrack_cli.track.modes.stop_and_go import StopAndGo, episode_metrics
from deeptrack_cli.track.session import TrackResult, format_table, track
from deeptrack_cli.train.session import train_model
from tests.conftest import stop_and_go_spec_of
from tests.test_collect_cli import assert_one_line_error
from tests.test_train import tiny_train

runner = CliRunner()


def run(*args):
    return runner.invoke(app, [str(a) for a in args])


def tiny_track(data, out, **changes) -> TrackConfig:
    base = dict(data=str(data), out=str(out), episodes=2, steps=6, workers=1, policies=("oracle", "still"))
    return TrackConfig(**{**base, **changes})


def test_oracle_keeps_the_placement_on_straight_classes_and_still_loses_it(learnable_dataset, tmp_path):
    # The learnable dataset's classes are [0.2, 0] and [0.5, 0]: copying a straight command
    # keeps the relative pose, so a perfect classifier never loses the target.
    result = track(tiny_track(learnable_dataset, tmp_path / "t"))
    oracle, still = result.summary["oracle"], result.summary["still"]
    assert oracle["success"]["mean"] == 1.0 and oracle["step_accuracy"]["mean"] == 1.0
    assert oracle["distance_error_m"]["mean"] < 0.03 and oracle["bearing_error_deg"]["mean"] < 1.0
    assert still["success"]["mean"] == 0.0 and still["steps_tracked"]["mean"] < 6
    for name in ("track.json", "track.csv", "trajectories.png", "config.json"):
        assert (tmp_path / "t" / name).is_file(), name
    payload = json.loads((tmp_path / "t" / "track.json").read_text())
    assert len(payload["episodes"]["oracle"]) == 2


def test_copying_a_turn_rotates_the_placement_as_geometry_says(tiny_dataset, tmp_path):
    """Both robots drive the same arc A in their own frames: the placement X becomes A^-1 X A.

    This is why even a perfect classifier drifts on turns: the paper's control law (send the
    follower the target's velocity) keeps the relative pose only for straight commands.
    """
    script = tmp_path / "turn.txt"
    script.write_text("0.5, 0.2\n")
    result = track(tiny_track(tiny_dataset, tmp_path / "t", scenario="file", scenario_file=str(script),
                              policies=("oracle",), episodes=1, steps=1))
    episode = json.loads((tmp_path / "t" / "track.json").read_text())["episodes"]["oracle"][0]
    assert episode["steps_tracked"] == 1
    from deeptrack_cli.configs.collect import collect_config_from_dict
    from deeptrack_cli.data.dataset import open_pairs
    from deeptrack_cli.envs.stop_and_go import episode_plan
    from deeptrack_cli.sim import frames
    from deeptrack_cli.sim.pose import arc_endpoint

    with open_pairs(tiny_dataset) as handle:
        collect = collect_config_from_dict(json.loads(handle.attrs["config"]))
    plan = episode_plan(stop_and_go_spec_of(tiny_track(tiny_dataset, tmp_path / "x", episodes=1)), 0, 0)
    placement = plan.placement
    arc = frames.matrix(arc_endpoint(0.5, 0.2, collect.step_seconds))
    expected = frames.pose_of(np.linalg.inv(arc) @ frames.matrix(np.array([*placement, 0.0])) @ arc)
    rho = math.hypot(*expected[:2])
    assert episode["distance_error_m"] == pytest.approx(abs(rho - math.hypot(*placement)), abs=0.02)
    turned = math.degrees(abs(math.atan2(expected[1], expected[0]) - math.atan2(placement[1], placement[0])))
    assert turned > 5 and episode["bearing_error_deg"] == pytest.approx(turned, abs=1.0)
    assert result.summary["oracle"]["step_accuracy"]["mean"] == 1.0


def test_same_episodes_whatever_the_worker_count(tiny_dataset, tmp_path):
    a = track(tiny_track(tiny_dataset, tmp_path / "a", policies=("oracle", "visual-servo")))
    b = track(tiny_track(tiny_dataset, tmp_path / "b", policies=("oracle", "visual-servo"), workers=2))
    assert json.dumps(a.episodes, sort_keys=True) == json.dumps(b.episodes, sort_keys=True)  # NaN-safe


def test_a_resumed_run_equals_a_whole_one_and_another_run_is_refused(tiny_dataset, tmp_path):
    config = tiny_track(tiny_dataset, tmp_path / "t", policies=("oracle", "visual-servo"), episodes=3)
    whole = track(config)
    written = (tmp_path / "t" / "track.csv").read_bytes()
    episode_path(tmp_path / "t", "visual-servo", 1).unlink()  # as if the run had been stopped before them
    episode_path(tmp_path / "t", "oracle", 2).unlink()
    progress = []
    resumed = track(config, resume=True, on_progress=lambda done, total: progress.append((done, total)))
    assert progress == [(4, 6), (5, 6), (6, 6)]  # only the two missing episodes ran
    assert json.dumps(resumed.episodes, sort_keys=True) == json.dumps(whole.episodes, sort_keys=True)  # NaN-safe
    assert (tmp_path / "t" / "track.csv").read_bytes() == written
    result = run("track", "--data", tiny_dataset, "--policy", "oracle,visual-servo", "--episodes", "3", "--steps", "5",
                 "--workers", "1", "--out", tmp_path / "t", "--resume")
    assert_one_line_error(result, "different stop-and-go run")
    assert json.loads((tmp_path / "t" / "config.json").read_text())["track"]["steps"] == 6


def test_a_stored_episode_reads_back_as_it_ran(tmp_path):
    episode = Episode(placement=(2.0, 0.5), commands=[np.array([0.2, 0.0])] * 2, actions=[np.array([0.2, 0.1])] * 2,
                      predicted=[1, None], true_class=[1, 0], relative=[np.array([2.0, 0.5, 0.0])] * 2,
                      follower_path=[np.zeros(3)] * 3, target_path=[np.ones(3)] * 3, lost_reason="out of view",
                      lost_at=2)
    path = tmp_path / "0000.npz"
    StopAndGo.save(path, Finished(episode, {"lost_reason": "out of view"}, 1.5, 0.25))
    back = StopAndGo.load(path)
    assert (back.row, back.seconds, back.network_seconds) == ({"lost_reason": "out of view"}, 1.5, 0.25)
    assert back.episode.placement == (2.0, 0.5) and back.episode.predicted == [1, None]
    assert back.episode.true_class == [1, 0] and (back.episode.lost_reason, back.episode.lost_at) == ("out of view", 2)
    for name in ("commands", "actions", "relative", "follower_path", "target_path"):
        np.testing.assert_array_equal(getattr(back.episode, name), getattr(episode, name))
    still = Episode(placement=(1.0, 0.0), relative=[np.zeros(3)], commands=[np.zeros(2)], actions=[np.zeros(2)],
                    predicted=[None], true_class=[0])
    StopAndGo.save(path, Finished(still, {"lost_reason": ""}, 0.0, 0.0))
    again = StopAndGo.load(path).episode
    assert again.lost_at is None and again.lost_reason is None and again.follower_path == []


STOP_AND_GO_TABLE = "\n".join([
    "policy          success        steps     dist err m  bearing err deg         reward  step acc",
    "oracle             0.50    0.5±0.1      0.500±0.125       0.50±0.12       0.5±0.1  " + " " * 10,  # no accuracy
    "model              0.50    0.5±0.1      0.500±0.125       0.50±0.12       0.5±0.1       0.750", "",
    "time per step: oracle 500 ms (network 0.0 ms), model 250 ms (network 12.5 ms)"])
CONTINUOUS_TABLE = "\n".join([
    "policy          success     tracked s    dist err m   bearing deg         reward collide  unseen  track mislead"
    "    RTF",
    "expert             1.50     1.5±0.2     1.500±0.250     1.5±0.2        1.5±0.2      1.50     1.5   1.50    1.50"
    "    1.5", "",
    "starts: distance 1-3 m, bearing +-15 deg, relative heading +-30 deg; track: tracking rate; RTF per worker "
    "(simulated s per wall s)"])


def test_each_mode_prints_the_columns_and_notes_it_printed_before(tmp_path):
    """The tables as each mode's own session printed them (a NaN mean, as a non-classifier's step accuracy, blank)."""
    stop_and_go = MODES["stop-and-go"](TrackConfig(), CollectConfig())
    figures = {name: {"mean": 0.5, "std": 0.125} for name in stop_and_go.metrics}
    summary = {"oracle": {**figures, "step_accuracy": {"mean": math.nan, "std": 0.0}},
               "model": {**figures, "step_accuracy": {"mean": 0.75, "std": 0.0}}}
    timing = {"oracle": {"seconds_per_step": 0.5, "network_ms_per_step": 0.0},
              "model": {"seconds_per_step": 0.25, "network_ms_per_step": 12.5}}
    assert format_table(TrackResult(tmp_path, summary, {}, timing, stop_and_go)) == STOP_AND_GO_TABLE
    continuous = MODES["continuous"](TrackConfig(mode="continuous"), continuous_collect_config())
    summary = {"expert": {name: {"mean": 1.5, "std": 0.25} for name in continuous.metrics}}
    whole = format_table(TrackResult(tmp_path, summary, {}, {"wall_seconds": 12.0, "real_time_factor_all_cores": 3.5},
                                     continuous))
    assert whole == CONTINUOUS_TABLE + "\nwall 12 s, real-time factor on all cores 3.5"
    resumed = format_table(TrackResult(tmp_path, summary, {}, {"wall_seconds": 12.0}, continuous))
    assert resumed == CONTINUOUS_TABLE  # a resumed run's wall time is not all of its episodes'


def test_every_world_spec_gives_a_policy_its_context(tiny_dataset, tmp_path):
    """The one context a policy is made with, from either mode's spec and from the pair collection's."""
    stop_and_go = stop_and_go_spec_of(tiny_track(tiny_dataset, tmp_path / "t"))
    continuous = track_spec(TrackConfig(mode="continuous"), continuous_collect_config())
    for spec, mode in ((stop_and_go, "stop-and-go"), (continuous, "continuous")):
        context = policy_context(spec, "model.pt", standoff=1.5)
        assert (context.mode, context.model_path, context.standoff) == (mode, "model.pt", 1.5)
        assert (context.camera, context.step_seconds, context.camera_hz) == (spec.camera, spec.step_seconds,
                                                                            spec.camera_hz)
        np.testing.assert_array_equal(context.classes, spec.classes)
        assert (context.v_range, context.w_range, context.limits) == (spec.v_range, spec.w_range, spec.limits)
    collect = stop_and_go.collect
    assert policy_context(stop_and_go).limits == top_speeds(collect.sim.robot)  # the robot's top speeds
    assert policy_context(stop_and_go).distance_band == 0.5 and policy_context(continuous).camera_hz == 10
    pairs = policy_context(PairSpec(collect))  # the collection's copy policy: nothing is judged
    assert pairs.distance_band == math.inf and pairs.camera == collect.sim.camera and pairs.v_range == collect.v_range


def test_metrics_of_a_hand_made_trajectory():
    episode = Episode(placement=(2.0, 0.0))
    episode.relative = [np.array([2.0, 0.0, 0.0]), np.array([2.5, 0.0, 0.0]),
                        np.array([2.0 * math.cos(0.1), 2.0 * math.sin(0.1), 0.0])]
    episode.predicted, episode.true_class = [1, 2, 1], [1, 1, 1]
    row = episode_metrics(episode, steps=3, hfov_deg=60.0, is_classifier=True)
    assert row["success"] == 1.0 and row["steps_tracked"] == 3
    assert row["distance_error_m"] == pytest.approx(0.5 / 3)
    assert row["bearing_error_deg"] == pytest.approx(math.degrees(0.1) / 3)
    expected = 1.0 + (1 - 0.25) + (1 - 0.1 / (math.radians(60) / 2))
    assert row["reward"] == pytest.approx(expected)
    assert row["step_accuracy"] == pytest.approx(2 / 3)
    assert step_reward(np.array([9.0, 0.0, 0.0]), 2.0, 0.0, math.radians(60)) == -1.0
    episode.lost_at, episode.lost_reason = 3, "out of view"
    lost = episode_metrics(episode, steps=3, hfov_deg=60.0, is_classifier=False)
    assert lost["success"] == 0.0 and lost["steps_tracked"] == 2 and math.isnan(lost["step_accuracy"])
    assert lost["reward"] == pytest.approx(1.0 + 0.75 - 1.0)


def test_a_scripted_scenario_is_followed_step_by_step(tiny_dataset, tmp_path):
    script = tmp_path / "path.txt"
    script.write_text("# straight: slow, fast, slow\n0.2, 0.0\n0.5, 0.0\n0.2 0.0\n")
    config = tiny_track(tiny_dataset, tmp_path / "t", scenario="file", scenario_file=str(script),
                        policies=("oracle",), episodes=1, steps=10)
    result = track(config)
    assert result.summary["oracle"]["steps_tracked"]["mean"] == 3  # the file has three steps
    assert result.episodes["oracle"][0]["success"] == 1.0  # the episode is as long as the script
    collect = stop_and_go_spec_of(config).collect
    episode = StopAndGo.load(episode_path(tmp_path / "t", "oracle", 0)).episode
    np.testing.assert_allclose(episode.commands, [[0.2, 0.0], [0.5, 0.0], [0.2, 0.0]])
    path = np.asarray(episode.target_path)
    steps = np.hypot(*np.diff(path[:, :2], axis=0).T)
    np.testing.assert_allclose(steps, np.array([0.2, 0.5, 0.2]) * collect.step_seconds, atol=0.01)


def test_model_policy_runs_with_a_tiny_checkpoint(learnable_dataset, tmp_path):
    train_model(tiny_train(learnable_dataset, tmp_path / "run", epochs=1))
    model = tmp_path / "run" / "weights" / "last.pt"
    result = run("track", "--model", model, "--policy", "model,oracle,visual-servo", "--episodes", "1",
                 "--steps", "3", "--workers", "1", "--out", tmp_path / "t", "--video")
    assert result.exit_code == 0, result.output
    assert "model" in result.output and "visual-servo" in result.output and "network" in result.output
    assert (tmp_path / "t" / "video_model.mp4").stat().st_size > 0
    payload = json.loads((tmp_path / "t" / "track.json").read_text())
    assert payload["timing"]["model"]["network_ms_per_step"] > 0


@pytest.mark.parametrize(("lines", "words"), [
    ("0.3, 0.0\n0.9, 0.0\n", ["line 2", "outside"]),
    ("0.3, 0.0\n0.3\n", ["line 2", "expected 'v, w'"]),
    ("# nothing\n", ["no 'v, w' lines"]),
])
def test_bad_scenario_files(tiny_dataset, tmp_path, lines, words):
    script = tmp_path / "s.txt"
    script.write_text(lines)
    result = run("track", "--data", tiny_dataset, "--policy", "oracle", "--scenario", "file",
                 "--scenario-file", script, "--out", tmp_path / "t")
    assert_one_line_error(result, *words)
    assert not (tmp_path / "t").exists()


def test_bad_track_options(tiny_dataset, tmp_path):
    out = tmp_path / "t"
    assert_one_line_error(run("track", "--data", tiny_dataset, "--policy", "oracle,pid", "--out", out),
                          "unknown policy 'pid'", "oracle", "visual-servo")
    assert_one_line_error(run("track", "--data", tiny_dataset, "--steps", "0", "--policy", "oracle", "--out", out),
                          "--steps must be at least 1")
    assert_one_line_error(run("track", "--policy", "model", "--model", tmp_path / "none.pt", "--out", out),
                          "does not exist")
    foreign = tmp_path / "foreign.pt"
    torch.save({"weights": torch.zeros(2)}, foreign)
    assert_one_line_error(run("track", "--policy", "model", "--model", foreign, "--out", out),
                          "not a deeptrack checkpoint")
    assert_one_line_error(run("track", "--policy", "model", "--data", tiny_dataset, "--out", out), "needs --model")
    assert not out.exists()
