"""`Follower.act` with any arrays and numbers: an answer within the limits, or a ValueError after which
the follower is exactly as it was. Runs the shipped follower (models/follower.pt), so the answers
come from the real network, filter and law.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import event, given, settings
from hypothesis import strategies as st

from deeptrack_cli.follower import Follower
from tests.fuzz.strategies import FLOATS, INTS, TEXT, examples

MODEL = Path(__file__).resolve().parents[2] / "models" / "follower.pt"
DTYPES = [np.uint8, np.uint8, np.uint8, np.float32, np.float64, np.int16, np.int64, np.bool_, np.uint16]
NEXT_TICK = "next tick"  # a time 0.1 s after the previous call's: the camera's own clock


@st.composite
def frames(draw, camera: bool = False):
    """Camera-like uint8 frames of a few sizes; else arrays of any dtype, shape and values, or non-arrays."""
    kind = "camera" if camera else draw(st.sampled_from(["camera", "array", "array", "other"]))
    rng = np.random.default_rng(draw(st.integers(0, 2 ** 32 - 1)))
    if kind == "camera":
        height, width = draw(st.sampled_from([(120, 160), (48, 64), (30, 40)]))
        return rng.integers(0, 256, (height, width, 3), dtype=np.uint8)
    if kind == "array":
        shape = draw(st.lists(st.integers(0, 40), min_size=0, max_size=4).map(tuple))
        dtype = draw(st.sampled_from(DTYPES))
        values = rng.uniform(-2, 300, shape)
        if np.issubdtype(dtype, np.floating) and values.size and draw(st.booleans()):
            values.flat[rng.integers(values.size)] = draw(st.sampled_from([math.nan, math.inf, -math.inf]))
        return values.astype(dtype) if np.issubdtype(dtype, np.floating) else np.clip(values, 0, 255).astype(dtype)
    return draw(st.one_of(st.none(), TEXT, st.lists(INTS, max_size=3), FLOATS))


TIMES = st.one_of(st.just(NEXT_TICK), FLOATS, INTS, st.none(), TEXT,
                  st.booleans(), st.just(np.float32(0.5)), st.just(np.array([0.1])))
VELOCITIES = st.one_of(
    st.lists(FLOATS, max_size=4), st.none(), TEXT, st.tuples(FLOATS, FLOATS).map(np.asarray),
    st.lists(st.lists(st.floats(-1, 1), max_size=2), max_size=2), st.just(np.zeros((2, 1))))
GOOD_VELOCITY = st.tuples(st.floats(-0.3, 0.7), st.floats(-1, 1))


@st.composite
def calls(draw):
    """A good call (camera frame, next tick, plausible velocity) with one part, or all, replaced now and then."""
    good = [draw(frames(camera=True)), NEXT_TICK, draw(GOOD_VELOCITY)]
    bad = draw(st.sampled_from(["none", "none", "none", "frame", "time", "velocity", "all"]))
    if bad in ("frame", "all"):
        good[0] = draw(frames())
    if bad in ("time", "all"):
        good[1] = draw(TIMES)
    if bad in ("velocity", "all"):
        good[2] = draw(VELOCITIES)
    return tuple(good)


CALLS = st.lists(calls(), min_size=8, max_size=12)  # the first pair needs 6 good calls


@pytest.fixture(scope="module")
def follower() -> Follower:
    return Follower.load(MODEL)


@settings(max_examples=examples(30))
@given(calls=CALLS)
def test_act_answers_or_refuses_and_a_refusal_changes_nothing(follower, calls):
    follower.reset()
    for frame, t, own in calls:
        if isinstance(t, str) and t == NEXT_TICK:
            t = 0.0 if follower.last_time is None else follower.last_time + 0.1
        before = follower.state_digest()
        try:
            v, w = follower.act(frame, t, own_velocity=own)
        except ValueError as err:
            event("a call refused")
            assert str(err), err
            assert follower.state_digest() == before, (frame, t, own)
            continue
        answered = follower.perceiver.reading is not None
        event("a call answered by the network" if answered else "a call answered: waiting")
        assert isinstance(v, float) and isinstance(w, float)
        limits = follower.pipeline.limits
        assert limits.v_min <= v <= limits.v_max and abs(w) <= limits.w_max
        assert follower._finite()
