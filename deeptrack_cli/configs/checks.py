"""The one way a stage config checks its fields: ``require`` one rule after another.

Each rule states what must hold (so NaN, which fails every comparison, is refused by it),
with the message that names the option and the fix. Rules run in order and the first that
fails is the error, so a rule may rely on those before it (a divisor already checked to be
positive). ``require_finite`` comes first in every config: no float field may be NaN or infinite.
"""

from __future__ import annotations

import dataclasses
import math
import numbers
import types
import typing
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
            ok = isinstance(value, numbers.Integral) and not isinstance(value, bool) and 0 <= value <= SEED_MAX
            require(ok, f"--{f.name.replace('_', '-')} {value} is not a seed; give a whole number from 0 to "
                        f"{SEED_MAX} (2**63 - 1)")
            if type(value) is not int:  # a numpy integer: stored as the plain int JSON and HDF5 take
                object.__setattr__(config, f.name, int(value))


def kind_problem(value: Any, hint: Any) -> str | None:
    """What ``value`` should be to fit the type ``hint`` (a config field's: bool, int, float, str,
    tuples of these, ``| None``), or None when it fits; any other hint is left to its own checks.

    A bool is no number, a whole number is a float where a float is asked for, and a float must be
    finite (one too large for a float, 10**400, is not)."""
    args = typing.get_args(hint)
    if typing.get_origin(hint) in (typing.Union, types.UnionType):
        if value is None and type(None) in args:
            return None
        problems = [kind_problem(value, arg) for arg in args if arg is not type(None)]
        return None if any(p is None for p in problems) else " or ".join(p for p in problems if p)
    if hint is bool:
        return None if isinstance(value, bool) else "true or false"
    if hint is int:
        return None if isinstance(value, numbers.Integral) and not isinstance(value, bool) else "a whole number"
    if hint is float:
        if isinstance(value, bool) or not isinstance(value, numbers.Real):
            return "a finite number"
        try:
            return None if math.isfinite(float(value)) else "a finite number"
        except OverflowError:
            return "a finite number"
    if hint is str:
        return None if isinstance(value, str) else "a string"
    if typing.get_origin(hint) is tuple:
        if not isinstance(value, tuple | list):
            return _tuple_wanted(args)
        each = (args[0],) * len(value) if len(args) == 2 and args[1] is Ellipsis else args
        if len(value) != len(each) or any(kind_problem(item, arg) for item, arg in zip(value, each, strict=False)):
            return _tuple_wanted(args)
    return None


def _tuple_wanted(args: tuple) -> str:
    if len(args) == 2 and args[1] is Ellipsis:
        return f"a list of {_plural(args[0])}"
    return f"{len(args)} {_plural(args[0])}" if len(set(args)) == 1 else f"a list of {len(args)} values"


def _plural(hint: Any) -> str:
    names = {bool: "true/false values", int: "whole numbers", float: "finite numbers", str: "strings"}
    return names.get(hint, "values")
