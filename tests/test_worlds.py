"""Drawn worlds: seeded rooms, obstacles and distractors that never start overlapping, no teleports,
and the field's figures (tracking rate, mislead) computed right on constructed episodes."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

import deeptrack_cli  # noqa: F401
from deeptrack_cli.configs.sim import ArenaConfig, SimConfig
from deeptrack_cli.configs.track import TrackConfig
from deeptrack_cli.configs.world import WorldSpec, fold_world
from deeptrack_cli.envs.episode import WorldEpisode
from deeptrack_cli.envs.steering import Room, steer
from deeptrack_cli.envs.worlds import draw_world
from deeptrack_cli.errors import UserInputError
from deeptrack_cli.sim.obstacles import most_obstacles
from deeptrack_cli.streams import BENCHMARK, CONTINUOUS_COLLECTION
from deeptrack_cli.track.modes.field_metrics import field_metrics

TINY = dict(image_size="64x48", seconds=6.0)
REL = np.array([2.0, 0.2, 0.1])


def env_of(world: str, **options):
    return gym.make("deeptrack/Follow-v0", world=world, **{**TINY, **options})


def test_a_world_is_drawn_from_its_seed_and_episode():
    sim = SimConfig()
    a, b = (draw_world(WorldSpec("ambiguous"), sim, 3, 5, BENCHMARK, REL) for _ in range(2))
    assert a.layout.look == b.layout.look and a.layout.obstacles == b.layout.obstacles
    assert all(np.array_equal(x, y) for x, y in zip(a.layout.distractors, b.layout.distractors, strict=True))
    assert np.array_equal(a.follower_start, b.follower_start) and a.pilot_seeds == b.pilot_seeds
    other = draw_world(WorldSpec("ambiguous"), sim, 3, 6, BENCHMARK, REL)
    assert other.layout.look != a.layout.look and other.layout.obstacles != a.layout.obstacles
    collected = draw_world(WorldSpec("ambiguous"), sim, 3, 5, CONTINUOUS_COLLECTION, REL)  # a collection's stream
    assert collected.layout.look != a.layout.look


@pytest.mark.parametrize("episode", range(12))
def test_objects_never_start_overlapping_and_the_target_starts_in_view(episode):
    drawn = draw_world(WorldSpec("ambiguous", obstacles=8, distractors=3), SimConfig(), 0, episode, BENCHMARK, REL)
    obstacles = drawn.layout.obstacles
    for i, a in enumerate(obstacles):
        for b in obstacles[i + 1:]:
            assert math.hypot(a.x - b.x, a.y - b.y) - a.radius - b.radius >= 0.8  # a robot passes between
    robots = [drawn.follower_start, drawn.target_start, *drawn.layout.distractors]
    for k, pose in enumerate(robots):
        assert drawn.room.clearance(pose[0], pose[1]) >= 0.6
        for other in robots[k + 1:]:
            assert math.hypot(*(pose[:2] - other[:2])) >= 0.5


def test_the_same_seed_gives_the_same_frames_in_a_drawn_world():
    env = env_of("ambiguous")
    frames = []
    for _ in range(2):
        observation, _ = env.reset(seed=2)
        run = [observation["image"]]
        for _ in range(8):
            run.append(env.step(np.array([0.2, 0.0]))[0]["image"])
        frames.append(run)
    for left, right in zip(*frames, strict=True):
        np.testing.assert_array_equal(left, right)
    env.close()


def test_the_target_stays_in_the_room_and_out_of_obstacles_without_teleports():
    from deeptrack_cli.envs.rollout import rollout
    from deeptrack_cli.policies.base import Action, Policy, policy_context

    class Still(Policy):
        def act(self, observation, info):
            return Action(np.zeros(2))

    env = env_of("single", seconds=40.0, lost_seconds=40.0, distance_band=0.99, obstacles=10)
    world = env.unwrapped
    for episode in range(3):
        record = rollout(env, Still(policy_context(world.follow_spec, None)), seed=1, episode=episode)
        room = world.world.world.room
        path = np.asarray(record.target_path)
        assert world.world.relocations == 0
        assert all(room.clearance(x, y) > 0.15 for x, y, _ in path)  # the base (0.18 m) never inside a wall or box
        assert np.max(np.hypot(*np.diff(path[:, :2], axis=0).T)) < 0.1  # no jump: at most 0.7 m/s for 0.1 s
    env.close()


def test_steering_keeps_a_clear_command_and_turns_away_from_a_wall():
    room = Room(5.0, ((2.0, 0.0, 0.3),))
    assert steer(np.array([0.0, 0.0, math.pi / 2]), 0.4, 0.0, room, []) == (0.4, 0.0)
    v, w = steer(np.array([4.0, 0.0, 0.0]), 0.4, 0.0, room, [])  # facing the wall 1 m ahead
    assert w != 0.0
    v, w = steer(np.array([1.0, 0.0, 0.0]), 0.4, 0.0, room, [])  # an obstacle straight ahead
    assert w != 0.0


def episode_with(distance, bearing, visible, others=None, lost=None) -> WorldEpisode:
    n = len(distance)
    episode = WorldEpisode(standoff=2.0, time=[0.1 * k for k in range(n)], distance=list(distance),
                           bearing=list(bearing), visible=list(visible), lost_reason=lost)
    episode.distractors = [np.asarray(o, dtype=float).reshape(-1, 3) for o in (others or [[]] * n)]
    return episode


def test_tracking_rate_counts_ticks_in_view_and_in_the_band_over_the_planned_episode():
    episode = episode_with([2.0, 2.5, 3.5, 2.0], [0.0] * 4, [True, True, True, False])
    row = field_metrics(episode, 0.5, 60.0, 2.0, 0.1, planned_ticks=8)
    assert row["tracking_rate"] == pytest.approx(2 / 8)  # 3.5 m is out of the band, the last tick unseen


def test_mislead_is_a_distractor_followed_longer_than_the_lost_seconds():
    ahead = [[2.0, 0.0, 0.0]]  # a distractor exactly where the target should be
    aside = [[2.0, 1.8, 0.0]]  # ... and one well to the side
    n = 30
    target_far = episode_with([2.0] * 5 + [2.9] * (n - 5), [0.0] * 5 + [0.4] * (n - 5), [True] * n,
                              others=[aside] * 5 + [ahead] * (n - 5))
    row = field_metrics(target_far, 0.5, 60.0, 2.0, 0.1, planned_ticks=n)
    assert row["mislead"] == 1.0 and row["mislead_time_s"] == pytest.approx(0.5)
    brief = episode_with([2.0] * 5 + [2.9] * 10 + [2.0] * 15, [0.0] * 5 + [0.4] * 10 + [0.0] * 15, [True] * n,
                         others=[aside] * 5 + [ahead] * 10 + [aside] * 15)
    assert field_metrics(brief, 0.5, 60.0, 2.0, 0.1, planned_ticks=n)["mislead"] == 0.0  # 1 s, not over 2 s


def test_a_policy_that_aims_follows_the_robot_nearest_its_aim():
    ahead = [[2.0, 0.0, 0.0]]  # a distractor exactly where the fit rule expects the target
    n = 30
    # the target 2.9 m away at 0.4 rad: the fit rule takes the distractor ahead for the followed robot
    aside = episode_with([2.9] * n, [0.4] * n, [True] * n, others=[ahead] * n)
    assert field_metrics(aside, 0.5, 60.0, 2.0, 0.1, planned_ticks=n)["mislead"] == 1.0
    on_target = (2.9 * math.cos(0.4) + 0.2, 2.9 * math.sin(0.4) - 0.1)  # aiming at the target, a little off
    aside.aims = [on_target] * (n - 1) + [None]  # the last tick has no answer
    assert field_metrics(aside, 0.5, 60.0, 2.0, 0.1, planned_ticks=n)["mislead"] == 0.0
    aside.aims = [(2.1, 0.1)] * 5 + [(2.0, 0.0)] * (n - 6) + [None]  # aiming at the distractor all along
    row = field_metrics(aside, 0.5, 60.0, 2.0, 0.1, planned_ticks=n)
    assert row["mislead"] == 1.0 and row["mislead_time_s"] == pytest.approx(0.0)


def test_an_aim_far_from_every_robot_or_searching_follows_none():
    ahead = [[2.0, 0.0, 0.0]]
    n = 30
    episode = episode_with([2.9] * n, [0.4] * n, [True] * n, others=[ahead] * n)
    episode.aims = [(2.0, -1.5)] * 10 + [(math.nan, math.nan)] * (n - 10)  # 1.5 m from the distractor, then none
    assert field_metrics(episode, 0.5, 60.0, 2.0, 0.1, planned_ticks=n)["mislead"] == 0.0


def test_the_follow_world_records_the_expert_aiming_at_the_target():
    from deeptrack_cli.envs.rollout import rollout
    from deeptrack_cli.policies import make_policy
    from deeptrack_cli.policies.base import policy_context

    env = env_of("distracted", seconds=3.0)
    episode = rollout(env, make_policy("expert", policy_context(env.unwrapped.follow_spec, None)), seed=3, episode=0)
    env.close()
    assert len(episode.aims) == len(episode.time) and episode.aims[-1] is None
    aims = np.asarray(episode.aims[:-1])
    d, b = np.asarray(episode.distance[:-1]), np.asarray(episode.bearing[:-1])
    # where its track of the target is: the truth's sightings, filtered, within a centimetre
    assert np.allclose(aims, np.stack([d * np.cos(b), d * np.sin(b)], axis=1), atol=0.01)
    assert field_metrics(episode, 0.5, 60.0, 2.0, 0.1, planned_ticks=len(episode.time))["mislead"] == 0.0


@pytest.mark.parametrize(("options", "words"), [
    ({"world": "nowhere"}, ["--world 'nowhere'", "empty, single, distracted, ambiguous"]),
    ({"distractors": -1}, ["--distractors must be"]),
    ({"distractor_look": "x"}, ["--distractor-look 'x'", "same, other"]),
    ({"world": "single", "obstacles": 99}, ["--obstacles 99", f"largest that fits is {most_obstacles(ArenaConfig())}"]),
])
def test_bad_world_options_get_one_line(options, words):
    with pytest.raises(UserInputError) as error:
        from deeptrack_cli.envs.follow_spec import track_spec
        from deeptrack_cli.track.scene import scene_config

        config = TrackConfig(mode="continuous", world=fold_world(options)["world"])
        track_spec(config, scene_config(None, None, "continuous"))
    assert all(word in str(error.value) for word in words) and "\n" not in str(error.value)


def test_the_cli_refuses_a_bad_world_with_exit_2(tmp_path):
    from typer.testing import CliRunner

    from deeptrack_cli.cli.main import app

    result = CliRunner().invoke(app, ["track", "--mode", "continuous", "--world", "nowhere", "--out",
                                      str(tmp_path / "t")])
    assert result.exit_code == 2 and "--world 'nowhere'" in result.output
    assert not (tmp_path / "t").exists()


@pytest.mark.parametrize("name", ["follower", "visual-servo"])
def test_vision_policies_say_where_they_aim_or_that_they_follow_nothing(name, tiny_follower):
    from deeptrack_cli.envs.rollout import episode_steps
    from deeptrack_cli.policies import make_policy
    from deeptrack_cli.policies.base import policy_context

    env = env_of("ambiguous", seconds=2.0, model=str(tiny_follower))
    policy = make_policy(name, policy_context(env.unwrapped.follow_spec, str(tiny_follower)))
    aims = [action.aim for _, action in episode_steps(env, policy, seed=1000, episode=0) if action is not None]
    env.close()
    assert aims and all(aim is not None and len(aim) == 2 for aim in aims)
    for aim in aims:  # a place in front of the follower, or NaN while it follows nothing
        assert (math.isnan(aim[0]) and math.isnan(aim[1])) or (aim[0] > 0 and math.isfinite(aim[1]))
    if name == "visual-servo":  # the target starts in view, so the detector follows something
        assert any(math.isfinite(aim[0]) for aim in aims)


def test_sight_is_clear_finds_an_obstacle_between_eye_and_point_at_once_for_many():
    room = Room(5.0, ((1.0, 0.0, 0.3),))
    eyes = np.zeros((3, 2))
    points = np.array([[2.0, 0.0], [2.0, 1.0], [0.5, 0.0]])  # through the drum, beside it, short of it
    assert room.sight_is_clear(eyes, points).tolist() == [False, True, True]
    assert not room.sight_is_clear(eyes[1], points[1], margin=0.2)  # passes 0.15 m from the drum's edge
    assert Room(5.0).sight_is_clear(eyes, points).all()


def test_the_target_does_not_drive_at_its_follower():
    from deeptrack_cli.envs.steering import ROBOT_CLEARANCE, TARGET_YIELD_SHARE, arc, steer_target

    room = Room(5.0)
    target, follower = np.array([0.0, 0.0, math.pi]), np.array([-2.4, 0.0, 0.0])  # facing it, 2.4 m apart
    standoff = 2.5
    assert TARGET_YIELD_SHARE * standoff > ROBOT_CLEARANCE
    assert steer(target, 0.4, 0.0, room, [follower[:2]]) == (0.4, 0.0)  # the plain rule would drive at it
    v, w = steer_target(target, 0.4, 0.0, room, follower, [], standoff)
    assert v == 0.4 and w != 0.0
    closest = np.hypot(*(arc(target, v, w, 1.5) - follower[:2]).T).min()
    assert closest >= TARGET_YIELD_SHARE * standoff - 1e-9  # it comes no closer than the share
    away = np.array([0.0, 0.0, 0.0])  # driving away from the follower: the command stands
    assert steer_target(away, 0.4, 0.2, room, follower, [], standoff) == (0.4, 0.2)


def test_the_target_keeps_where_its_follower_can_see_it():
    from deeptrack_cli.envs.steering import arc, steer_target

    room = Room(5.0, ((0.3, -0.45, 0.22),))  # a drum on the follower's right, clear of the target's way
    follower, target = np.array([-1.0, 0.0, 0.0]), np.array([1.0, 0.0, -math.pi / 2])  # the target drives right
    hidden = arc(target, 0.4, 0.0, 1.5)
    assert not room.sight_is_clear(np.broadcast_to(follower[:2], hidden.shape), hidden).all()  # behind the drum
    v, w = steer_target(target, 0.4, 0.0, room, follower, [], 2.0)
    shown = arc(target, v, w, 1.5)
    assert v == 0.4 and w != 0.0
    assert room.sight_is_clear(np.broadcast_to(follower[:2], shown.shape), shown).all()
    # with no way in sight (the follower behind the drum already) it only keeps clear
    blind = np.array([0.3, -2.0, 0.0])
    assert steer_target(np.array([0.3, 1.5, 0.0]), 0.4, 0.0, room, blind, [], 2.0) == (0.4, 0.0)



def test_a_boxed_in_distractor_keeps_turning_one_way_until_it_can_drive():
    from deeptrack_cli.envs.distractors import DistractorPilot

    pilot = DistractorPilot(np.random.default_rng(0), Room(5.0))
    assert pilot._keep_turning(0.3, (0.0, 1.0)) == (0.0, 1.0)  # boxed in: the rule turns it left
    assert pilot._keep_turning(0.3, (0.0, -1.0)) == (0.0, 1.0)  # the rule's open side flips: it turns on
    assert pilot._keep_turning(0.3, (0.3, -0.2)) == (0.3, -0.2)  # an arc is clear: it drives
    assert pilot._keep_turning(0.3, (0.0, -1.0)) == (0.0, -1.0)  # boxed in again: a fresh start
    assert pilot._keep_turning(0.0, (0.0, 0.5)) == (0.0, 0.5)  # a turn it asked for is not a box


def test_many_turn_rates_are_checked_at_once_as_each_alone():
    from deeptrack_cli.envs.steering import TURN_CANDIDATES, arc, arc_is_clear, arcs, clear_turns
    room = Room(2.5, ((1.0, 0.4, 0.3), (-0.5, 1.2, 0.5)))
    others = [np.array([1.2, -0.6]), np.array([-0.4, -0.3])]
    pose = np.array([0.0, -1.5, 1.0])
    turns = np.array([0.0, *TURN_CANDIDATES])
    together = clear_turns(pose, 0.4, turns, room, others, 0.45, 1.5, [0.6, 0.9])
    alone = [arc_is_clear(pose, 0.4, float(w), room, others, 0.45, 1.5, [0.6, 0.9]) for w in turns]
    assert together.tolist() == alone and 0 < together.sum() < len(turns)  # some clear, some not
    assert all(np.array_equal(arcs(pose, 0.4, turns, 1.5)[k], arc(pose, 0.4, float(w), 1.5))
               for k, w in enumerate(turns))


def test_a_drawn_rooms_floor_is_cut_into_cells_covering_the_room_with_the_untiled_texture():
    from deeptrack_cli.sim.arena import _floor_cells
    vertices, indices, uvs = _floor_cells(5.0, 10, 6.0, 2.0)
    points = np.array(vertices)
    assert points[:, 0].min() == -5.0 and points[:, 0].max() == 5.0 and len(indices) == 10 * 10 * 6
    # the texture falls where it falls on the untiled floor (corner 6 m out at UV 0, 2 m a repeat)
    assert np.allclose(np.array(uvs), (points[:, :2] + 6.0) / 2.0)
    triangles = points[np.array(indices).reshape(-1, 3)][:, :, :2]
    a, b = triangles[:, 1] - triangles[:, 0], triangles[:, 2] - triangles[:, 0]
    area = 0.5 * np.abs(a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]).sum()
    assert area == pytest.approx(100.0)  # the cells cover the room once, with no gap


