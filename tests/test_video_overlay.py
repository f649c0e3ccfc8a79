"""What the videos draw: every robot the detector finds, the one the policy follows, the text once,
and the trajectory plot's layout."""

from __future__ import annotations

import gymnasium as gym
import numpy as np

import deeptrack_cli  # noqa: F401
from deeptrack_cli.envs.overlay import DETECTED, FOLLOWED, MarkedBox, box_marks, draw_overlay, enlarged
from deeptrack_cli.envs.rollout import rollout
from deeptrack_cli.policies import make_policy
from deeptrack_cli.policies.base import Action, Policy, policy_context


def grey(width: int = 64, height: int = 48, level: int = 128) -> np.ndarray:
    return np.full((height, width, 3), level, np.uint8)


SCALE = enlarged(grey())[1]  # a 64 px wide frame is drawn 8 times enlarged


def edge_colour(frame: np.ndarray, box, scale: int) -> tuple[int, ...]:
    """The colour on the middle of a box's left edge, in the enlarged frame."""
    x, y, _w, h = (int(round(v * scale)) for v in box)
    return tuple(int(c) for c in frame[y + h // 2, x])


def test_boxes_are_drawn_thin_for_robots_found_and_thick_for_the_followed_one():
    image = grey()
    followed, robot = (8.0, 20.0, 12.0, 14.0), (40.0, 20.0, 10.0, 12.0)
    scale = enlarged(image)[1]
    frame = draw_overlay(image, [], [MarkedBox(robot, "robot"), MarkedBox(followed, "followed", followed=True)])
    assert edge_colour(frame, followed, scale) == FOLLOWED and edge_colour(frame, robot, scale) == DETECTED
    x, y, w, h = (int(v * scale) for v in followed)
    assert tuple(frame[y + h // 2, x + w // 2]) == (128, 128, 128)  # inside a box the frame is untouched


def test_a_detection_the_policy_follows_is_drawn_once_as_followed():
    followed = MarkedBox((10, 10, 10, 10), "followed", followed=True)
    marks = box_marks([(11, 10, 9, 10), (40, 10, 8, 8)], [followed])
    assert marks == [MarkedBox((40, 10, 8, 8), "robot"), followed]


def test_the_text_is_drawn_once_on_a_dark_band_not_over_a_black_outline():
    frame = draw_overlay(grey(), ["t  1.0 s  d 2.00 m", "target [+0.30, +0.00]"])
    band = frame[:48]
    assert band.min() >= int(128 * 0.45) - 1  # no black stroke under the glyphs
    assert band.max() == 255 and (band == 255).all(axis=2).sum() > 50  # white text, drawn
    np.testing.assert_array_equal(frame[60:], np.full_like(frame[60:], 128))  # the rest untouched


class Pointing(Policy):
    """Stands still and says it follows a fixed box: the policy hook videos draw."""

    followed_box = (20.0, 15.0, 8.0, 10.0)

    def act(self, observation, info) -> Action:
        return Action(np.zeros(2))


def frames_of(policy_name: str | None, **options) -> tuple[list[np.ndarray], list]:
    env = gym.make("deeptrack/Follow-v0", image_size="64x48", seconds=1.0, lost_seconds=1.0, render_mode="rgb_array",
                   **options)
    spec = env.unwrapped.follow_spec
    policy = Pointing(policy_context(spec, None)) if policy_name is None else make_policy(
        policy_name, policy_context(spec, None))
    frames, boxes = [], []

    def keep(world, answer) -> None:
        frames.append(world.render())
        boxes.append(policy.followed_box)  # the box the policy followed at this frame (drawn thick)

    rollout(env, policy, seed=0, episode=0, on_step=keep)
    env.close()
    return frames, boxes


def test_the_video_marks_the_visual_servos_detection_and_a_policys_own_box():
    frames, boxes = frames_of("visual-servo")
    seen = [(frame, box) for frame, box in zip(frames, boxes, strict=True) if box is not None]
    assert seen, "the target should be detected in the first second"
    frame, box = seen[0]
    assert edge_colour(frame, box, SCALE) == FOLLOWED
    frames, _ = frames_of(None)
    assert edge_colour(frames[0], Pointing.followed_box, SCALE) == FOLLOWED


def test_trajectories_wrap_into_rows_and_keep_their_title(tmp_path):
    import cv2

    from deeptrack_cli.envs.episode import ServoEpisode
    from deeptrack_cli.viz.trajectories import plot_trajectories

    path = [np.array([0.1 * k, 0.0, 0.0]) for k in range(20)]
    episode = ServoEpisode(standoff=1.0, follower_path=path, target_path=[p + [1.0, 0.0, 0.0] for p in path])
    plot_trajectories({f"policy-{k}": [episode] for k in range(5)}, tmp_path / "t.png")
    image = cv2.imread(str(tmp_path / "t.png"))
    assert image.shape[:2] == (840, 1200)  # 3 columns x 2 rows of 4-inch panels at 100 dpi
    assert (image[:25] < 100).any()  # the title's dark pixels lie inside the figure's top
    plot_trajectories({"expert": [episode]}, tmp_path / "one.png")  # one narrow panel: the title wraps
    image = cv2.imread(str(tmp_path / "one.png"))
    top = image[:60]
    assert (top < 100).any() and (top[:, :4] > 200).all() and (top[:, -4:] > 200).all()  # not cut at the edges
