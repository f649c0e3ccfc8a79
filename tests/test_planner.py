"""The planner: its lattice and rollouts, its costs, its flat points and their culled tests, and closed loops on a
constructed floor."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from deeptrack_cli.domain.motion import drive_arc
from deeptrack_cli.envs.steering import Room
from deeptrack_cli.planning.config import PlannerConfig
from deeptrack_cli.planning.costs import _wrapped
from deeptrack_cli.planning.discs import Rows, clearances, hidden
from deeptrack_cli.planning.geodesic import UNREACHABLE, GeodesicField, ViewField
from deeptrack_cli.planning.planner import Planner, Wheels, lattice, ramped, turn_path
from deeptrack_cli.planning.scene import Drive, PlanScene

DRIVE = Drive(v_min=-0.2, v_max=0.7, w_max=1.0, wheel_accel=1.0, half_track=0.115)
HALF_FOV = math.radians(30)


def scene(pose, target_path, room=None, others=None, velocity=(0.0, 0.0), standoff=1.5, law=None) -> PlanScene:
    others = np.zeros((0, len(target_path), 2)) if others is None else others
    return PlanScene(np.asarray(pose, dtype=np.float64), np.asarray(velocity, dtype=np.float64), standoff, 0.75,
                     HALF_FOV, target_path, others, room, law)


def test_lattice_spans_the_limits_and_holds_stop_and_back_off():
    sequences = lattice(PlannerConfig(), DRIVE)
    first = np.unique(sequences[:, 0], axis=0)
    assert first[:, 0].min() == pytest.approx(-0.2) and first[:, 0].max() == pytest.approx(0.7)
    assert np.abs(first[:, 1]).max() == pytest.approx(1.0)
    assert any(np.allclose(c, [0.0, 0.0]) for c in first)
    assert len(sequences) == len(first) * len(np.unique(sequences[:, 1], axis=0))


def test_rollout_ramps_within_the_wheel_limit_and_drives_the_arc():
    planner = Planner(DRIVE)
    times = 0.1 * np.arange(1, 11)
    poses, velocities = planner.rollout(np.zeros((1, 3)), np.zeros((1, 2)), np.array([[0.5, 0.0], [0.0, 1.0]]),
                                        times, np.full(10, 0.1))
    dv = np.diff(np.concatenate([np.zeros((2, 1, 2)), velocities], axis=1), axis=1)
    assert np.abs(dv[..., 0]).max() <= DRIVE.wheel_accel * 0.1 + 1e-9  # 1 m/s^2 over 0.1 s steps
    assert velocities[0, -1, 0] == pytest.approx(0.5)  # reached within 0.5 s
    # straight: 0.5 s ramping (0.125 m) then 0.5 s at 0.5 m/s (0.25 m)
    assert poses[0, -1, 0] == pytest.approx(0.375, abs=1e-6) and poses[0, -1, 1] == pytest.approx(0.0)
    assert np.allclose(poses[1, :, :2], 0.0)  # a turn on the spot goes nowhere
    assert poses[1, -1, 2] > 0.8


def test_turn_path_is_a_straight_line_at_its_speed_and_a_circle_when_turning():
    times = np.array([1.0, 2.0])
    assert np.allclose(turn_path(np.zeros(2), 0.0, 0.5, 0.0, times), [[0.5, 0.0], [1.0, 0.0]])
    half, full = turn_path(np.zeros(2), 0.0, 0.5, 0.5, np.array([2 * math.pi, 4 * math.pi]))  # radius 1 m
    assert np.allclose(half, [0.0, 2.0], atol=1e-3) and np.allclose(full, 0.0, atol=1e-3)


def test_open_floor_drives_towards_a_target_beyond_the_standoff_and_keeps_it_centred():
    planner = Planner(DRIVE)
    target = turn_path(np.array([3.0, 1.0]), 0.0, 0.3, 0.0, planner.times)  # 18 deg to the left
    plan = planner.plan(scene([0.0, 0.0, 0.0], target))
    assert plan.command[0] > 0.2 and plan.command[1] > 0  # forward, turning left towards it
    assert not plan.collides


def test_a_robot_standing_in_the_line_of_sight_sends_the_follower_to_one_side_of_it():
    """The target drives away from 2.4 m ahead, a look-alike stands 1.6 m ahead on the line to it: with the cost of
    a robot hiding the target the follower steers off that line; without it, it drives straight on."""
    planner = Planner(DRIVE)
    target = turn_path(np.array([2.4, 0.0]), 0.0, 0.3, 0.0, planner.times)
    others = np.tile([1.6, 0.05], (1, len(target), 1))
    plans = {weight: Planner(DRIVE, PlannerConfig(robot_hidden_weight=weight)).plan(
        scene([0.0, 0.0, 0.0], target, others=others, standoff=2.0, velocity=(0.3, 0.0))) for weight in (0.0, 6.0)}
    assert plans[0.0].command[1] == 0.0 and abs(plans[0.0].path[-1, 1]) < 0.05
    assert abs(plans[6.0].command[1]) > 0.2 and abs(plans[6.0].path[-1, 1]) > 0.3
    assert not plans[6.0].collides


def test_never_drives_a_sequence_into_a_wall():
    """Driving fast at a wall 0.6 m ahead with the target beside it: every tick's plan keeps clear."""
    room = Room(2.0)
    planner = Planner(DRIVE)
    pose, velocity = np.array([1.0, -1.2, math.pi / 2]), np.array([0.6, 0.0])
    for _ in range(40):
        target = np.broadcast_to([1.6, 1.7], (len(planner.times), 2))
        plan = planner.plan(scene(pose, target, room, velocity=velocity, standoff=1.0))
        assert not plan.collides
        assert room.clearances(plan.path[:, :2]).min() >= DRIVE_RADIUS
        velocity = plan.command
        pose = drive_arc(pose, *velocity, 0.1)
        assert room.clearance(*pose[:2]) >= DRIVE_RADIUS


