"""The videos of the tracking policies: where a floor point falls in the frame, every track by its identity, the
target's marked, and the planner's chosen path drawn on the floor."""

from __future__ import annotations

import math

import cv2
import gymnasium as gym
import numpy as np
import pytest

import deeptrack_cli  # noqa: F401
from deeptrack_cli.configs.sim import ArenaConfig, CameraConfig
from deeptrack_cli.configs.track import TrackConfig
from deeptrack_cli.domain.frames import to_frame
from deeptrack_cli.envs.floor_view import floor_pixels, nearest_floor, robot_box
from deeptrack_cli.envs.overlay import FOLLOWED, PATH, TRACKED, MarkedBox, draw_overlay, enlarged
from deeptrack_cli.envs.rollout import episode_steps
from deeptrack_cli.perception.record import TRUTH, Perception, Sighting
from deeptrack_cli.policies import make_policy
from deeptrack_cli.policies.base import policy_context
from deeptrack_cli.policies.tracked_video import path_pixels, track_marks
from deeptrack_cli.track.session import track
from deeptrack_cli.tracking.config import TrackerConfig
from deeptrack_cli.tracking.tracker import Tracker

CAMERA = CameraConfig(width=160, height=120)


def grey(width: int = 160, height: int = 120) -> np.ndarray:
    return np.full((height, width, 3), 128, np.uint8)


def test_a_floor_point_straight_ahead_falls_on_the_centre_column_below_the_horizon_and_left_is_left():
    (ahead_x, ahead_y), (left_x, left_y), (right_x, _) = floor_pixels(np.array([[2.0, 0.0], [2.0, 0.5], [2.0, -0.5]]),
                                                                      CAMERA)
    assert ahead_x == CAMERA.width / 2 and CAMERA.height / 2 < ahead_y < CAMERA.height
    assert left_x < CAMERA.width / 2 < right_x and left_y == ahead_y  # the same depth: the same row
    far = floor_pixels(np.array([[6.0, 0.0]]), CAMERA)[0]
    assert CAMERA.height / 2 < far[1] < ahead_y  # farther is nearer the horizon


def test_floor_points_too_near_or_behind_the_camera_are_dropped():
    near = nearest_floor(CAMERA)
    assert 0.3 < near < 1.0  # the default mount sees the floor from about 0.6 m on
    pixels = floor_pixels(np.array([[near + 0.01, 0.0], [near - 0.01, 0.0], [0.0, 0.0], [-1.0, 0.3]]), CAMERA)
    assert np.isfinite(pixels[0]).all() and pixels[0, 1] <= CAMERA.height
    assert np.isnan(pixels[1:]).all()


def test_a_floor_point_lands_where_the_simulators_camera_draws_it():
    """Small flat markers on the floor at known (forward, left) of a follower's pose, rendered by the simulator's
    own camera (its view matrix and projection): each marker's pixels centre within a pixel of the projection
    (TinyRenderer puts them about half a pixel to the right)."""
    from deeptrack_cli.sim.bullet import p
    from deeptrack_cli.sim.camera import Camera

    camera_config = CameraConfig(width=320, height=240)
    client = p.connect(p.DIRECT)
    try:
        camera = Camera(client, camera_config, ArenaConfig())
        pose = np.array([0.3, 0.4, -0.5])
        places = np.array([[1.0, -0.5], [1.0, 0.0], [1.5, 0.5], [2.5, -0.3], [0.8, 0.25]])
        c, s = math.cos(pose[2]), math.sin(pose[2])
        bodies = []
        for forward, left in places:
            shape = p.createVisualShape(p.GEOM_BOX, halfExtents=[0.03, 0.03, 0.001], rgbaColor=[1, 0, 0, 1],
                                        physicsClientId=client)
            bodies.append(p.createMultiBody(0, -1, shape, [pose[0] + c * forward - s * left,
                                                          pose[1] + s * forward + c * left, -0.001],
                                            physicsClientId=client))  # its top face on the floor
        _rgb, ids = camera.capture(pose)
    finally:
        p.disconnect(client)
    world = np.array([[pose[0] + c * f - s * lf, pose[1] + s * f + c * lf] for f, lf in places])
    np.testing.assert_allclose(to_frame(pose, world), places, atol=1e-12)  # the truth's frame, and back
    projected = floor_pixels(places, camera_config)
    for body, expected in zip(bodies, projected, strict=True):
        rows, columns = np.nonzero(ids == body)
        assert len(rows) >= 4
        centre = np.array([columns.mean() + 0.5, rows.mean() + 0.5])  # pixel k spans [k, k + 1)
        assert np.abs(centre - expected).max() < 1.0, (centre, expected)


