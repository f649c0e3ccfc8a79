"""Issue 43, points 5 and 7: a bad checkpoint, a bad argument of the Follower API or of the environment
is one line (exit 2 on the command line, a ValueError in the API) naming what is wrong, and changes nothing."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest
import torch
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from typer.testing import CliRunner

import deeptrack_cli  # noqa: F401  (registers the environments)
from deeptrack_cli.cli.main import app
from deeptrack_cli.follower import Follower
from deeptrack_cli.model.checkpoint import load_checkpoint
from tests.conftest import TINY_H, TINY_W
from tests.test_follower_input import GOOD, running_follower
from tests.test_hardening import one_line

CHECKPOINT_CASES = 60  # hypothesis examples of the checkpoint property (docs/testing.md)
STEP_CASES = 60  # ... and of the environment's step property
REMOVE = object()


def resaved(good, path, field: str, value):
    """``good``'s checkpoint with ``field`` ('model_config.dropout' for a nested one) set to ``value`` or removed."""
    payload = torch.load(good, weights_only=True)
    *parents, name = field.split(".")
    table = payload
    for parent in parents:
        table[parent] = dict(table[parent])
        table = table[parent]
    if value is REMOVE:
        table.pop(name)
    else:
        table[name] = value
    torch.save(payload, path)
    return path


def refused_load(path, *words) -> str:
    with pytest.raises(ValueError) as raised:
        Follower.load(path)
    text = str(raised.value)
    assert len(text.splitlines()) == 1, text
    for word in (str(path), *words):
        assert word in text, text
    return text


# --- point 5: checkpoints checked when loaded -------------------------------------------------

GAP_TICKS_CASES = {"missing": REMOVE, "a-string": "5", "negative": -3, "zero": 0, "a-bool": True, "huge": 10**400,
                   "a-float": 5.0}


@pytest.mark.parametrize("case", list(GAP_TICKS_CASES))
def test_a_bad_gap_ticks_is_refused_by_the_api(tiny_follower, tmp_path, case):
    path = resaved(tiny_follower, tmp_path / "bad.pt", "gap_ticks", GAP_TICKS_CASES[case])
    text = refused_load(path, "gap_ticks", "made by deeptrack")
    assert "Traceback" not in text


def run(*args):
    return CliRunner().invoke(app, [str(a) for a in args])


@pytest.mark.parametrize("case", ["missing", "a-string", "negative"])
def test_a_bad_gap_ticks_is_one_line_in_every_command(tiny_follower, tmp_path, case):
    path = resaved(tiny_follower, tmp_path / "bad.pt", "gap_ticks", GAP_TICKS_CASES[case])
    tiny = ["--image-size", f"{TINY_W}x{TINY_H}", "--workers", "1"]
    commands = {
        "track": ["track", "--mode", "continuous", "--policy", "follower", "--model", path, "--episodes", "1",
                  "--seconds", "3", "--out", tmp_path / "t", "--workers", "1"],
        "collect": ["collect", "--mode", "continuous", "--driver-model", path, "--episodes", "1", "--seconds", "3",
                    "--out", tmp_path / "c.h5", *tiny],
        "export": ["export", "--model", path, "--out", tmp_path / "m.onnx"],
    }
    for name, args in commands.items():
        one_line(run(*args), str(path), "gap_ticks"), name
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.pt"]


def test_evaluate_of_a_follower_on_a_pair_dataset_is_refused(tiny_follower, tiny_dataset, tmp_path):
    result = run("evaluate", "--model", tiny_follower, "--data", tiny_dataset, "--json", tmp_path / "e.json")
    one_line(result, "is a follower checkpoint", "continuous dataset")
    assert not (tmp_path / "e.json").exists()


BAD_WHOLE = st.one_of(st.text(max_size=3), st.floats(allow_nan=True), st.booleans(), st.just([5]),
                      st.just(10**400))