DRIVE_RADIUS = PlannerConfig().robot_radius


def test_geodesic_field_goes_round_an_obstacle():
    room = Room(5.0, ((0.0, 0.0, 1.0),))
    field = GeodesicField(room, *room.bounds(), 0.2, 0.23)
    field.aim_at(np.array([2.0, 0.0]))
    straight, behind = field.distance(np.array([[3.0, 0.0], [-2.0, 0.0]]))
    assert straight == pytest.approx(1.0, abs=0.2)
    assert behind > 4.5  # round the disc, not through it (4 m straight)


def test_view_field_leads_from_behind_an_obstacle_to_a_place_that_sees_the_goal():
    room = Room(5.0, ((0.0, 0.0, 1.0),))
    field = GeodesicField(room, *room.bounds(), 0.2, 0.23)
    view = ViewField(field)
    view.aim_at(np.array([2.0, 0.0]), 1.0, 2.0)
    sees, too_far, behind = view.distance(np.array([[2.0, 1.5], [2.0, 3.5], [-1.3, 0.0]]))
    assert sees == 0.0  # 1.5 m from the goal, nothing between
    assert too_far == pytest.approx(1.5, abs=0.3)  # in sight but 3.5 m off: 1.5 m to the ring's edge
    # behind the disc the goal is hidden: the way is round the disc to where the ring comes into sight
    assert 1.0 < behind < UNREACHABLE
    assert behind < field.distance(np.array([-1.3, 0.0]))  # nearer than the goal itself
    view.aim_at(np.array([2.0, 0.0]), 0.3, 0.5)  # a narrower ring: measured again, its cells at 0
    assert view.distance(np.array([2.3, 0.1])) == 0.0 and view.distance(np.array([2.0, 1.5])) > 0.9


def test_robots_taken_out_of_the_floor_send_the_distance_round_them():
    room = Room(5.0, ())
    field = GeodesicField(room, *room.bounds(), 0.2, 0.23)
    field.aim_at(np.array([2.0, 0.0]))
    open_floor = field.distance(np.array([-2.0, 0.0]))
    wall_of_robots = np.array([[0.0, y] for y in np.arange(-4.8, 4.81, 0.3) if abs(y) > 0.5])
    field.aim_at(np.array([2.0, 0.0]), blocked=field.cells_near(wall_of_robots, 0.41))
    through_gap = field.distance(np.array([-2.0, 0.0]))
    assert through_gap == pytest.approx(open_floor, abs=0.3)  # the gap at y = 0 is open
    gapless = np.array([[0.0, y] for y in np.arange(-4.8, 4.81, 0.3)])
    field.aim_at(np.array([2.0, 0.0]), blocked=field.cells_near(gapless, 0.41))
    assert field.distance(np.array([-2.0, 0.0])) == UNREACHABLE  # robots across the room: no way through
    field.aim_at(np.array([2.0, 0.0]))  # the robots gone: the straight way again
    assert field.distance(np.array([-2.0, 0.0])) == open_floor
    assert len(field.cells_near(np.zeros((0, 2)), 0.41)) == 0


