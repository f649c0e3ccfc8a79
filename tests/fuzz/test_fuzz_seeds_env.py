"""Seeds and the environment's arguments drawn at random (issue 43, points 6 and 7).

A seed is a whole number from 0 to 2**63 - 1 in every config and in the environment; anything
else (negative, too large, a float, a bool, text, None where a seed is required) is one
`UserInputError` line naming the option, or a `ValueError` from the environment. The
environment's keywords (`gym.make`) and `reset`'s options, drawn of any kind, either build and
reset a working environment or are one `ValueError` line naming the keyword; a refused reset
leaves the environment as it was.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from hypothesis import event, given, settings
from hypothesis import strategies as st

import deeptrack_cli  # noqa: F401  (importing the package registers deeptrack/Follow-v0)
from deeptrack_cli.configs.baseline import BaselineConfig
from deeptrack_cli.configs.checks import SEED_MAX
from deeptrack_cli.configs.collect import CollectConfig
from deeptrack_cli.configs.reproduce import ReproduceConfig
from deeptrack_cli.configs.track import TrackConfig
from deeptrack_cli.configs.train import CVConfig, DaggerConfig, SplitConfig, TrainConfig
from deeptrack_cli.errors import UserInputError
from tests import test_api_total
from tests.fuzz.strategies import FLOATS, TEXT, examples
from tests.test_api_total import ENV, state_of

CONFIGS = {  # config -> its seed fields, each with the option that sets it
    CollectConfig: {"seed": "--seed"}, TrainConfig: {"seed": "--seed"}, SplitConfig: {"seed": "--seed"},
    CVConfig: {"split_seed": "--split-seed"}, TrackConfig: {"seed": "--seed"},
    BaselineConfig: {"split_seed": "--split-seed"}, ReproduceConfig: {"split_seed": "--split-seed"},
    DaggerConfig: {"eval_seed": "--eval-seed"},
}
WHOLE = st.one_of(st.integers(0, SEED_MAX), st.sampled_from([0, 1, SEED_MAX]))
NOT_A_SEED = st.one_of(st.integers(max_value=-1), st.integers(min_value=SEED_MAX + 1), st.sampled_from(
    [-1, SEED_MAX + 1, 2**64, 10**400]), FLOATS, st.booleans(), TEXT, st.just(None), st.just([1]))
SEEDS = st.one_of(WHOLE, WHOLE.map(np.int64), NOT_A_SEED)


def is_seed(value) -> bool:
    return isinstance(value, int | np.integer) and not isinstance(value, bool) and 0 <= int(value) <= SEED_MAX


@settings(max_examples=examples(200))
@given(config=st.sampled_from(list(CONFIGS)), choice=st.data(), seed=SEEDS)
def test_a_config_takes_a_seed_in_range_and_refuses_anything_else(config, choice, seed):
    field = choice.draw(st.sampled_from(sorted(CONFIGS[config])))
    event("a seed" if is_seed(seed) else "not a seed")
    if is_seed(seed):
        made = config(**{field: seed})
        assert getattr(made, field) == int(seed) and type(getattr(made, field)) is int
        return
    with pytest.raises(UserInputError) as refused:
        config(**{field: seed})
    text = str(refused.value)
    assert CONFIGS[config][field] in text and "\n" not in text, text


ANY = st.one_of(FLOATS, st.integers(-(2**70), 2**70), TEXT, st.booleans(), st.none(), st.lists(FLOATS, max_size=3),
                st.just({"a": 1}), st.complex_numbers(max_magnitude=10))
GOOD = {"seconds": [1.0, 3], "camera_hz": [5, 10], "image_size": ["64x48", "80x60"], "seed": [0, 7],
        "world": ["empty", "single"], "start_distance": [(1.0, 1.5), [1.2, 1.4]], "scenario": ["uniform", "circle"],
        "standoff": [1.0, 1.2]}  # values that build, so the property also reaches a working environment
MAKE_KEYWORDS = tuple(GOOD)


@st.composite
def keyword_values(draw) -> tuple[str, object]:
    keyword = draw(st.sampled_from(MAKE_KEYWORDS))
    good = draw(st.booleans())  # half the cases a value that builds, half one of any kind
    return keyword, draw(st.sampled_from(GOOD[keyword]) if good else ANY)


@settings(max_examples=examples(40))
@given(keyword_value=keyword_values())
def test_make_builds_a_working_environment_or_names_the_bad_keyword(keyword_value):
    keyword, value = keyword_value
    try:
        env = gym.make("deeptrack/Follow-v0", **{**ENV, keyword: value})
    except ValueError as refused:
        event("refused")
        text = str(refused)
        assert (keyword in text or keyword.replace("_", "-") in text) and len(text.splitlines()) == 1, text
        return
    event("built")
    try:
        observation, _ = env.reset(seed=0)
        assert env.observation_space.contains(observation)
    finally:
        env.close()


env = test_api_total.env  # the module fixture test_api_total's reset tests start from, shared

OPTIONS = st.one_of(st.none(), st.builds(lambda k: {"episode": k}, st.integers(0, 5)), ANY,
                    st.dictionaries(st.sampled_from(["episode", "epsiode", "target", 1]), ANY, max_size=2),
                    st.builds(lambda k: {"episode": k}, st.one_of(st.integers(-3, 10**6), FLOATS, st.booleans())))


@settings(max_examples=examples(60))
@given(seed=st.one_of(st.none(), WHOLE, SEEDS), options=OPTIONS)
def test_a_reset_with_any_seed_and_options_works_or_changes_nothing(env, seed, options):
    before = state_of(env)
    try:
        env.reset(seed=seed, options=options)
    except ValueError as refused:
        event("refused")
        assert len(str(refused).splitlines()) == 1, refused
        assert state_of(env) == before
        return
    event("reset")
    assert seed is None or is_seed(seed)
    env.reset(seed=3, options={"episode": 1})  # back to the state the next example starts from
    env.step(np.array([0.1, 0.0]))