def test_a_robot_ahead_shows_a_box_on_the_centre_column_standing_on_the_floor():
    x, y, w, h = robot_box(2.0, 0.0, CAMERA)
    assert x + w / 2 == pytest.approx(CAMERA.width / 2) and y < CAMERA.height / 2 < y + h
    assert robot_box(-0.5, 0.0, CAMERA) is None and robot_box(1.0, 5.0, CAMERA) is None  # behind, out of the side


def test_the_overlay_draws_the_path_along_its_projected_line_and_breaks_it_at_dropped_points():
    image = grey()
    scale = enlarged(image)[1]
    floor = np.array([[0.2, 0.0], [1.0, 0.0], [1.5, 0.1], [2.0, 0.3], [-1.0, 0.0], [2.5, -0.5], [3.0, -0.5]])
    path = floor_pixels(floor, CAMERA)
    assert np.isnan(path[[0, 4]]).all()
    frame = draw_overlay(image, [], path=path)
    untouched = draw_overlay(image, [])
    for a, b in ((1, 2), (2, 3), (5, 6)):  # the line's middle between shown neighbours is drawn
        x, y = np.rint((path[a] + path[b]) / 2 * scale).astype(int)
        assert tuple(frame[y, x]) == PATH
    x, y = np.rint((path[3] + path[5]) / 2 * scale).astype(int)  # across the dropped point: no line
    assert tuple(frame[y, x]) == tuple(untouched[y, x])
    changed = (frame != untouched).any(axis=2)
    assert changed[: int(CAMERA.height / 2 * scale)].sum() == 0  # nothing above the horizon


def test_the_overlay_labels_a_track_and_dashes_one_that_is_only_predicted():
    seen, coasting = (20.0, 40.0, 20.0, 30.0), (100.0, 40.0, 20.0, 30.0)
    frame = draw_overlay(grey(), [], [MarkedBox(seen, "#3", color=TRACKED),
                                      MarkedBox(coasting, "#4", dashed=True, color=TRACKED)])
    scale = enlarged(grey())[1]

    def left_edge(box) -> np.ndarray:
        x, y, _w, h = (int(round(v * scale)) for v in box)
        return (frame[y + 1:y + h, x] == TRACKED).all(axis=1)

    assert left_edge(seen).all() and 0.3 < left_edge(coasting).mean() < 0.7  # solid; dashed
    x, y = (int(round(v * scale)) for v in seen[:2])
    label = frame[max(y - 20, 0):y - 2, x:x + 30]
    assert (label == 0).all(axis=2).any() and (label > 100).any()  # the label's text on its dark patch


def sighting(forward: float, left: float, box, identity: int) -> Sighting:
    return Sighting(forward, left, 1.0, TRUTH, box=box, identity=identity)


