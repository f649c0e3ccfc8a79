"""Scenario files, class files and 'v, w' lines: any text is parsed or refused with one UserInputError."""

from __future__ import annotations

import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from deeptrack_cli.domain.classes import load_class_file, validate_table
from deeptrack_cli.domain.vw_lines import parse_vw_lines
from deeptrack_cli.envs.commands import load_scenario_file
from deeptrack_cli.envs.motion import load_motion_file
from deeptrack_cli.errors import UserInputError
from tests.fuzz.strategies import FLOATS, TEXT, examples, number_lines

V_RANGE, W_RANGE = (0.0, 0.5), (-0.3, 0.3)
JSON_ROWS = st.recursive(st.one_of(FLOATS, st.integers(), TEXT, st.none(), st.booleans()),
                         lambda inner: st.lists(inner, max_size=4), max_leaves=12).map(
    lambda value: json.dumps(value) if not isinstance(value, str) else "[" + value)


def file_content(columns: int) -> st.SearchStrategy[bytes]:
    return st.one_of(number_lines(columns).map(lambda text: text.encode("utf-8")), st.binary(max_size=200),
                     TEXT.map(lambda text: text.encode("utf-16")))


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    return tmp_path_factory.mktemp("text_files")


@settings(max_examples=examples(300))
@given(text=number_lines(2))
def test_vw_lines_are_parsed_or_refused(text):
    try:
        rows = parse_vw_lines("table.txt", "class file", text)
    except UserInputError as err:
        assert "table.txt" in str(err) and "\n" not in str(err)
        return
    assert rows.ndim == 2 and rows.shape[1] == 2 and np.isfinite(rows).all()


@settings(max_examples=examples(200))
@given(content=file_content(2))
def test_scenario_files_are_read_or_refused(content, folder):
    path = folder / "scenario.txt"
    path.write_bytes(content)
    try:
        rows = load_scenario_file(path, V_RANGE, W_RANGE)
    except UserInputError as err:
        assert str(path) in str(err) and "\n" not in str(err)
        return
    assert len(rows) >= 1 and np.isfinite(rows).all()
    assert (rows[:, 0] >= V_RANGE[0]).all() and (rows[:, 0] <= V_RANGE[1]).all()
    assert (np.abs(rows[:, 1]) <= W_RANGE[1]).all()


@settings(max_examples=examples(200))
@given(content=file_content(3))
def test_timed_scenario_files_are_read_or_refused(content, folder):
    path = folder / "motion.txt"
    path.write_bytes(content)
    try:
        motion = load_motion_file(path, V_RANGE, W_RANGE)
    except UserInputError as err:
        assert str(path) in str(err) and "\n" not in str(err)
        return
    times = np.asarray(motion.starts)
    assert times[0] == 0 and (np.diff(times) > 0).all()


@settings(max_examples=examples(250))
@given(content=st.one_of(file_content(2), JSON_ROWS.map(str.encode)))
def test_class_files_are_read_or_refused(content, folder):
    path = folder / "classes.txt"
    path.write_bytes(content)
    try:
        table = validate_table(load_class_file(path), V_RANGE, W_RANGE, source=str(path))
    except UserInputError as err:
        assert "\n" not in str(err)
        return
    assert table.shape[1] == 2 and len(table) >= 2 and np.isfinite(table).all()
