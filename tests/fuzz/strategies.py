"""Strategies the fuzz properties share: text as users type it, numbers at their edges, scale."""

from __future__ import annotations

import math
import os

from hypothesis import strategies as st

from deeptrack_cli import formats
from deeptrack_cli.configs import collect, episodes, track, train
from deeptrack_cli.configs.presets import HEAD_NAMES, PRESETS

DEEP = os.environ.get("DEEPTRACK_FUZZ", "ci") == "deep"


def examples(n: int) -> int:
    """``n`` examples in CI, ten times as many in the deep profile."""
    return n * 10 if DEEP else n


# any text a file or a shell can hold: no NUL (argv cannot carry one), no lone surrogates
TEXT = st.text(st.characters(blacklist_categories=("Cs",), blacklist_characters="\x00"), max_size=40)
POLICIES = ("copy", "expert", "follower", "follower-no-ff", "follower-unfiltered", "model", "oracle",
            "pose-feedback", "still", "visual-servo")
# the words the configs know, so drawn values get past the first check now and then
WORDS = sorted({*formats.MODES, *track.SCENARIOS, *track.CONTINUOUS_SCENARIOS, *episodes.EPISODE_SCENARIOS,
                *collect.SAMPLING_MODES, *collect.COMPRESSIONS, *formats.OLD_MODE_NAMES, *train.OPTIMIZERS,
                *train.PRECISIONS, *PRESETS, *HEAD_NAMES, *POLICIES, "160x120", "64x48", "0x0", "paper8"})
EDGE_FLOATS = st.sampled_from([0.0, -0.0, 1e-300, -1e-300, 1e300, -1e300, math.inf, -math.inf, math.nan, 0.5, -1.0])
FLOATS = st.one_of(st.floats(allow_nan=True, allow_infinity=True), EDGE_FLOATS, st.floats(-10, 10))
INTS = st.one_of(st.integers(-3, 30), st.integers(-(2 ** 70), 2 ** 70), st.sampled_from([0, 1, 2, 5, 10, 64, 4096]))


def number_text() -> st.SearchStrategy[str]:
    """A number as someone might write it (or nearly)."""
    return st.one_of(FLOATS.map(repr), FLOATS.map(str), INTS.map(str), st.sampled_from(
        ["1e", "0x10", "1_000", "--1", ".", "nan", "-inf", "1,5", "", " ", "+0.2", "٣"]))


def number_lines(columns: int) -> st.SearchStrategy[str]:
    """Files of number lines: mostly near the format (numbers, separators, comments, headers), some noise."""
    separator = st.sampled_from([", ", ",", " ", "\t", " , ", ";"])
    row = st.tuples(st.lists(number_text(), min_size=0, max_size=columns + 1), separator).map(
        lambda parts: parts[1].join(parts[0]))
    extra = st.sampled_from(["", "# a comment", "v,w", "t, v, w", "  ", "v w", "\ufeff0.1, 0.2", "0.2, 0.0 # c"])
    line = st.one_of(row, row, extra, TEXT)
    return st.lists(line, max_size=8).map("\n".join)
