"""Every stage config, any field values: a valid config or one UserInputError, never another exception.

Values are drawn per field from its type (numbers at their edges, NaN and infinity, any text,
the words the configs know, wrong types now and then), for a random subset of fields and of
nested configs. A config that is accepted must also replay: its stored form rebuilds it.
"""

from __future__ import annotations

import dataclasses
import json
import types
import typing

import pytest
from hypothesis import event, given, settings
from hypothesis import strategies as st

from deeptrack_cli.configs.baseline import BaselineConfig
from deeptrack_cli.configs.collect import CollectConfig
from deeptrack_cli.configs.episodes import EpisodeSettings
from deeptrack_cli.configs.loader import config_from_dict
from deeptrack_cli.configs.relabel import RelabelConfig
from deeptrack_cli.configs.reproduce import ReproduceConfig
from deeptrack_cli.configs.sim import SimConfig
from deeptrack_cli.configs.track import TrackConfig
from deeptrack_cli.configs.train import (
    CVConfig,
    DaggerConfig,
    EvaluateConfig,
    ExportConfig,
    SplitConfig,
    TrainConfig,
)
from deeptrack_cli.errors import UserInputError
from tests.fuzz.strategies import FLOATS, INTS, TEXT, WORDS, examples

STAGE_CONFIGS = [EpisodeSettings, SimConfig, TrackConfig, TrainConfig, CVConfig, SplitConfig, EvaluateConfig,
                 ExportConfig, DaggerConfig, BaselineConfig, RelabelConfig]
NESTING_CONFIGS = [CollectConfig, ReproduceConfig]
STRINGS = st.one_of(st.sampled_from(WORDS), TEXT)
ANYTHING = st.one_of(st.none(), st.booleans(), INTS, FLOATS, TEXT, st.lists(INTS, max_size=3), st.just({}))


def value_for(kind, depth: int) -> st.SearchStrategy:
    """Values for a field of type ``kind``: mostly of that type, now and then of any type."""
    return st.one_of(typed_value(kind, depth), typed_value(kind, depth), typed_value(kind, depth), ANYTHING)


def typed_value(kind, depth: int) -> st.SearchStrategy:
    origin, args = typing.get_origin(kind), typing.get_args(kind)
    if isinstance(kind, types.UnionType) or origin is typing.Union:
        return st.one_of(*(typed_value(a, depth) for a in args))
    if kind is type(None):
        return st.none()
    if kind is bool:
        return st.booleans()
    if kind is int:
        return INTS
    if kind is float:
        return st.one_of(FLOATS, INTS)
    if kind is str:
        return STRINGS
    if origin is tuple:
        if len(args) == 2 and args[1] is Ellipsis:
            return st.lists(typed_value(args[0], depth), max_size=5)
        fixed = st.tuples(*(typed_value(a, depth) for a in args)).map(list)
        return st.one_of(fixed, fixed, st.lists(typed_value(args[0], depth), max_size=4))
    if dataclasses.is_dataclass(kind):
        return fields_of(kind, depth + 1)
    raise AssertionError(f"no strategy for {kind}")


def fields_of(cls, depth: int = 0) -> st.SearchStrategy[dict]:
    """A dict of some of ``cls``'s fields (nested configs two levels deep at most)."""
    hints = typing.get_type_hints(cls)
    names = [f.name for f in dataclasses.fields(cls)
             if depth < 2 or not dataclasses.is_dataclass(hints[f.name])]
    return st.fixed_dictionaries({}, optional={name: value_for(hints[name], depth) for name in names})


@pytest.mark.parametrize("cls", STAGE_CONFIGS, ids=lambda cls: cls.__name__)
@settings(max_examples=examples(100))
@given(data=st.data())
def test_any_field_values_make_a_config_or_one_user_error(cls, data):
    check_config(cls, data)


@pytest.mark.parametrize("cls", NESTING_CONFIGS, ids=lambda cls: cls.__name__)
@settings(max_examples=examples(40))
@given(data=st.data())
def test_any_field_values_make_a_nesting_config_or_one_user_error(cls, data):
    check_config(cls, data)  # each case builds every config nested in it: fewer cases


def check_config(cls, data) -> None:
    fields = data.draw(fields_of(cls), label="fields")
    try:
        config = config_from_dict(cls, fields)
        if isinstance(config, TrainConfig):
            config.resolved()  # the preset's schedule filled in
    except UserInputError as err:
        assert str(err) and "\n" not in str(err), err
        event("refused with one UserInputError")
        return
    event("accepted")
    stored = json.loads(json.dumps(_stored(config)))
    assert _stored(config_from_dict(cls, stored)) == stored  # config.json replays the same run


def _stored(config) -> dict:
    return json.loads(json.dumps(config.to_dict() if hasattr(config, "to_dict") else dataclasses.asdict(config)))
