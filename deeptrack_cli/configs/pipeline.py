"""The settings of the pipeline's tracker and planner as a command line gives them: ``KEY=VALUE,...``.

``track --planner horizon... --tracker ...`` take a comma-separated list of a config's own
field names (``planning/config.py``'s ``PlannerConfig``, ``tracking/config.py``'s
``TrackerConfig``) with numbers; anything else is refused in one line that names the key or the
value and says what to give.
"""

from __future__ import annotations

import dataclasses
from typing import Any

from deeptrack_cli.errors import UserInputError
from deeptrack_cli.planning.config import PlannerConfig
from deeptrack_cli.tracking.config import TrackerConfig


def parse_settings(text: str, flag: str) -> dict[str, float]:
    """``'a=1,b=2.5'`` as {'a': 1, 'b': 2.5} (whole numbers stay whole); '' as {}."""
    settings: dict[str, float] = {}
    for item in (part.strip() for part in text.split(",")):
        if not item:
            continue
        key, sep, value = item.partition("=")
        if not sep or not key.strip():
            raise UserInputError(f"{flag} {item!r} is not KEY=VALUE; give e.g. {flag} first_seconds=0.5")
        try:
            number = float(value)
        except ValueError:
            raise UserInputError(f"{flag} {key.strip()}={value!r} is not a number; give a number") from None
        settings[key.strip()] = int(number) if number.is_integer() and "." not in value and "e" not in value.lower() \
            else number
    return settings


def _build(cls: type, text: str, flag: str, base: Any = None) -> Any:
    settings = parse_settings(text, flag)
    known = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(settings) - known)
    if unknown:
        raise UserInputError(f"{flag} {unknown[0]!r} is not a setting; use one of {', '.join(sorted(known))}")
    defaults = cls() if base is None else base
    typed = {key: float(value) if isinstance(getattr(defaults, key), float) else value
             for key, value in settings.items()}
    try:
        return dataclasses.replace(defaults, **typed)
    except ValueError as error:
        raise UserInputError(f"{flag}: {error}; give a value in range or leave it out for the default") from None


def planner_config(text: str, base: PlannerConfig | None = None) -> PlannerConfig:
    """``--planner``'s settings over ``base`` (the planner's defaults unless given)."""
    return _build(PlannerConfig, text, "--planner", base)


def tracker_config(text: str, base: TrackerConfig | None = None) -> TrackerConfig:
    """``--tracker``'s settings over ``base`` (the tracker's defaults unless given)."""
    return _build(TrackerConfig, text, "--tracker", base)
