"""The named random streams: their keys are the integers every pin was drawn from, and the one place a
generator is made."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from deeptrack_cli import streams
from deeptrack_cli.streams import stream, stream_keys

PACKAGE = Path(__file__).parents[1] / "deeptrack_cli"

# Every stream's keys as they were when the pins and fingerprints were made: moving one moves them.
KEYS = {
    "BENCHMARK": (), "CONTINUOUS_COLLECTION": (100,), "PAIR_COLLECTION": (100, 1),
    "PLAN": (), "RELOCATION": (1,), "DRIVER": (2,), "ROOM": (3,),
    "STOP_AND_GO": (), "PAIR_POSITION": (),
    "EPOCH": (), "HINTS": (1,),
    "VALIDATION_HINTS": (20251,), "FIGURE_SAMPLE": (0,),
}


def test_every_stream_is_named_with_its_purpose_and_its_keys():
    assert {name: s.keys for name, s in streams.STREAMS.items()} == KEYS
    assert all(s.purpose for s in streams.STREAMS.values())


def test_a_stream_is_default_rng_of_its_keys():
    for keys, wanted in [((7, 3, streams.BENCHMARK, streams.PLAN), [7, 3]),
                         ((7, 3, streams.CONTINUOUS_COLLECTION, streams.RELOCATION), [7, 3, 100, 1]),
                         ((7, 3, streams.PAIR_COLLECTION, streams.ROOM), [7, 3, 100, 1, 3]),
                         ((7, 2, streams.HINTS, 1), [7, 2, 1, 1]), ((2**63 - 1,), [2**63 - 1])]:
        assert stream_keys(*keys) == wanted
        assert np.array_equal(stream(*keys).integers(0, 2**62, 8), np.random.default_rng(wanted).integers(0, 2**62, 8))
    for seed in (0, 7, 20251, 2**40):  # a lone seed: default_rng([s]) is default_rng(s)
        assert np.array_equal(stream(seed).random(4), np.random.default_rng(seed).random(4))
    assert np.array_equal(stream(streams.VALIDATION_HINTS).random(4), np.random.default_rng(20251).random(4))


def test_derived_seeds():
    assert streams.torch_seed(5, 3, 2) == 5 * 100_003 + 3 + 7919 * 2 and streams.torch_seed(5, 3) == 500_018
    assert streams.dagger_seed(2) == 1002 and streams.dagger_seed(2, 1) == 1102


def test_no_generator_is_made_outside_the_streams_module():
    makers = ("default_rng(", "SeedSequence(", "RandomState(", "np.random.seed(")
    found = [f"{path.relative_to(PACKAGE)}: {maker}" for path in sorted(PACKAGE.rglob("*.py"))
             if path.name != "streams.py" for maker in makers if maker in path.read_text()]
    assert not found, found


def test_a_key_is_a_whole_number_or_a_stream():
    with pytest.raises(TypeError):
        stream(3, 5, (100,))
    assert stream_keys(np.int64(3), streams.ROOM) == [3, 3]