def test_geodesic_distances_within_a_reach_are_the_whole_pass_s():
    room = Room(5.0, ((0.0, 0.0, 1.0), (2.5, -2.0, 0.6)))
    whole, near = (GeodesicField(room, *room.bounds(), 0.2, 0.23) for _ in range(2))
    for goal in ([2.0, 0.0], [-3.1, 2.2], [0.0, -3.5]):
        whole.aim_at(np.array(goal))
        near.aim_at(np.array(goal), 3.0)
        inside = whole.distances <= 3.0
        assert np.array_equal(near.distances[inside], whole.distances[inside])
        assert np.all(near.distances[~inside] == UNREACHABLE)


def reference_rollout(pose, velocity, velocities, steps):
    """The rollout as the planner computed it before its points were flat, sequence by sequence (N, T)."""
    start = np.broadcast_to(velocity[:, None, :], (len(velocities), 1, 2))
    mean = (np.concatenate([start, velocities[:, :-1]], axis=1) + velocities) / 2
    turn = mean[..., 1] * steps
    yaw = pose[:, 2:3] + np.cumsum(turn, axis=1)
    heading = yaw - turn / 2
    travel = mean[..., 0] * steps
    x = pose[:, 0:1] + np.cumsum(travel * np.cos(heading), axis=1)
    y = pose[:, 1:2] + np.cumsum(travel * np.sin(heading), axis=1)
    return np.stack([x, y, yaw], axis=-1)


def test_the_flat_points_are_each_sequence_rolled_out_alone_bit_for_bit():
    planner = Planner(DRIVE)
    target = turn_path(np.array([2.0, 1.0]), 0.5, 0.3, 0.2, planner.times)
    plan_scene = scene([0.3, -0.2, 0.4], target, Room(4.0), velocity=(0.35, -0.4), law=np.array([0.3, 0.1]))
    real = dataclasses.replace(plan_scene, pose=plan_scene.pose.astype(np.float32),
                               velocity=plan_scene.velocity.astype(np.float32), target=target.astype(np.float32))
    sequences, layout = planner._sequences(real.law)
    points = planner._roll(real, sequences, layout)
    pose, velocity, n1 = real.pose[None], real.velocity[None], len(planner.first_times)
    first = ramped(velocity, sequences[:, 0], planner.first_times, DRIVE)
    early = reference_rollout(pose, velocity, first, planner.steps[:n1])
    second = ramped(first[:, -1], sequences[:, 1], planner.second_times - planner.config.first_seconds, DRIVE)
    late = reference_rollout(early[:, -1], first[:, -1], second, planner.steps[n1:])
    assert np.array_equal(points.poses(layout.lattice_index), np.concatenate([early, late], axis=1))
    turns, switch = planner.turn_sequences, planner.turn_switch
    turning = ramped(velocity, turns[:, 0], planner.times, DRIVE)
    at_switch = ramped(velocity, turns[:, 0], switch[:, None], DRIVE)[:, 0]
    driving = ramped(at_switch, turns[:, 1], np.maximum(planner.times[None] - switch[:, None], 0.0), DRIVE)
    velocities = np.where((planner.times[None] <= switch[:, None])[..., None], turning, driving)
    expected = reference_rollout(np.broadcast_to(pose, (len(turns), 3)), velocity, velocities, planner.steps)
    assert np.array_equal(points.poses(layout.turn_index), expected)


