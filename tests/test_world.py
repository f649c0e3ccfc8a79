"""The world layer: stop-and-go results unchanged, the non-blocking scene, room checks, relocation."""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
from pathlib import Path

import numpy as np
import pytest

from deeptrack_cli.configs.collect import CollectConfig, with_image_size
from deeptrack_cli.configs.sim import ArenaConfig, RobotConfig, SimConfig
from deeptrack_cli.configs.track import TrackConfig
from deeptrack_cli.data.collect import collect
from deeptrack_cli.data.layout import PAIR_LABEL_DATASETS
from deeptrack_cli.sim.pose import arc_endpoint, relative, wrap_angle
from deeptrack_cli.sim.scene import Scene
from deeptrack_cli.sim.world import NoRoomError, find_room, pair_has_room, relocate_pair
from deeptrack_cli.track.session import track
from tests.pins import file_hash, pins


@pytest.fixture(scope="module")
def small_collection(tmp_path_factory) -> Path:
    """12 pairs at each of 2 positions: long enough for the pair to be moved away from a wall."""
    out = tmp_path_factory.mktemp("fingerprint") / "small.h5"
    base = CollectConfig(positions=2, pairs=24, out=str(out), workers=1)
    collect(dataclasses.replace(base, sim=with_image_size(base.sim, 64, 48)))
    return out


def test_collection_equals_the_one_made_before_the_world_layer(small_collection):
    hashed = file_hash(small_collection, "positions", leave_out=PAIR_LABEL_DATASETS)  # the labels came after the pin
    assert hashed == pins("stop_and_go_fingerprints.json")["collect"]


@pytest.mark.parametrize("scenario", ["classes", "uniform"])
def test_closed_loop_equals_the_one_made_before_the_world_layer(small_collection, tmp_path, scenario):
    config = TrackConfig(policies=("oracle", "still", "visual-servo"), data=str(small_collection), episodes=3,
                         steps=8, workers=1, scenario=scenario, out=str(tmp_path / scenario))
    episodes = track(config).episodes
    digest = hashlib.sha256(json.dumps(episodes, sort_keys=True).encode()).hexdigest()
    assert digest == pins("stop_and_go_fingerprints.json")[f"track_{scenario}"]


def small_scene() -> Scene:
    return Scene(dataclasses.replace(SimConfig(), camera=dataclasses.replace(SimConfig().camera, width=64, height=48)))


def test_both_robots_move_at_once_each_by_its_own_command():
    with small_scene() as scene:
        scene.follower.place(np.array([0.0, 0.0, 0.0]))
        scene.target.place(np.array([1.5, 0.0, 0.0]))
        starts = [robot.pose() for robot in scene.robots]
        commands = [(0.3, 0.2), (0.4, -0.25)]
        for robot, (v, w) in zip(scene.robots, commands, strict=True):
            scene.command(robot, v, w)
        scene.advance(3.0)
        for robot in scene.robots:
            scene.command(robot, 0.0, 0.0)
        scene.advance(1.0)  # both ramp down and stand
        for start, robot, (v, w) in zip(starts, scene.robots, commands, strict=True):
            moved = relative(start, robot.pose())
            np.testing.assert_allclose(moved, arc_endpoint(v, w, 3.0), atol=0.03)
        assert scene.time == pytest.approx(4.0)


def test_a_command_change_ramps_at_the_acceleration_limit():
    with small_scene() as scene:
        robot = scene.follower
        scene.command(robot, 0.5, 0.0)
        dt = scene.dt
        speeds = []
        for _ in range(100):
            scene._run(1)
            speeds.append(robot.sent[0])
        assert speeds[-1] == pytest.approx(0.5)
        assert np.max(np.abs(np.diff([0.0, *speeds]))) <= robot.config.max_wheel_accel * dt + 1e-9
        scene.command(robot, 0.1, 0.0)  # slow down while moving: a ramp from 0.5, not from rest
        scene._run(1)
        assert 0.5 - robot.config.max_wheel_accel * dt - 1e-9 <= robot.sent[0] < 0.5