def test_track_marks_label_every_track_the_targets_thick_and_a_coasting_one_dashed_where_it_is_predicted():
    tracker = Tracker(TrackerConfig(confirm_hits=1))
    target_box, other_box = (70.0, 40.0, 20.0, 30.0), (20.0, 45.0, 14.0, 20.0)
    tracker.step(Perception(0.0, (sighting(2.0, 0.0, target_box, 0), sighting(3.0, 1.0, other_box, 1))), (0, 0), 0.0)
    assert tracker.tracks[0].last_box == target_box  # a track keeps the box of the sighting it took
    marks = track_marks(tracker, CAMERA)
    assert [(m.label, m.followed, m.dashed) for m in marks] == [("#2", False, False), ("target #1", True, False)]
    assert marks[0].box == other_box and marks[0].color == TRACKED and marks[1].color is None
    tracker.step(Perception(0.1, (sighting(2.0, 0.0, target_box, 0),)), (0, 0), 0.1)  # the other robot hides
    other = next(track for track in tracker.tracks if track is not tracker.target)
    assert not other.matched and other.last_box == other_box
    coasting = next(m for m in track_marks(tracker, CAMERA) if m.label == "#2")
    assert coasting.dashed and coasting.box == pytest.approx(robot_box(*other.position(), CAMERA))
    frame = draw_overlay(grey(), [], track_marks(tracker, CAMERA))
    x, y, w, h = (int(round(v * enlarged(grey())[1])) for v in target_box)
    assert tuple(frame[y + h // 2, x]) == FOLLOWED


def test_path_pixels_take_the_plans_poses_into_the_followers_frame():
    class Plan:
        path = np.array([[1.0 + 2.0 * math.cos(0.5), 2.0 + 2.0 * math.sin(0.5), 0.5]])  # 2 m straight ahead

    pixels = path_pixels(Plan(), np.array([1.0, 2.0, 0.5]), CAMERA)
    np.testing.assert_allclose(pixels, floor_pixels(np.array([[2.0, 0.0]]), CAMERA), atol=1e-9)
    assert path_pixels(None, np.zeros(3), CAMERA) is None


@pytest.mark.parametrize("name", ["expert", "detector-follower-true-perception"])
def test_the_video_hooks_change_nothing_the_policy_drives(name):
    """The same episode filmed (``episode_steps`` hands the hooks' answers to the environment every frame, and
    every frame is rendered) and never asked for its marks or path: the same commands, bit for bit; the film
    shows the tracks and a planned path."""
    def environment(render_mode: str | None):
        env = gym.make("deeptrack/Follow-v0", image_size="64x48", seconds=2.0, world="single", scenario="figure8",
                       render_mode=render_mode)
        return env, make_policy(name, policy_context(env.unwrapped.follow_spec, None))

    env, policy = environment("rgb_array")
    filmed, drawn = [], []
    for world, action in episode_steps(env, policy, seed=3, episode=0):
        if action is not None:
            world.render()
            filmed.append(action.velocity)
            drawn.append((world.marks, world.path))
    env.close()
    env, policy = environment(None)
    observation, info = env.reset(seed=3, options={"episode": 0})
    policy.context = policy.context.replace(**env.unwrapped.task)
    policy.reset()
    unfilmed = []
    while not env.unwrapped.done:
        unfilmed.append(policy.act(observation, info).velocity)
        observation, _reward, _terminated, _truncated, info = env.step(unfilmed[-1])
    env.close()
    np.testing.assert_array_equal(np.array(filmed), np.array(unfilmed))
    assert any(mark.label.startswith("target #") for marks, _ in drawn for mark in marks)
    assert all(path is not None and path.shape[1] == 2 for _, path in drawn[1:])  # a plan every frame


def test_track_video_of_the_expert_shows_its_planned_path(tmp_path):
    config = TrackConfig(mode="continuous", world="single", scenario="figure8", policies=("expert",), episodes=1,
                         seconds=3.0, image_size="160x120", workers=1, video=True, out=str(tmp_path / "t"))
    track(config)
    capture = cv2.VideoCapture(str(tmp_path / "t" / "video_expert.mp4"))
    below, above = [], []
    while True:
        ok, frame = capture.read()
        if not ok:
            break
        b, g, r = (frame[..., k].astype(int) for k in range(3))  # BGR
        red = (r > 180) & (g < 110) & (b < 110)  # the path's colour: nothing in the room is as red
        horizon = frame.shape[0] // 2
        below.append(int(red[horizon:].sum()))
        above.append(int(red[:horizon].sum()))  # the encoder's fringes round the yellow box and text, at most
    assert len(below) == 30 + 1 and sum(count > 30 for count in below) >= 10, below
    assert sum(above) < 0.05 * sum(below), above