def test_the_culled_room_answers_as_the_room_where_it_matters():
    """Clearances under the reach asked for and hidden sight lines, row by row of points, are the room's own."""
    room = Room(6.0, ((0.0, 0.0, 0.5), (1.5, 1.5, 0.3), (-2.0, 1.0, 0.4)))
    rng = np.random.default_rng(5)
    lengths = np.array([40, 1, 300, 120, 7, 60])
    centres = np.array([[0.6, 0.2], [3.5, -3.5], [-2.0, 1.5], [5.5, 0.0], [-3.5, -3.0], [1.0, 1.0]])
    xy = np.concatenate([c + rng.normal(0, 0.3, (n, 2)) for c, n in zip(centres, lengths, strict=True)])
    xy = xy.astype(np.float32).T
    starts = np.concatenate([[0], np.cumsum(lengths)[:-1]])
    rows = Rows.of(xy[0], xy[1], starts, lengths)
    index, free = clearances(room, xy, rows, 0.55)
    truth = room.clearances(xy.T)
    assert (free < 0.55).any() and len(index) < xy.shape[1]
    assert np.array_equal(free[free < 0.55], truth[index][free < 0.55])
    assert np.all(np.delete(truth, index[free < 0.55]) >= 0.55)
    looked_at = np.repeat(rng.uniform(-3.0, 3.0, (len(lengths), 2)).astype(np.float32), lengths, axis=0).T
    ends = rows.with_points(*(looked_at[:, starts]))
    blocked = hidden(room, xy[0], xy[1], looked_at - xy, ends)
    assert blocked.any() and np.array_equal(blocked, ~room.sight_is_clear(xy.T, looked_at.T))


def test_the_quick_wrap_is_np_mod():
    period = np.float32(2 * math.pi)
    turns = np.concatenate([np.random.default_rng(2).uniform(-period, 2 * period, 100_000).astype(np.float32),
                            np.array([-period, 0.0, -0.0, period, np.nextafter(period, 0), np.nextafter(-period, 0)],
                                     dtype=np.float32)])
    assert np.array_equal(_wrapped(turns.copy()), np.mod(turns, 2 * math.pi))
    beyond = np.array([5 * math.pi, -7.0], dtype=np.float32)
    assert np.array_equal(_wrapped(beyond.copy()), np.mod(beyond, 2 * math.pi))


def test_the_wheels_ramp_as_ramped_does():
    wheels, velocity = Wheels(DRIVE), np.zeros(2)
    for command in ([0.6, 0.0], [0.6, 1.0], np.float32([-0.2, -0.7]), [0.0, 0.0]):
        for seconds in (0.1, 0.1, 0.35):
            velocity = ramped(velocity[None], np.asarray(command, dtype=np.float64)[None], np.array([seconds]),
                              DRIVE)[0, 0]
            assert np.array_equal(wheels.advance(command, seconds), velocity)


def test_keeps_a_target_in_view_round_a_box():
    """The target drives round a pillar; the follower, planning on the room, keeps it in view and never
    touches the pillar (a loop on the planner's own kinematics)."""
    room = Room(6.0, ((0.0, 1.5, 0.5),))
    planner = Planner(DRIVE)
    pose, velocity = np.array([-2.0, 0.0, 0.0]), np.zeros(2)
    target_pose = np.array([-0.5, 0.0, 0.0])
    out_of_view, worst_out = 0.0, 0.0
    for tick in range(300):  # 30 s: along the pillar's south side, then north round its east side
        turn = 0.0 if tick < 20 else 0.22
        path = turn_path(target_pose[:2], target_pose[2], 0.3, turn, planner.times)
        law = np.array([0.3, turn])
        plan = planner.plan(scene(pose, path, room, velocity=velocity, standoff=1.5, law=law))
        velocity = plan.command
        pose = drive_arc(pose, *velocity, 0.1)
        target_pose = drive_arc(target_pose, 0.3, turn, 0.1)
        assert room.clearance(*pose[:2]) >= DRIVE_RADIUS
        rel = target_pose[:2] - pose[:2]
        bearing = math.remainder(math.atan2(rel[1], rel[0]) - pose[2], math.tau)
        out_of_view = out_of_view + 0.1 if abs(bearing) > HALF_FOV else 0.0
        worst_out = max(worst_out, out_of_view)
        assert abs(math.hypot(*rel) - 1.5) < 0.75 * 1.5  # within the distance band
    assert worst_out < 1.0


