"""Every random stream of the house, named once with what it draws; ``stream`` makes each generator.

A stream is ``np.random.default_rng([seed, *keys])``: the run's seed, then the episode (a
position, an epoch), then the keys of who draws (a ``use``) and what for (a ``purpose``):
continuous episode k of `track --seed s` plans from ``stream(s, k, BENCHMARK, PLAN)``, a
continuous collection's room of episode k from ``stream(s, k, CONTINUOUS_COLLECTION, ROOM)``.
A draw is so the same whatever runs it, in whatever order. The seed travels once, in the spec
or config of what draws (``EpisodeDraw.seed``, ``CollectConfig.seed``, ``TrainConfig.seed``).

To add a stream: name it here with its purpose and keys no other stream of the same index has,
and draw from ``stream(seed, index, ..., NEW)``. A last key is never 0: numpy's ``SeedSequence``
pads short keys with zero words (to four 32-bit words), so ``(s, k, 0)`` is the stream ``(s, k)``.
The pins (tests/test_kind_pins.py, test_regression.py, test_fingerprints_continuous.py) say
whether an existing stream moved.
"""

from __future__ import annotations

import operator
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Stream:
    """The keys a stream puts after its seed and index, and what it draws."""

    keys: tuple[int, ...]
    purpose: str


# Who draws an episode: the keys after (seed, episode), so no two uses share one.
BENCHMARK = Stream((), "`track --mode continuous`'s episodes and FollowEnv's: episode k of `--seed s`")
CONTINUOUS_COLLECTION = Stream((100,), "`collect --mode continuous`'s recorded episodes: never one `track` reports")
PAIR_COLLECTION = Stream((100, 1), "`collect` pair mode's drawn rooms: never a benchmark's nor a continuous "
                                   "collection's")

# What a continuous episode's stream draws: the keys after its use's.
PLAN = Stream((), "the start placement, standoff and target motion (envs/plans.py)")
RELOCATION = Stream((1,), "where the pair is put back near a wall: apart from the plan's, so a plan never shifts")
DRIVER = Stream((2,), "a recorded episode's driver (learned follower or perturbed expert) and its perturbations")
ROOM = Stream((3,), "a drawn world's look, obstacles, starts, camera noise seed and distractors' seeds")

# The stop-and-go and pair protocols: one stream per episode or position, (seed, index).
STOP_AND_GO = Stream((), "a stop-and-go episode's placement, follower start and target commands, then its "
                         "relocations")
PAIR_POSITION = Stream((), "a stop-and-go collection position's follower spots and target commands, pair by pair")

# Training: (seed, epoch, ...).
EPOCH = Stream((), "a training epoch's order and mirror flips")
HINTS = Stream((1,), "a training epoch's target hints, then the rank: stream (seed, epoch, 1, rank)")

# Fixed streams: the seed is the stream's own.
VALIDATION_HINTS = Stream((20251,), "the held-out pairs' target hints: the same at every epoch")
FIGURE_SAMPLE = Stream((0,), "which answers a scatter figure shows: the same in every run")

# Seeds derived from a run's seed (plain integers, not generators).
TORCH_EPOCH_STEP = 100_003  # torch's seed of epoch e on rank r: seed * 100_003 + e + 7919 r
TORCH_RANK_STEP = 7919
DAGGER_ROUND_SEED = 1000  # DAgger round r records with collect seed 1000 + r: episodes no other round has
DAGGER_WORLD_STEP = 100  # ... and the i-th of several worlds with 1000 + r + 100 i

STREAMS: dict[str, Stream] = {name: value for name, value in globals().items() if isinstance(value, Stream)}


def stream_keys(*keys: int | Stream) -> list[int]:
    """The integers of ``keys``, a ``Stream`` standing for its own (anything else but a whole number: a TypeError)."""
    flat: list[int] = []
    for key in keys:
        flat.extend(key.keys if isinstance(key, Stream) else (operator.index(key),))
    return flat


def stream(seed: int | Stream, *keys: int | Stream) -> np.random.Generator:
    """The generator of stream ``(seed, *keys)``: exactly ``np.random.default_rng([seed, *keys])``."""
    return np.random.default_rng(stream_keys(seed, *keys))


def torch_seed(seed: int, epoch: int, rank: int = 0) -> int:
    """torch's seed for training epoch ``epoch`` on ``rank`` (dropout, device-side draws)."""
    return seed * TORCH_EPOCH_STEP + epoch + TORCH_RANK_STEP * rank


def dagger_seed(round_index: int, world_index: int = 0) -> int:
    """The collect seed DAgger round ``round_index`` records the ``world_index``-th world of its run with."""
    return DAGGER_ROUND_SEED + round_index + DAGGER_WORLD_STEP * world_index