def _fields():
    """(field, strategy of values it must refuse); REMOVE: the field left out."""
    follower_fields = {  # what a follower checkpoint must carry
        "gap_ticks": st.one_of(st.just(REMOVE), st.integers(max_value=0), st.integers(min_value=51), BAD_WHOLE),
        "version": st.one_of(st.just(REMOVE), st.integers(max_value=0), st.integers(min_value=2), BAD_WHOLE),
        "collect_config": st.one_of(st.just(REMOVE), st.text(max_size=3), st.integers(), st.just([1])),
        "train_config": st.one_of(st.just(REMOVE), st.text(max_size=3), st.integers(), st.just([1])),
        "kind": st.one_of(st.integers(), st.sampled_from(["pair", "Follower", ""])),
        "package_version": st.one_of(st.integers(), st.just([1])),
        "dataset_fingerprint": st.one_of(st.integers(), st.just([1])),
        "epoch": st.one_of(st.integers(max_value=-1), st.text(max_size=3), st.just(1.5)),
        "history": st.one_of(st.integers(), st.text(max_size=3)),
        "input_size": st.one_of(st.integers(max_value=0), st.integers(min_value=2049), BAD_WHOLE),
    }
    model = {
        "input_size": st.one_of(st.just(REMOVE), st.integers(min_value=2049), BAD_WHOLE),
        "num_classes": st.one_of(st.just(REMOVE), st.integers(max_value=1), BAD_WHOLE),
        "merge_channels": st.one_of(st.integers(max_value=0), st.integers(min_value=16385), BAD_WHOLE),
        "branch_channels": st.one_of(st.integers(), st.just((8, 0, 16)), st.just((8, 16)), st.just(("a", 1, 2))),
        "fc_hidden": st.one_of(st.integers(), st.just((64, -1)), st.just((64, 10**400))),
        "dropout": st.one_of(st.floats(min_value=1.01), st.floats(max_value=-0.01), st.just(math.nan),
                             st.text(max_size=3), st.just(10**400)),
        "window_fit": st.one_of(st.floats(min_value=20.01), st.floats(max_value=-0.01), st.just(math.inf)),
        "hint_hfov_deg": st.one_of(st.floats(min_value=179.5), st.floats(max_value=0.5), st.just(math.nan)),
        "input_rows": st.one_of(st.just(0.5), st.just((0.6, 0.2)), st.just((0.0, 2.0)), st.just(("a", "b"))),
        "activation": st.one_of(st.integers(), st.sampled_from(["tanh", "RELU"])),
        "heads": st.one_of(st.just("pose"), st.just(()), st.just(("pose", "wings"))),
        "own_velocity_input": st.one_of(st.integers(), st.text(max_size=3)),
    }
    return [(name, values) for name, values in follower_fields.items()] + [
        (f"model_config.{name}", values) for name, values in model.items()]


FIELDS = _fields()


