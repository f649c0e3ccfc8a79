"""Typer options built from a stage's config dataclass: each option is declared once, as a field.

The field's comment is the option's help text and the field's default is the default shown.
Every command also takes ``--config FILE`` (a stage config as JSON, or a run folder's
``config.json``): the file replays that run and options given on the command line override it.
Options a user did not give stay None here, so a file's values are never overwritten by a
default.
"""

from __future__ import annotations

import dataclasses
import functools
import inspect
import io
import re
import tokenize
import types
import typing
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import typer

from deeptrack_cli.cli.common import user_errors
from deeptrack_cli.configs.loader import config_from_dict, read_config_file
from deeptrack_cli.errors import UserInputError

CONFIG_HELP = "A JSON config or a run folder's config.json to replay; options given here override it."


@dataclass(frozen=True)
class FieldOption:
    """One config field as a command-line option."""

    path: tuple[str, ...]  # field names from the stage config down, e.g. ("train", "epochs")
    kind: Any  # the field's type
    help: str
    flags: tuple[str, ...]

    @property
    def param(self) -> str:
        return "_".join(self.path)


def field_comments(cls: type) -> dict[str, str]:
    """Field name -> its comment: the one on its line, after any comment lines directly above it."""
    source = inspect.getsource(cls)
    comments: dict[str, str] = {}
    above: list[str] = []
    lines = {}
    for token in tokenize.generate_tokens(io.StringIO(source).readline):
        if token.type == tokenize.COMMENT:
            lines[token.start[0]] = token.string.lstrip("#").strip()
    for number, line in enumerate(source.splitlines(), start=1):
        stripped = line.strip()
        if stripped.startswith("#"):
            above.append(lines.get(number, ""))
            continue
        match = re.match(r"\s+(\w+)\s*:", line)
        if match and not stripped.startswith(("def ", "@", '"')):
            text = " ".join(filter(None, [*above, lines.get(number, "")]))
            comments.setdefault(match.group(1), text)
        above = []
    return comments


def _strip_none(kind: Any) -> Any:
    if isinstance(kind, types.UnionType) or typing.get_origin(kind) is typing.Union:
        args = [a for a in typing.get_args(kind) if a is not type(None)]
        return args[0] if len(args) == 1 else kind
    return kind


def _cli_type(kind: Any) -> Any:
    """What Typer parses: scalars as they are, tuples as comma-separated text."""
    kind = _strip_none(kind)
    return str if typing.get_origin(kind) is tuple else kind


def _show(value: Any) -> str:
    if isinstance(value, tuple):
        return ",".join(str(v) for v in value) or "none"
    return "none" if value is None else str(value)


def field_options(cls: type, prefix: tuple[str, ...] = (), skip: tuple[str, ...] = (),
                  flags: dict[str, tuple[str, ...]] | None = None) -> list[FieldOption]:
    """Options for the scalar and tuple fields of ``cls`` (nested dataclasses are left to --config)."""
    flags = flags or {}
    comments, hints, defaults = field_comments(cls), typing.get_type_hints(cls), cls()
    options = []
    for f in dataclasses.fields(cls):
        dotted = ".".join((*prefix, f.name))
        kind = hints[f.name]
        if dotted in skip or dataclasses.is_dataclass(_strip_none(kind)):
            continue
        name = "--" + f.name.replace("_", "-")
        flag = flags.get(dotted, (name,))
        if _strip_none(kind) is bool:
            flag = (f"{flag[0]}/--no-{flag[0][2:]}", *flag[1:])
        shown = _show(getattr(defaults, f.name))
        help_text = (comments.get(f.name) or f.name.replace("_", " ")) + rf" \[default: {shown}]"
        options.append(FieldOption((*prefix, f.name), kind, help_text, flag))
    return options


def parse_tuple(text: str, kind: Any, flag: str) -> tuple:
    """'1, 1.5,2' -> (1.0, 1.5, 2.0) for a tuple[float, ...] field, checked against a fixed length."""
    args = typing.get_args(_strip_none(kind))
    item = args[0] if args else str
    parts = [p.strip() for p in text.split(",") if p.strip()]
    try:
        values = tuple(item(p) for p in parts)
    except ValueError:
        raise UserInputError(f"{flag} {text!r}: expected comma-separated {item.__name__} values") from None
    if args and args[-1] is not Ellipsis and len(values) != len(args):
        raise UserInputError(f"{flag} {text!r}: expected {len(args)} comma-separated values, e.g. 0,0.5")
    return values


def _set(tree: dict, path: tuple[str, ...], value: Any) -> None:
    for key in path[:-1]:
        tree = tree.setdefault(key, {})
    tree[path[-1]] = value


def merge(base: dict, changes: dict) -> dict:
    """``base`` with ``changes`` laid over it, nested dicts merged key by key."""
    out = dict(base)
    for key, value in changes.items():
        out[key] = merge(out.get(key, {}), value) if isinstance(value, dict) and isinstance(out.get(key), dict) \
            else value
    return out


@dataclass
class ConfigSource:
    """The config a command runs with: the class defaults, then --config FILE, then the options given."""

    cls: type
    from_file: dict[str, Any]
    given: dict[str, Any]

    def build(self, **changes: Any) -> Any:
        """The config; ``changes`` (a command's own derived values) override everything."""
        data = merge(merge(self.from_file, self.given), changes)
        return config_from_dict(self.cls, data, source="options")


def config_command(cls: type, section: str, options: list[FieldOption]) -> Callable[[Callable], Callable]:
    """Give ``command(source: ConfigSource, **own)`` the options of ``cls`` and ``--config``.

    The command's own parameters (Typer options it declares itself) keep their places first.
    """

    def decorate(command: Callable) -> Callable:
        own = [p for name, p in inspect.signature(command).parameters.items() if name != "source"]
        own_hints = {k: v for k, v in typing.get_type_hints(command).items() if k not in ("source", "return")}
        generated = [
            inspect.Parameter(o.param, inspect.Parameter.KEYWORD_ONLY, annotation=_cli_type(o.kind) | None,
                              default=typer.Option(None, *o.flags, help=o.help, show_default=False))
            for o in options
        ]
        config_param = inspect.Parameter(
            "config_file", inspect.Parameter.KEYWORD_ONLY, annotation=Path | None,
            default=typer.Option(None, "--config", help=CONFIG_HELP, show_default=False))

        @functools.wraps(command)
        def wrapper(**kwargs: Any) -> Any:
            config_file = kwargs.pop("config_file")
            given: dict[str, Any] = {}
            with user_errors():
                for o in options:
                    value = kwargs.pop(o.param)
                    if value is None:
                        continue
                    if typing.get_origin(_strip_none(o.kind)) is tuple:
                        value = parse_tuple(value, o.kind, o.flags[0].split("/")[0])
                    _set(given, o.path, value)
                from_file = read_config_file(config_file, cls, section) if config_file else {}
            return command(source=ConfigSource(cls, from_file, given), **kwargs)

        params = [p.replace(kind=inspect.Parameter.KEYWORD_ONLY) for p in own] + generated + [config_param]
        wrapper.__signature__ = inspect.Signature(params)
        wrapper.__annotations__ = {**own_hints, **{p.name: p.annotation for p in generated + [config_param]}}
        del wrapper.__wrapped__
        return wrapper

    return decorate
