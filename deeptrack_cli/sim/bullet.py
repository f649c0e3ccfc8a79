"""PyBullet, imported once with its start-up banner sent to stderr, so stdout stays clean."""

from __future__ import annotations

import os
import sys


def _import_quietly():
    sys.stdout.flush()
    saved = os.dup(1)
    try:
        os.dup2(2, 1)
        import pybullet
    finally:
        sys.stdout.flush()
        os.dup2(saved, 1)
        os.close(saved)
    return pybullet


p = _import_quietly()
