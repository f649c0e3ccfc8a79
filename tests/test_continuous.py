"""Continuous following: both robots move at once, the follower acts at camera rate."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from typer.testing import CliRunner

from deeptrack_cli.cli.main import app
from deeptrack_cli.configs.collect import with_image_size
from deeptrack_cli.configs.sim import SimConfig
from deeptrack_cli.configs.track import TrackConfig
from deeptrack_cli.configs.world import WorldSpec
from deeptrack_cli.envs.episode import LossRules, ServoEpisode, band_margin, loss
from deeptrack_cli.envs.motion import scripted_motion
from deeptrack_cli.envs.plans import EpisodeDraw, TargetSetting, servo_plan
from deeptrack_cli.envs.world import ServoWorld
from deeptrack_cli.envs.worlds import World, build_world
from deeptrack_cli.policies.history import Frame, FrameBuffer
from deeptrack_cli.sim.pose import arc_endpoint, relative
from deeptrack_cli.sim.scene import Scene
from deeptrack_cli.sim.world import relocate_pair
from deeptrack_cli.streams import BENCHMARK
from deeptrack_cli.track.modes.base import episode_path
from deeptrack_cli.track.modes.continuous import Continuous
from deeptrack_cli.track.session import track
from tests.test_collect_cli import assert_one_line_error

runner = CliRunner()
TINY = "64x48"


def run(*args):
    return runner.invoke(app, [str(a) for a in args])


def servo(out, **changes) -> TrackConfig:
    base = dict(mode="continuous", out=str(out), episodes=2, seconds=8.0, workers=1, image_size=TINY)
    return TrackConfig(**{**base, **changes})


def tiny_sim() -> SimConfig:
    import dataclasses

    return dataclasses.replace(with_image_size(SimConfig(), 64, 48), physics_hz=50)


def unicycle(motion, seconds: float, dt: float = 0.01) -> np.ndarray:
    """Where a robot driving ``motion`` with no inertia ends, from the origin."""
    x = y = yaw = 0.0
    for k in range(int(round(seconds / dt))):
        v, w = motion.at(k * dt)
        x, y, yaw = x + v * math.cos(yaw) * dt, y + v * math.sin(yaw) * dt, yaw + w * dt
    return np.array([x, y, yaw])


def empty_world(sim, follower, target) -> World:
    """The empty world with the pair at ``follower`` and ``target``."""
    follower, target = np.array(follower), np.array(target)
    return build_world(WorldSpec(), sim, 0, 0, BENCHMARK, relative(follower, target), (follower, target))


def test_both_robots_move_at_once_each_by_its_own_arc():
    sim = tiny_sim()
    with Scene(sim) as scene:
        world = ServoWorld(scene, empty_world(sim, [-2.0, 0.0, 0.0], [0.0, 1.0, 0.5]), 10, np.random.default_rng(0),
                           reach=0.3)
        world.start()
        follower0, target0 = scene.follower.pose(), scene.target.pose()
        for _ in range(20):  # 2 s
            world.tick(np.array([0.3, 0.2]), np.array([0.2, -0.3]))
        for start, robot, (v, w) in ((follower0, scene.follower, (0.3, 0.2)), (target0, scene.target, (0.2, -0.3))):
            ramp = max(abs(v - w * 0.115), abs(v + w * 0.115)) / sim.robot.max_wheel_accel
            expected = arc_endpoint(v, w, 2.0 - ramp / 2)  # the ramp from rest costs half its length
            moved = relative(start, robot.pose())
            assert np.linalg.norm(moved[:2] - expected[:2]) < 0.03, (moved, expected)
            assert abs(moved[2] - expected[2]) < 0.03


def test_relocating_a_moving_pair_keeps_its_motion_and_relative_pose():
    sim = tiny_sim()
    with Scene(sim) as scene:
        world = ServoWorld(scene, empty_world(sim, [0.0, 0.0, 0.0], [1.5, 0.0, 0.0]), 10, np.random.default_rng(0),
                           reach=0.3)
        world.start()
        for _ in range(10):
            world.tick(np.array([0.3, 0.0]), np.array([0.3, 0.0]))
        before = relative(scene.follower.pose(), scene.target.pose())
        relocate_pair(scene, np.random.default_rng(3), 2.0, moving=True)
        start = scene.follower.pose()
        for _ in range(10):
            world.tick(np.array([0.3, 0.0]), np.array([0.3, 0.0]))
        after = relative(scene.follower.pose(), scene.target.pose())
        assert np.allclose(before, after, atol=0.01)
        assert relative(start, scene.follower.pose())[0] == pytest.approx(0.3, abs=0.02)  # 1 s at full speed


def test_a_frame_buffer_gives_frames_k_periods_back():
    buffer = FrameBuffer(3)
    for k in range(5):
        buffer.push(Frame(k * 0.1, np.full((2, 2, 3), k, np.uint8)))
    assert buffer.back(0).time == pytest.approx(0.4) and buffer.back(2).time == pytest.approx(0.2)
    assert buffer.back(3) is None and buffer.oldest_within(10).time == pytest.approx(0.2)


def test_the_lost_rule_counts_consecutive_invisible_frames():
    rules = LossRules(standoff=2.0, distance_band=0.5, lost_seconds=2.0)
    episode = ServoEpisode(standoff=2.0)
    visible = [True] * 5 + [False] * 15 + [True] + [False] * 21
    lost_at, last_seen = None, 0.0
    for k, seen in enumerate(visible):
        episode.time.append(k * 0.1)
        episode.distance.append(2.0)
        if seen:
            last_seen = k * 0.1
        if loss(episode, rules, touching=False, last_seen=last_seen):
            lost_at = k
            break
    assert lost_at == 20 + 21  # 1.5 s unseen is forgiven; 21 frames (2.1 s) after the last sighting is not
    episode.distance[-1] = 3.2
    assert loss(episode, rules, touching=False, last_seen=episode.time[-1]) == "distance"
    assert loss(episode, rules, touching=True, last_seen=episode.time[-1]) == "collision"


def test_expert_keeps_a_turning_target_copy_drifts_and_still_loses_it(tmp_path):
    result = track(servo(tmp_path / "t", scenario="circle", seconds=12.0, policies=("expert", "copy", "still")))
    expert, copy, still = (result.summary[name] for name in ("expert", "copy", "still"))
    assert expert["success"]["mean"] == 1.0 and expert["time_tracked_s"]["mean"] == pytest.approx(12.0)
    assert expert["distance_error_m"]["mean"] < 0.15 and expert["bearing_error_deg"]["mean"] < 8
    assert still["success"]["mean"] == 0.0
    for k in range(2):  # copying the circle turns the placement: the bearing error grows
        episode = Continuous.load(episode_path(tmp_path / "t", "copy", k)).episode
        bearing = np.abs(np.degrees(episode.bearing))
        assert bearing[-1] > bearing[0] + 10, bearing
    assert copy["bearing_error_deg"]["mean"] > 2 * expert["bearing_error_deg"]["mean"]
    for k in range(2):  # the band's margin: kept with room to spare; below 0 exactly when lost by distance
        kept = Continuous.load(episode_path(tmp_path / "t", "expert", k)).row
        lost = Continuous.load(episode_path(tmp_path / "t", "still", k)).row
        assert kept["band_margin_m"] > 0.2 * kept["standoff_m"]
        assert (lost["band_margin_m"] < 0) == (lost["lost_reason"] == "distance"), lost
    for name in ("track.json", "track.csv", "trajectories.png", "errors.png", "config.json"):
        assert (tmp_path / "t" / name).is_file(), name
    assert "band_margin_m" in (tmp_path / "t" / "track.csv").read_text().splitlines()[0].split(",")


def test_the_band_margin_is_the_least_room_left_inside_the_distance_band():
    episode = ServoEpisode(standoff=2.0, distance=[2.0, 2.3, 1.6, 2.1])
    assert band_margin(episode, 0.5) == pytest.approx(1.0 - 0.4)  # nearest the band at 1.6 m
    episode.distance.append(3.2)  # the losing tick: 0.2 m beyond the band
    assert band_margin(episode, 0.5) == pytest.approx(-0.2)
    assert math.isnan(band_margin(ServoEpisode(standoff=2.0), 0.5))


def test_plans_are_the_same_for_a_seed_and_every_policy_and_differ_between_seeds():
    setting = TargetSetting((0.0, 0.5), (-0.3, 0.3), np.array([[0.2, 0.0], [0.5, 0.2]]))
    config = EpisodeDraw.of_track(servo("unused", scenario="uniform", seconds=20.0))
    a, b = (servo_plan(config, tiny_sim(), setting, 3) for _ in range(2))
    other = servo_plan(EpisodeDraw.of_track(servo("unused", scenario="uniform", seconds=20.0, seed=1)),
                       tiny_sim(), setting, 3)
    assert np.array_equal(a.follower_start, b.follower_start) and np.array_equal(a.motion.velocities,
                                                                                 b.motion.velocities)
    assert not np.array_equal(a.motion.velocities, other.motion.velocities)
    assert 1.0 <= a.standoff <= 3.0 and a.standoff == pytest.approx(math.hypot(*a.start_relative[:2]))
    v, w = a.motion.velocities.T
    assert np.all((v > 0) & (v <= 0.5) & (np.abs(w) <= 0.3))
    holds = np.diff(a.motion.starts)
    assert np.all((holds >= 1.0) & (holds <= 4.0))
    classes = servo_plan(EpisodeDraw.of_track(servo("unused", scenario="classes", seconds=20.0)), tiny_sim(),
                         setting, 3)
    assert {tuple(r) for r in classes.motion.velocities} <= {(0.2, 0.0), (0.5, 0.2)}


@pytest.mark.parametrize("name, loops", [("circle", 1), ("figure8", 2)])
def test_closed_scripted_paths_return_to_their_start(name, loops):
    motion = scripted_motion(name, 200.0, (0.0, 0.5), (-0.3, 0.3))
    period = loops * 2 * math.pi / 0.3
    half = unicycle(motion, period / (2 * loops))  # half of the first loop: across the circle
    end = unicycle(motion, period)
    assert np.linalg.norm(end[:2]) < 0.05 and np.linalg.norm(half[:2]) > 1.0
    assert np.all(motion.velocities[:, 0] == pytest.approx(0.3))


def test_zigzag_runs_along_its_start_heading_and_stop_go_stops():
    zigzag = unicycle(scripted_motion("zigzag", 60.0, (0.0, 0.5), (-0.3, 0.3)), 24.0)
    assert zigzag[0] > 6.0 and abs(zigzag[1]) < 0.5 and abs(zigzag[2]) < 0.01
    stop_go = scripted_motion("stop-go", 30.0, (0.0, 0.5), (-0.3, 0.3))
    assert np.any(np.all(stop_go.velocities == 0, axis=1)) and np.any(stop_go.velocities[:, 0] > 0)


def test_results_do_not_depend_on_workers_and_a_resumed_run_equals_a_whole_one(tmp_path):
    whole = track(servo(tmp_path / "one", policies=("expert", "visual-servo"), seconds=4.0))
    split = track(servo(tmp_path / "two", policies=("expert", "visual-servo"), seconds=4.0, workers=2))
    assert whole.episodes == split.episodes or _same_but_timing(whole.episodes, split.episodes)
    episode_path(tmp_path / "one", "visual-servo", 1).unlink()
    resumed = track(servo(tmp_path / "one", policies=("expert", "visual-servo"), seconds=4.0), resume=True)
    assert resumed.timing["episodes_run"] == 1
    assert _same_but_timing(whole.episodes, resumed.episodes)


def test_a_run_folder_of_the_flat_world_form_still_resumes(tmp_path):
    """A config.json written before the world was nested ("world": "empty" beside "obstacles", ...) is the same run."""
    config = servo(tmp_path / "old", policies=("still",), seconds=2.0)
    first = track(config)
    stored = json.loads((first.folder / "config.json").read_text())
    world = stored["track"].pop("world")
    stored["track"].update(world=world["world"], obstacles=world["obstacles"], distractors=world["distractors"],
                           distractor_look=world["distractor_look"])
    (first.folder / "config.json").write_text(json.dumps(stored))
    episode_path(first.folder, "still", 0).unlink()
    resumed = track(config, resume=True)
    assert resumed.timing["episodes_run"] == 1 and _same_but_timing(first.episodes, resumed.episodes)


def _same_but_timing(a: dict, b: dict) -> bool:
    strip = {name: [{k: v for k, v in row.items() if k != "real_time_factor"} for row in rows]
             for name, rows in a.items()}
    return strip == {name: [{k: v for k, v in row.items() if k != "real_time_factor"} for row in rows]
                     for name, rows in b.items()}


def test_a_timed_scenario_file_drives_the_target_and_video_is_written(tmp_path):
    script = tmp_path / "path.txt"
    script.write_text("t, v, w\n0, 0.3, 0.0\n2, 0.0, 0.0  # stop\n3.5, 0.2, 0.3\n")
    result = run("track", "--mode", "continuous", "--scenario", "file", "--scenario-file", script,
                 "--policy", "expert,visual-servo", "--episodes", 1, "--seconds", 5, "--image-size", TINY,
                 "--workers", 1, "--video", "--out", tmp_path / "t")
    assert result.exit_code == 0, result.output
    assert "expert" in result.output and "real-time factor" in result.output
    payload = json.loads((tmp_path / "t" / "track.json").read_text())
    assert payload["mode"] == "continuous" and payload["start_ranges"]["distance_m"] == [1.0, 3.0]
    episode = Continuous.load(episode_path(tmp_path / "t", "expert", 0)).episode
    commands = np.asarray(episode.target_command)
    times = np.asarray(episode.time)
    assert np.allclose(commands[times < 2], [0.3, 0.0]) and np.allclose(commands[(times >= 2) & (times < 3.5)], 0)
    for name in ("expert", "visual-servo"):
        assert (tmp_path / "t" / f"video_{name}.mp4").stat().st_size > 1000


@pytest.mark.parametrize("args, words", [
    (("--scenario", "spiral"), ("spiral", "figure8", "stop-go")),
    (("--policy", "expert,pilot"), ("pilot", "pose-feedback")),
    (("--camera-hz", "0"), ("--camera-hz",)),
    (("--camera-hz", "7"), ("--camera-hz 7", "one of")),
    (("--seconds", "0.5"), ("--seconds",)),
    (("--policy", "model"), ("--model",)),
    (("--scenario", "file"), ("--scenario-file",)),
    (("--start-distance", "3,1"), ("--start-distance",)),
    (("--image-size", "10x10"), ("too small",)),
])
def test_bad_continuous_options(tmp_path, args, words):
    result = run("track", "--mode", "continuous", "--image-size", TINY, *args, "--out", tmp_path / "t")
    assert_one_line_error(result, *words)
    assert not (tmp_path / "t").exists()


@pytest.mark.parametrize("lines, words", [
    ("0, 0.3\n", ("line 1", "'t, v, w'")),
    ("0, 0.3, 0\n2, 0.9, 0\n", ("line 2", "outside")),
    ("0, 0.3, 0\n2, 0.3, 0\n1, 0.3, 0\n", ("line 3", "increase")),
    ("1, 0.3, 0\n", ("line 1", "t = 0")),
    ("# nothing\n", ("no 't, v, w' lines",)),
])
def test_bad_timed_scenario_files(tmp_path, lines, words):
    script = tmp_path / "path.txt"
    script.write_text(lines)
    result = run("track", "--mode", "continuous", "--scenario", "file", "--scenario-file", script,
                 "--image-size", TINY, "--out", tmp_path / "t")
    assert_one_line_error(result, *words)
    assert not (tmp_path / "t").exists()


def test_resuming_with_other_options_is_refused(tmp_path):
    track(servo(tmp_path / "t", policies=("still",), seconds=2.0, episodes=1))
    result = run("track", "--mode", "continuous", "--policy", "still", "--seconds", 3, "--episodes", 1,
                 "--image-size", TINY, "--workers", 1, "--out", tmp_path / "t", "--resume")
    assert_one_line_error(result, "different continuous run")
    assert json.loads((tmp_path / "t" / "config.json").read_text())["track"]["seconds"] == 2.0


@pytest.mark.parametrize("d, b, phi, speed", [(2.0, 0.2, 0.4, 0.3), (1.2, -0.3, -0.6, 0.5), (3.0, 0.0, 0.0, 0.1)])
def test_the_follower_law_closes_distance_and_bearing_at_their_rates(d, b, phi, speed):
    from deeptrack_cli.control.law import K_BEARING, K_DISTANCE, TargetEstimate, follow

    standoff, dt = 1.5, 1e-5
    v, w = follow(TargetEstimate(d, b, phi, speed), standoff)
    target = np.array([d * math.cos(b), d * math.sin(b), phi])  # the follower at the origin, heading 0
    follower = np.array([v * dt, 0.0, w * dt])  # its unicycle step (second order in dt ignored)
    target = target + dt * np.array([speed * math.cos(phi), speed * math.sin(phi), 0.0])
    rel = relative(follower, target)
    assert (math.hypot(rel[0], rel[1]) - d) / dt == pytest.approx(-K_DISTANCE * (d - standoff), abs=1e-3)
    assert (math.atan2(rel[1], rel[0]) - b) / dt == pytest.approx(-K_BEARING * b, abs=1e-3)
    assert follow(TargetEstimate(d, b, phi, speed), standoff, feed_forward=False) == pytest.approx(
        (K_DISTANCE * (d - standoff), K_BEARING * b))