def test_law_first_drives_the_law_in_the_open_and_the_cheapest_near_a_wall():
    """In the open the law's command is driven as it is, whatever a lattice sequence would cost; where the law's
    rollout comes within the clearance of a wall the planner's cheapest sequence is driven, and it keeps clear."""
    planner = Planner(DRIVE, PlannerConfig(law_first=1))
    target = turn_path(np.array([1.2, 0.3]), 0.0, 0.3, 0.3, planner.times)
    law = np.array([0.23, 0.41])
    open_plan = planner.plan(scene([0.0, 0.0, 0.0], target, law=law, standoff=1.5))
    assert np.allclose(open_plan.command, law) and np.allclose(open_plan.sequence, [law, law])
    assert not np.allclose(Planner(DRIVE).plan(scene([0.0, 0.0, 0.0], target, law=law, standoff=1.5)).command, law)
    room = Room(2.0)  # the law drives fast at the wall 1.8 m ahead: within 3 s it would touch it
    pose, fast = np.array([1.0, 0.2, math.pi / 2]), np.array([0.7, 0.0])
    wall_target = np.broadcast_to([1.0, 1.7], (len(planner.times), 2))
    near_plan = planner.plan(scene(pose, wall_target, room, velocity=fast, standoff=1.0, law=fast))
    assert not np.allclose(near_plan.sequence, [fast, fast]) and not near_plan.collides
    assert room.clearances(near_plan.path[:, :2]).min() >= DRIVE_RADIUS


def test_law_first_in_the_open_is_the_whole_lattices_decision():
    """In the open the law is driven without scoring the lattice, as the whole lattice decides with ``law_first``
    (here in a room whose walls are too far to cost): the law where it keeps clear, and the same refusal of a law
    that would drive into the target."""
    target = turn_path(np.array([0.6, 0.0]), 0.0, 0.0, 0.0, Planner(DRIVE).times)  # standing 0.6 m ahead
    for law in (np.array([0.0, 0.3]), np.array([0.5, 0.0])):  # turning on the spot; driving into it
        open_plan = Planner(DRIVE, PlannerConfig(law_first=1)).plan(scene([0.0, 0.0, 0.0], target, law=law))
        wall = Room(20.0)  # walls 10 m off: the same floor, scored by the whole lattice
        room_plan = Planner(DRIVE, PlannerConfig(law_first=1)).plan(
            scene([10.0, 10.0, 0.0], target + 10.0, wall, law=law))
        keeps_clear = law[0] == 0.0
        assert np.allclose(open_plan.command, law) == np.allclose(room_plan.command, law) == keeps_clear
        assert math.isnan(open_plan.cost) == keeps_clear and not math.isnan(room_plan.cost)


def test_backing_off_only_while_the_target_is_nearer_than_its_share_of_the_standoff():
    """A target standing 0.5 m ahead of a follower that keeps 1.5 m: the planner backs off; with ``back_off_below``
    under 0.5 / 1.5 neither a sequence nor the law's command held (asking -0.2 m/s) does, and it does again with the
    share above it."""
    target = turn_path(np.array([0.5, 0.0]), 0.0, 0.0, 0.0, Planner(DRIVE).times)
    law = np.array([-0.2, 0.0])
    assert Planner(DRIVE).plan(scene([0.0, 0.0, 0.0], target, law=law)).command[0] < 0
    for share in (0.0, 0.3):
        plan = Planner(DRIVE, PlannerConfig(back_off_below=share)).plan(scene([0.0, 0.0, 0.0], target, law=law))
        assert plan.command[0] >= 0 and plan.sequence[..., 0].min() >= 0 and not plan.collides
        assert np.diff(plan.path[:, 0]).min() >= -1e-9  # it never rolls back along its heading
        law_first = Planner(DRIVE, PlannerConfig(back_off_below=share, law_first=1))
        assert law_first.plan(scene([0.0, 0.0, 0.0], target, law=law)).command[0] >= 0
    near = Planner(DRIVE, PlannerConfig(back_off_below=0.4)).plan(scene([0.0, 0.0, 0.0], target, law=law))
    assert near.command[0] < 0


@pytest.mark.parametrize("change", [{"first_seconds": 0.5, "second_seconds": 1.0}, {"step_seconds": 0.0},
                                    {"first_turns": 0}, {"view_weight": -1.0}, {"band_share": 1.5},
                                    {"second_step_seconds": 5.0}, {"clearance": math.nan}, {"first_speeds": 2.5},
                                    {"law_first": 2}, {"law_first": 1.0}, {"back_off_below": -0.1},
                                    {"back_off_below": math.nan}, {"clearance": math.inf}])
def test_config_refuses_values_out_of_range(change):
    with pytest.raises(ValueError, match="planner"):
        PlannerConfig(**change)