def test_the_blocking_drive_covers_v_t_and_stops():
    with small_scene() as scene:
        scene.follower.place(np.array([0.0, 0.0, 0.3]))
        start = scene.follower.pose()
        scene.drive(scene.follower, 0.4, 0.3, 2.0)
        np.testing.assert_allclose(relative(start, scene.follower.pose()), arc_endpoint(0.4, 0.3, 2.0), atol=0.02)
        assert scene.follower.at_rest()


def test_room_checks_count_footprint_and_travel():
    arena, robot = ArenaConfig(), RobotConfig()
    limit = arena.size / 2 - arena.margin
    at_edge = np.array([limit - robot.footprint_radius, 0.0, 0.0])
    centre = np.zeros(3)
    assert pair_has_room(arena, robot, at_edge, centre, 0.0, 0.0)
    assert not pair_has_room(arena, robot, at_edge, centre, 0.1, 0.0)  # the follower may still drive
    assert not pair_has_room(arena, robot, centre, at_edge + [0.01, 0, 0], 0.0, 0.0)


def test_a_pair_that_cannot_fit_is_an_error_naming_the_fix():
    rng = np.random.default_rng(0)
    with pytest.raises(NoRoomError, match="larger arena"):
        find_room(rng, ArenaConfig(), RobotConfig(), np.array([15.0, 0.0, 0.0]), 0.0, 0.0)


def test_relocation_moves_both_robots_rigidly_to_where_they_have_room():
    with small_scene() as scene:
        scene.follower.place(np.array([4.3, 4.3, 0.7]))
        scene.target.place(np.array([4.0, 4.9, 1.2]))
        before = relative(scene.follower.pose(), scene.target.pose())
        old_follower = scene.follower.pose()
        transform = relocate_pair(scene, np.random.default_rng(1), 2.0)
        after = relative(scene.follower.pose(), scene.target.pose())
        np.testing.assert_allclose(after, before, atol=1e-6)
        assert pair_has_room(scene.config.arena, scene.config.robot, scene.follower.pose(), scene.target.pose(),
                             2.0, 2.0)
        moved = transform @ np.array([old_follower[0], old_follower[1], 1.0])
        np.testing.assert_allclose(moved[:2], scene.follower.pose()[:2], atol=1e-6)
        turned = math.atan2(transform[1, 0], transform[0, 0])
        assert wrap_angle(scene.follower.pose()[2] - old_follower[2] - turned) == pytest.approx(0.0, abs=1e-6)


def test_the_closed_loops_paths_are_unrolled_across_a_relocation():
    """Driving straight at a wall: the pair is moved, and the stored paths go on straight as if it were not."""
    from deeptrack_cli.envs.rollout import rollout
    from deeptrack_cli.envs.stop_and_go import StopAndGoEnv, StopAndGoSpec
    from deeptrack_cli.policies import make_policy
    from deeptrack_cli.policies.base import policy_context
    from tests.conftest import tiny_config

    collect = tiny_config(Path("unused.h5"))
    spec = StopAndGoSpec(collect, seed=0, steps=3, scenario="classes", hold=(1, 1), distance_band=0.5)
    commands = np.array([[0.5, 0.0]] * 3)  # 2 m a step, straight on
    env = StopAndGoEnv(spec)
    try:
        episode = rollout(env, make_policy("oracle", policy_context(spec, None)),
                          options={"placement": (1.5, 0.0), "start": [1.0, 0.0, 0.0], "commands": commands})
        actual = env.scene.follower.pose()
    finally:
        env.close()
    path = np.asarray(episode.follower_path)
    assert episode.lost_reason is None and len(path) == 4
    np.testing.assert_allclose(np.diff(path[:, 0]), 0.5 * collect.step_seconds, atol=0.03)
    np.testing.assert_allclose(path[:, 1:], 0.0, atol=0.03)  # no jump sideways, no turn
    assert abs(actual[0] - path[-1, 0]) > 0.5  # the robots really were moved: 7 m ahead is past the wall
    target = np.asarray(episode.target_path)
    np.testing.assert_allclose(target[:, 0] - path[:, 0], 1.5, atol=0.05)
