"""The one way a stage config checks its fields: ``require`` one rule after another.

Each rule states what must hold (so NaN, which fails every comparison, is refused by it),
with the message that names the option and the fix. Rules run in order and the first that
fails is the error, so a rule may rely on those before it (a divisor already checked to be
positive). ``require_finite`` comes first in every config: no float field may be NaN or infinite.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Iterable
from typing import Any

from deeptrack_cli.errors import UserInputError


def require(ok: bool, message: str) -> None:
    """Raise a UserInputError with ``message`` unless ``ok``."""
    if not ok:
        raise UserInputError(message)


def require_choice(value: Any, choices: Iterable[str], flag: str, where: str = "") -> None:
    """``value`` is one of ``choices``; ``where`` qualifies the message (e.g. ' in continuous mode')."""
    choices = tuple(choices)
    require(value in choices, f"{flag} {value!r} is unknown{where}; use one of {', '.join(choices)}")


def require_finite(config: Any) -> None:
    """Every float of ``config``'s own fields (and inside its tuples) is a finite number."""
    for f in dataclasses.fields(config):
        value = getattr(config, f.name)
        if not all(math.isfinite(x) for x in _floats(value)):
            raise UserInputError(f"--{f.name.replace('_', '-')} {value} is not a finite number; "
                                 "give a number or leave it out for the default")


def _floats(value: Any) -> Iterable[float]:
    if isinstance(value, float):
        yield value
    elif isinstance(value, tuple | list):
        for item in value:
            yield from _floats(item)


SEED_MAX = 2**63 - 1  # the largest seed every stage's generators and an HDF5 attribute can hold


def require_seeds(config: Any) -> None:
    """Every seed of ``config``'s own fields (``seed``, ``*_seed``) is a whole number from 0 to 2**63 - 1."""
    for f in dataclasses.fields(config):
        if f.name == "seed" or f.name.endswith("_seed"):
            value = getattr(config, f.name)
            ok = isinstance(value, int) and not isinstance(value, bool) and 0 <= value <= SEED_MAX
            require(ok, f"--{f.name.replace('_', '-')} {value} is not a seed; give a whole number from 0 to "
                        f"{SEED_MAX} (2**63 - 1)")
