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
from deeptrack_cli.planning.config import DETECTOR_PLANNER, PlannerConfig
from deeptrack_cli.tracking.config import DETECTOR_TRACKER, TrackerConfig

PIPELINE_KEY = "pipeline"  # a detector checkpoint's follower settings: {"planner": {...}, "tracker": {...}}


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


def pipeline_settings() -> dict[str, dict[str, Any]]:
    """The detector follower's planner and tracker settings as a detector checkpoint keeps them (``PIPELINE_KEY``)."""
    return {"planner": dataclasses.asdict(DETECTOR_PLANNER), "tracker": dataclasses.asdict(DETECTOR_TRACKER)}


def stored_pipeline(payload: dict, source: str) -> tuple[PlannerConfig, TrackerConfig]:
    """The planner and the tracker a detector checkpoint's follower runs with: the ones it keeps, else the
    detector follower's defaults (``DETECTOR_PLANNER``, ``DETECTOR_TRACKER``); a stored setting of another
    name or out of range is refused in one line naming ``source``."""
    stored = payload.get(PIPELINE_KEY)
    if stored is None:
        return DETECTOR_PLANNER, DETECTOR_TRACKER
    if not isinstance(stored, dict) or not all(isinstance(stored.get(k, {}), dict) for k in ("planner", "tracker")):
        raise UserInputError(f"{source}: its {PIPELINE_KEY!r} settings are not {{'planner': {{...}}, 'tracker': "
                             "{...}}; it is damaged, train it again")
    configs = []
    for cls, key in ((PlannerConfig, "planner"), (TrackerConfig, "tracker")):
        values = stored.get(key, {})
        known = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(values) - known)
        if unknown:
            raise UserInputError(f"{source}: its {key} setting {unknown[0]!r} is not one this version knows; "
                                 "upgrade deeptrack or train it again")
        try:
            configs.append(cls(**values))
        except (TypeError, ValueError) as error:
            raise UserInputError(f"{source}: its stored {key} settings are refused ({error}); train it again") from None
    return configs[0], configs[1]
