"""Hypothesis settings for the fuzz suite: bounded so tests/fuzz runs in about a minute on two cores.

The ``ci`` profile (the default) is derandomized, so a run is repeatable and its time known; set
DEEPTRACK_FUZZ=deep for ten times the examples from fresh random draws. Each property sets its
own ``max_examples`` (scaled by the profile); run with ``--hypothesis-show-statistics`` to see how
many cases each one tried (docs/testing.md lists them).
"""

from __future__ import annotations

import os

from hypothesis import HealthCheck, settings

SLOW_OK = [HealthCheck.too_slow, HealthCheck.function_scoped_fixture, HealthCheck.data_too_large,
           HealthCheck.filter_too_much]
settings.register_profile("ci", deadline=None, database=None, derandomize=True, suppress_health_check=SLOW_OK,
                          print_blob=True)
settings.register_profile("deep", deadline=None, database=None, suppress_health_check=SLOW_OK, print_blob=True)
settings.load_profile(os.environ.get("DEEPTRACK_FUZZ", "ci"))
