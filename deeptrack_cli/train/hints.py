"""The target hint a follower network is trained on: the true place of the target, blurred as
the follower's own expectation (its filter's prediction) would be at run time.

A hint as exact as the truth would teach the network to copy it; this one is known in
``KNOWN_SHARE`` of the pairs (a follower starting a track expects nothing), and its bearing and
distance carry errors about as wide as the network's own reading, and in some pairs far wider
(a prediction that coasted through an occlusion). So the frames stay the source of the reading,
and the hint says which of two look-alikes is the one expected.
"""

from __future__ import annotations

import math

import numpy as np

from deeptrack_cli.streams import VALIDATION_HINTS, stream

KNOWN_SHARE = 0.85
WIDE_SHARE = 0.2  # of the known hints, those with the wide errors
BEARING_SD = (math.radians(2.0), math.radians(8.0))  # rad, (most, wide)
DISTANCE_LOG_SD = (0.15, 0.3)  # the distance's factor exp(N(0, sd)), (most, wide)


def simulated_hints(pose: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """(N, 3) float32 [distance m, bearing rad, known] for the true poses (N, 3) [distance, bearing, heading]."""
    count = len(pose)
    known = rng.random(count) < KNOWN_SHARE
    wide = rng.random(count) < WIDE_SHARE
    bearing = pose[:, 1] + rng.standard_normal(count) * np.where(wide, BEARING_SD[1], BEARING_SD[0])
    distance = pose[:, 0] * np.exp(rng.standard_normal(count) * np.where(wide, DISTANCE_LOG_SD[1],
                                                                           DISTANCE_LOG_SD[0]))
    hints = np.stack([distance, bearing, np.ones(count)], axis=1) * known[:, None]
    return hints.astype(np.float32)


def validation_hints(pose: np.ndarray) -> np.ndarray:
    """The held-out pairs' hints: drawn as in training, from a fixed seed."""
    return simulated_hints(pose, stream(VALIDATION_HINTS))
