"""`Follower.act` is total: every bad input is a ValueError that names it, and changes nothing."""

from __future__ import annotations

import math

import numpy as np
import pytest

from deeptrack_cli.errors import UserInputError
from deeptrack_cli.follower import Follower
from tests.test_follower import FixedPredictor

GOOD = np.full((30, 40, 3), 90, np.uint8)


def running_follower(ticks: int = 8) -> Follower:
    """A follower past its first pair, the target's track started: every part of its state is in use."""
    follower = Follower.on_pair_network(FixedPredictor([2.2, 0.1, 0.2], [0.3, 0.1]), gap_seconds=0.5, standoff=2.0)
    for k in range(ticks):
        follower.act(GOOD, 0.1 * k, own_velocity=(0.2, 0.05))
    assert follower.tracker.target is not None and follower.perceiver.reading is not None
    return follower


NEXT = object()  # the next tick's time


def refused(follower: Follower, *words: str, frame=GOOD, t=NEXT, own=(0.2, 0.05)) -> None:
    before = follower.state_digest()
    t = follower.last_time + 0.1 if t is NEXT else t
    with pytest.raises(ValueError) as raised:
        follower.act(frame, t, own_velocity=own)
    for word in words:
        assert word in str(raised.value), raised.value
    assert follower.state_digest() == before


BAD_FRAMES = [
    (np.full((30, 40, 3), 0.5), "float64"),  # a float frame in 0..1 would be read as black
    (np.full((30, 40, 3), 0.5, np.float32), "float32"),
    (np.zeros((0, 0, 3), np.uint8), "too small"),  # OpenCV's resize raised cv2.error
    (np.zeros((1, 40, 3), np.uint8), "too small"),
    (np.zeros((30, 40), np.uint8), "(H, W, 3)"),
    (np.zeros((30, 40, 4), np.uint8), "(H, W, 3)"),
    (np.zeros((30, 40, 3), bool), "bool"),
    ([[[0, 0, 0]]], "list"),
]


@pytest.mark.parametrize(("frame", "word"), BAD_FRAMES, ids=[word for _, word in BAD_FRAMES])
def test_a_bad_frame_is_refused_and_changes_nothing(frame, word):
    refused(running_follower(), word, frame=frame)


@pytest.mark.parametrize(("own", "word"), [
    ((math.nan, 0.0), "finite"), ((0.0, math.inf), "finite"), ((0.1, 0.2, 0.3), "shape (3,)"), ((0.1,), "shape (1,)"),
    ("fast", "two numbers"), (None, "shape ()"), ((1e30, 0.0), "beyond"), (((0.1, 0.2),), "shape (1, 2)"),
])
def test_a_bad_own_velocity_is_refused_and_the_next_good_call_answers(own, word):
    follower = running_follower()
    refused(follower, word, own=own)
    v, w = follower.act(GOOD, follower.last_time + 0.1, own_velocity=(0.2, 0.05))  # nothing was buffered
    assert math.isfinite(v) and math.isfinite(w)
    assert len(follower.perceiver.frames[-1][2]) == 2


@pytest.mark.parametrize(("t", "word"), [(math.nan, "finite"), (math.inf, "finite"), (-math.inf, "finite"),
                                         ("0.9", "str"), (None, "NoneType"), (True, "bool")])
def test_a_bad_time_is_refused(t, word):
    refused(running_follower(), word, t=t)


def test_time_that_repeats_or_goes_back_is_refused_until_reset():
    follower = running_follower()
    refused(follower, "not after", "reset()", t=follower.last_time)  # a repeated stamp
    refused(follower, "not after", t=0.0)  # a replayed recording starting over: w was driven to its limit
    follower.reset()
    assert follower.act(GOOD, 0.0) == (0.0, 0.0)  # a new episode from t=0


def test_a_non_finite_reading_rolls_the_follower_back():
    follower = running_follower()
    predictor = follower.perceiver.predictor
    predictor.outputs = {**predictor.outputs, "pose": np.array([math.nan, 0.0, 0.0])}
    refused(follower, "non-finite")
    predictor.outputs = FixedPredictor([2.2, 0.1, 0.2], [0.3, 0.1]).outputs
    v, w = follower.act(GOOD, follower.last_time + 0.1, own_velocity=(0.2, 0.05))
    assert math.isfinite(v) and math.isfinite(w)


def test_integer_numpy_times_and_velocities_are_taken():
    follower = Follower.on_pair_network(FixedPredictor([2.2, 0.1, 0.2], [0.3, 0.1]), gap_seconds=0.5, standoff=2.0)
    answers = [follower.act(GOOD, np.int64(k), own_velocity=np.array([0, 0], np.int32)) for k in range(3)]
    assert all(math.isfinite(v) and math.isfinite(w) for v, w in answers)


def test_a_folder_given_as_a_checkpoint_is_named_a_folder(tmp_path):
    with pytest.raises(UserInputError, match="is a folder"):
        Follower.load(tmp_path)


# -- the driver glue of examples/ros2_follower.py --------------------------------------------


def test_a_padded_row_stride_is_dropped_not_read_as_pixels():
    from deeptrack_cli.robot import rgb_frame

    image = np.random.default_rng(0).integers(0, 256, (5, 7, 3), dtype=np.uint8)
    padded = np.zeros((5, 7 * 3 + 11), np.uint8)  # a driver aligning rows to 32 bytes
    padded[:, :21] = image.reshape(5, 21)
    np.testing.assert_array_equal(rgb_frame(padded.tobytes(), 5, 7, 32, "rgb8"), image)
    np.testing.assert_array_equal(rgb_frame(image[:, :, ::-1].tobytes(), 5, 7, 21, "bgr8"), image)
    rgba = np.concatenate([image, np.full((5, 7, 1), 255, np.uint8)], axis=2)
    np.testing.assert_array_equal(rgb_frame(rgba.tobytes(), 5, 7, 28, "rgba8"), image)
    for args, word in [((5, 7, 20, "rgb8"), "cannot hold"), ((6, 7, 32, "rgb8"), "shorter"),
                       ((5, 7, 32, "mono16"), "encoding")]:
        with pytest.raises(ValueError, match=word):
            rgb_frame(padded.tobytes(), *args)


def test_a_replayed_recording_restarts_and_a_repeated_stamp_is_skipped():
    from deeptrack_cli.robot import StreamClock

    clock = StreamClock()
    assert [clock.check(t) for t in (5.0, 5.1, 5.1, 5.2, 0.0, 0.1)] == [
        "next", "next", "repeat", "next", "restart", "next"]


def test_a_call_refused_after_the_tracker_moved_puts_back_every_track_it_had():
    """A time so far on that the tracks' prediction overflows is refused after the tracker has moved the follower's
    odometry: the target's track as last seen in the clear shares that odometry and must come back with it."""
    follower = running_follower()
    assert follower.pipeline.clear is not None  # the target's track in the clear is kept
    refused(follower, "too long a gap", t=1e300)
    v, w = follower.act(GOOD, follower.last_time + 0.1, own_velocity=(0.2, 0.05))
    assert math.isfinite(v) and math.isfinite(w)