@settings(max_examples=CHECKPOINT_CASES, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(data=st.data())
def test_a_checkpoint_field_removed_or_wrong_is_refused_naming_it(tiny_follower, tmp_path, data):
    field, values = data.draw(st.sampled_from(FIELDS))
    value = data.draw(values)
    path = resaved(tiny_follower, tmp_path / "bad.pt", field, value)
    with pytest.raises(ValueError) as raised:  # the loader every command and the API share
        load_checkpoint(path)
    text = str(raised.value)
    assert len(text.splitlines()) == 1, text
    assert field.split(".")[-1] in text and str(path) in text, text


def test_a_good_checkpoint_still_loads(tiny_follower):
    assert Follower.load(tiny_follower, standoff=2).standoff == 2.0


# --- point 7: the Follower API -------------------------------------------------------------------

@pytest.mark.parametrize(("standoff", "word"), [(math.nan, "outside"), (-1.5, "outside"), ("far", "str"),
                                                (10**400, "too large"), (True, "bool"), (math.inf, "outside")])
def test_a_bad_standoff_is_refused_by_load(tiny_follower, standoff, word):
    with pytest.raises(ValueError, match="standoff") as raised:
        Follower.load(tiny_follower, standoff=standoff)
    assert word in str(raised.value)


@pytest.mark.parametrize(("keyword", "value"), [("feed_forward", "no"), ("filtered", 1), ("associate", None),
                                                ("avoid", "yes")])
def test_a_bad_switch_of_load_is_refused(tiny_follower, keyword, value):
    with pytest.raises(ValueError, match=keyword):
        Follower.load(tiny_follower, **{keyword: value})


def test_a_path_that_is_no_name_is_refused():
    with pytest.raises(ValueError, match="path"):
        Follower.load(5)


@pytest.mark.parametrize(("argument", "call"), [
    ("t", lambda f: f.act(GOOD, 10**400)),
    ("own_velocity", lambda f: f.act(GOOD, f.last_time + 0.1, own_velocity=(10**400, 0.0))),
    ("free_range", lambda f: f.act(GOOD, f.last_time + 0.1, free_range=[10**400] * 12)),
])
def test_a_huge_number_in_act_is_a_value_error_and_changes_nothing(argument, call):
    follower = running_follower()
    before = follower.state_digest()
    with pytest.raises(ValueError, match=argument) as raised:
        call(follower)
    assert "too large" in str(raised.value)
    assert follower.state_digest() == before


# --- point 7: the environment ----------------------------------------------------------------------

ENV = {"seconds": 2.0, "image_size": f"{TINY_W}x{TINY_H}"}


@pytest.mark.parametrize(("keyword", "value", "word"), [
    ("image_size", 64, "a string"), ("seconds", 10**400, "finite"), ("seconds", "5", "finite"),
    ("camera_hz", 10.5, "whole number"), ("start_distance", 2.0, "2 finite numbers"), ("seed", 2**70, "seed"),
    ("world", 3, "a string"),
])
def test_a_bad_keyword_of_make_is_refused_naming_it(keyword, value, word):
    with pytest.raises(ValueError) as raised:
        gym.make("deeptrack/Follow-v0", **{**ENV, keyword: value})
    text = str(raised.value)
    assert keyword in text and word in text and len(text.splitlines()) == 1, text


def state_of(env) -> tuple:
    world = env.unwrapped
    pose = world.scene.follower.pose(), world.scene.target.pose()
    return (world.seed_value, world.index, world.tick, tuple(np.asarray(p).tobytes() for p in pose),
            world.own.tobytes(), len(world.episode.follower_command), world.np_random.bit_generator.state["state"])


@pytest.fixture(scope="module")
def env():
    env = gym.make("deeptrack/Follow-v0", **ENV).unwrapped
    env.reset(seed=3, options={"episode": 1})
    env.step(np.array([0.1, 0.0]))
    yield env
    env.close()


@pytest.mark.parametrize(("seed", "options", "word"), [
    (None, [1, 2], "options must be a dict"), (None, {"episode": 1.7}, "options['episode'] 1.7"),
    (None, {"episode": -1}, "options['episode'] -1"), (None, {"episode": True}, "options['episode'] True"),
    (None, {"episode": 10**400}, "options['episode']"), (None, {"epsiode": 1}, "'epsiode' is unknown"),
    (2**70, None, "seed 1180591620717411303424"), (-1, None, "seed -1"), (1.5, None, "seed 1.5"),
    ("3", None, "seed '3'"),
])
def test_a_bad_reset_is_refused_and_changes_nothing(env, seed, options, word):
    before = state_of(env)
    with pytest.raises(ValueError) as raised:
        env.reset(seed=seed, options=options)
    assert word in str(raised.value), raised.value
    assert state_of(env) == before


def test_whole_numpy_episodes_are_taken(env):
    env.reset(seed=3, options={"episode": np.int64(1)})
    assert (env.seed_value, env.index) == (3, 1)


BAD_ACTIONS = {"dict": {"v": 0.1}, "complex": [1j, 0], "huge": [10**400, 0], "text": ["0.1", "0"],
               "bools": [True, False], "complex-array": np.array([1 + 0j, 0]), "one": [0.1], "none": None,
               "nan": [0.1, math.nan], "inf": [math.inf, 0.0], "three": [0.1, 0.0, 0.0], "ragged": [[0.1], 0.0]}


def twins():
    made = [gym.make("deeptrack/Follow-v0", **ENV).unwrapped for _ in range(2)]
    for world in made:
        world.reset(seed=5, options={"episode": 2})
    return made


def assert_twins_step_alike(refused_one, untouched):
    for _ in range(2):
        a = refused_one.step(np.array([0.2, 0.1]))
        b = untouched.step(np.array([0.2, 0.1]))
        assert a[0]["image"].tobytes() == b[0]["image"].tobytes()
        assert a[0]["own_velocity"].tobytes() == b[0]["own_velocity"].tobytes() and a[1:4] == b[1:4]


def test_every_bad_action_is_refused_naming_it_and_changes_nothing():
    refused_one, untouched = twins()
    try:
        for name, action in BAD_ACTIONS.items():
            with pytest.raises(ValueError, match=r"an action is a finite \(v, w\)"):
                refused_one.step(action)
            assert state_of(refused_one) == state_of(untouched), name
        assert_twins_step_alike(refused_one, untouched)
    finally:
        for world in (refused_one, untouched):
            world.close()


NOT_A_NUMBER = st.one_of(st.text(max_size=3), st.complex_numbers(), st.none(), st.booleans(),
                         st.dictionaries(st.text(max_size=1), st.floats(), max_size=1),
                         st.sampled_from([math.nan, math.inf, -math.inf, 10**400, -(10**400)]))
NUMBER = st.floats(-1.0, 1.0)
BAD_STEP = st.one_of(
    st.tuples(NOT_A_NUMBER, NUMBER), st.tuples(NUMBER, NOT_A_NUMBER),
    st.lists(NUMBER, max_size=1), st.lists(NUMBER, min_size=3, max_size=5), NOT_A_NUMBER,
).map(lambda action: list(action) if isinstance(action, tuple) else action)


@settings(max_examples=STEP_CASES, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(action=BAD_STEP)
def test_property_a_bad_step_is_a_value_error_and_changes_nothing(env, action):
    if env.done:
        env.reset(seed=3, options={"episode": 1})
    before = state_of(env)
    with pytest.raises(ValueError, match=r"an action is a finite \(v, w\)"):
        env.step(action)
    assert state_of(env) == before
