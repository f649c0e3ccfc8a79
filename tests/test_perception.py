"""The perception record and the simulator's truth as one: every robot whose own pixels are in the frame."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

import deeptrack_cli  # noqa: F401
from deeptrack_cli.perception.record import TARGET_IDENTITY, TRUTH, FreeFloor, Perception, Sighting
from deeptrack_cli.perception.truth import TrueRobot, mask_box, truth_perception


def test_truth_sees_a_robot_by_its_own_pixels_with_its_box():
    ids = np.full((6, 8), -1, dtype=np.int32)
    ids[2:4, 3:6] = 7  # the target's body
    robots = [TrueRobot(0, 7, np.array([2.0, 0.5, 0.1]), (0.3, 0.1)),
              TrueRobot(1, 9, np.array([1.0, 0.0, 0.0]), (0.0, 0.0))]
    seen = truth_perception(1.5, ids, robots)
    assert [s.identity for s in seen.robots] == [TARGET_IDENTITY]  # body 9 has no pixel: not seen
    target = seen.target
    assert target.box == (3.0, 2.0, 3.0, 2.0) and target.pixels == 6
    assert target.distance == pytest.approx(math.hypot(2.0, 0.5))
    assert target.bearing == pytest.approx(math.atan2(0.5, 2))
    assert target.velocity == (0.3, 0.1) and target.heading == pytest.approx(0.1) and target.source == TRUTH
    assert seen.time == 1.5 and seen.places().shape == (1, 2)


def test_mask_box_is_the_tight_box():
    mask = np.zeros((5, 5), dtype=bool)
    mask[1, 2] = mask[3, 4] = True
    assert mask_box(mask) == (2.0, 1.0, 3.0, 3.0)


@pytest.mark.parametrize("bad", [dict(score=1.5), dict(source="radar"), dict(forward=math.nan)])
def test_a_sighting_refuses_what_no_source_gives(bad):
    fields = dict(forward=1.0, left=0.0, score=0.5, source=TRUTH) | bad
    with pytest.raises(ValueError, match="sighting"):
        Sighting(**fields)


def test_a_scan_needs_one_range_per_bearing():
    with pytest.raises(ValueError, match="one range per bearing"):
        FreeFloor(np.zeros(4), np.zeros(3))


def test_polar_sighting_round_trips():
    s = Sighting.polar(2.0, 0.3, score=1.0, source=TRUTH)
    assert s.distance == pytest.approx(2.0) and s.bearing == pytest.approx(0.3)


def _wide_obstacle_room(env) -> tuple[object, object]:
    """Reset drawn rooms until one has an obstacle at least 0.3 m in half-width; that obstacle and the room."""
    for seed in range(50):
        env.reset(seed=seed)
        room, obstacles = env.unwrapped.world.world.room, env.unwrapped.world.world.layout.obstacles
        wide = [o for o in obstacles if min(o.half) >= 0.3]
        if wide:
            return wide[0], room
    raise AssertionError("no drawn room with a wide obstacle in 50 seeds")


def _perceive_across(env, obstacle, room, angle: float, near: float, far: float):
    """The follower ``near`` m from the obstacle's centre facing it, the target ``far`` m beyond it on the same line;
    the record of that frame, or None when the line does not fit in the room."""
    direction = np.array([math.cos(angle), math.sin(angle)])
    centre = np.array([obstacle.x, obstacle.y])
    follower, target = centre - near * direction, centre + far * direction
    if min(room.clearance(*follower), room.clearance(*target)) < 0.25:
        return None
    scene = env.unwrapped.world.scene
    scene.follower.place(np.array([*follower, angle]))
    scene.target.place(np.array([*target, angle]))
    world = env.unwrapped.world
    _, ids = world.capture()
    return truth_perception(0.0, ids, world.true_robots())


def test_truth_hides_a_robot_behind_an_obstacle_and_sees_it_in_the_open():
    env = gym.make("deeptrack/Follow-v0", world="single", image_size="160x120", seconds=2.0)
    obstacle, room = _wide_obstacle_room(env)
    for angle in np.linspace(-math.pi, math.pi, 16, endpoint=False):
        hidden = _perceive_across(env, obstacle, room, angle, 1.2, 1.0)
        if hidden is not None:
            break
    assert hidden is not None, "no line across the obstacle fits in the room"
    assert hidden.target is None  # inside the field of view, straight ahead, but behind the obstacle
    scene = env.unwrapped.world.scene
    follower = scene.follower.pose()
    beside = [follower[:2] + d * np.array([math.cos(angle + turn), math.sin(angle + turn)])
              for turn in (0.45, -0.45) for d in (0.5, 0.6, 0.7)]  # nearer than the obstacle, inside the view
    open_floor = [p for p in beside if room.clearance(*p) > 0.2 and room.sight_is_clear(follower[:2], p, 0.05)]
    assert open_floor, "no open place beside the obstacle"
    scene.target.place(np.array([*open_floor[0], 0.0]))
    _, ids = env.unwrapped.world.capture()
    seen = truth_perception(0.0, ids, env.unwrapped.world.true_robots())
    assert seen.target is not None
    assert seen.target.distance == pytest.approx(math.hypot(*(open_floor[0] - follower[:2])), abs=0.02)
    env.close()


def test_the_environment_gives_the_record_every_step_consistent_with_the_mask():
    env = gym.make("deeptrack/Follow-v0", world="ambiguous", image_size="64x48", seconds=3.0)
    _, info = env.reset(seed=3)
    for _ in range(20):
        record = info["perception"]
        assert isinstance(record, Perception) and record.time == pytest.approx(info["time_s"])
        assert (record.target is not None) == bool(info["visible"])
        assert record.free_floor is not None and len(record.free_floor.ranges) > 0
        for sighting in record.robots:
            assert sighting.pixels >= 1 and abs(sighting.bearing) < math.radians(35)
        _, _, terminated, truncated, info = env.step(np.array([0.1, 0.0]))
        if terminated or truncated:
            break
    env.close()
