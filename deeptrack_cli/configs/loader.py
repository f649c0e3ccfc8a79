"""One loader for every config: nested dataclasses from their JSON form, and config files.

dacite does the walking (nested dataclasses, lists to tuples, unions with None, type checks),
so each config needs no hand-written ``from_dict``. A config file is a stage's config as JSON,
or a run folder's ``config.json``, whose section for the stage is taken.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, TypeVar

import dacite

from deeptrack_cli.errors import UserInputError, one_line

T = TypeVar("T")



def _int_as_float(value: Any) -> Any:
    """JSON writes 4.0 as 4 at times: an int (not a bool) for a float field is that float; anything
    else is left for the type check to refuse."""
    return float(value) if isinstance(value, int) and not isinstance(value, bool) else value


DACITE = dacite.Config(cast=[tuple], strict=True, type_hooks={float: _int_as_float})


def config_from_dict(cls: type[T], data: dict[str, Any], source: str = "config") -> T:
    """``cls`` built from ``data``; fields it leaves out take their defaults, unknown ones are an error."""
    if not isinstance(data, dict):
        raise UserInputError(f"{source}: expected a JSON object of {cls.__name__} fields, got {type(data).__name__}")
    upgrade = getattr(cls, "upgrade_stored", None)  # a config whose stored form changed reads its older one too
    if upgrade is not None:
        data = upgrade(data)
    try:
        return dacite.from_dict(cls, data, config=DACITE)
    except dacite.UnexpectedDataError as err:
        raise UserInputError(f"{source}: unknown field(s) {', '.join(sorted(err.keys))} for {cls.__name__}; "
                             "remove them or check their spelling") from None
    except dacite.DaciteError as err:
        raise UserInputError(f"{source}: {one_line(err)}; fix the value or leave it out for the default") from None
    except UserInputError:
        raise
    except (TypeError, ValueError, OverflowError) as err:  # a value dacite could not cast (a number for a list)
        raise UserInputError(f"{source}: a {cls.__name__} field has a value of the wrong kind ({one_line(err)}); "
                             "fix the value or leave it out for the default") from None


def read_config_file(path: str | Path, cls: type[T], section: str) -> dict[str, Any]:
    """The fields of ``cls`` in a JSON file: the file itself, or its ``section`` (a run folder's config.json)."""
    path = Path(path)
    if not path.is_file():
        raise UserInputError(f"config file {path} does not exist; pass a run folder's config.json or a JSON file")
    try:
        data = json.loads(path.read_text())
    except (ValueError, UnicodeDecodeError) as err:
        raise UserInputError(f"config file {path} is not JSON ({err}); pass a run folder's config.json") from None
    if isinstance(data, dict) and isinstance(data.get(section), dict):
        data = data[section]
    if not isinstance(data, dict):
        raise UserInputError(f"config file {path} holds no {section} config (a JSON object); pass a config.json")
    config_from_dict(cls, data, source=str(path))  # every field checked now, before any work
    return data
