"""The command reference, docs/cli.md, rendered from the Typer app itself so that it cannot drift.

Every command, its docstring and every option with its type, default and help text (the
generated options' help is the stage config field's comment, see ``options.py``).
``python -m deeptrack_cli.cli.manual > docs/cli.md`` rewrites the file; a test compares them.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

import typer

from deeptrack_cli.cli.main import app

REGENERATE = "python -m deeptrack_cli.cli.manual > docs/cli.md"

INTRO = f"""# Command reference

Generated from the `deeptrack` command itself by `{REGENERATE}`; do not edit it by hand
(`tests/test_docs.py` fails when it differs from the code). Every option of a stage is a field of
that stage's config dataclass in `deeptrack_cli/configs/`, its help text the field's comment.
Every command also takes `--config FILE` (a stage config as JSON, or a run folder's
`config.json`) and replays it, options given on the command line overriding it. What each command
does, with examples, is in [manual.md](manual.md)."""

_DEFAULT_IN_HELP = re.compile(r"\s*\\?\[default: (.*)\]\.?\s*$", re.DOTALL)


def _one_line(text: str) -> str:
    return " ".join(text.split())


def _cell(text: str) -> str:
    """Text fit for a Markdown table cell: one line, pipes escaped."""
    return _one_line(text).replace("|", "\\|")


def _help_and_default(param: Any) -> tuple[str, str]:
    """The help text without its trailing '[default: X]', and the default it names or holds."""
    help_text = (param.help or "").replace("\\[", "[")
    match = _DEFAULT_IN_HELP.search(help_text)
    default = match.group(1) if match else "none" if param.default is None else str(param.default)
    if match:
        help_text = help_text[:match.start()]
    if getattr(param, "is_bool_flag", False) and param.secondary_opts and default in ("True", "False"):
        default = (param.opts if default == "True" else param.secondary_opts)[0]
    if param.required:
        default = "required"
    return help_text, default


_TYPE_NAMES = {int: "int", float: "float", str: "str", bool: "bool", Path: "path",
               "integer": "int", "text": "str", "boolean": "bool"}


def _type_name(param: Any) -> str:
    """What the option takes, named the same whether Typer carries its own click or uses click's."""
    descriptor = getattr(param, "type_descriptor", None)
    kind = descriptor.annotation if descriptor is not None else param.type.name
    return f"<{_TYPE_NAMES.get(kind, getattr(kind, '__name__', str(kind)))}>"


def _flags(param: Any) -> str:
    names = [*param.opts, *param.secondary_opts]
    return " / ".join(f"`{name}`" for name in names)


def _option_rows(command: Any) -> list[str]:
    rows = ["| option | type | default | what it is |", "|---|---|---|---|"]
    for param in command.params:
        if param.param_type_name == "argument":
            continue
        help_text, default = _help_and_default(param)
        shown = f"`{_cell(default)}`" if default else "empty"
        rows.append(f"| {_flags(param)} | `{_type_name(param)}` | {shown} | {_cell(help_text)} |")
    return rows


def _usage(name: str, command: Any) -> str:
    arguments = [p.name.upper() for p in command.params if p.param_type_name == "argument"]
    return " ".join(["deeptrack", name, *arguments, "[OPTIONS]"])


def render_command(name: str, command: Any) -> str:
    """One command's section: usage, its docstring, its arguments and its options."""
    parts = [f"## `deeptrack {name}`", f"```\n{_usage(name, command)}\n```"]
    if command.help:
        parts.append(command.help.strip())
    for param in command.params:
        if param.param_type_name == "argument":
            help_text = getattr(param, "help", None) or "required"
            parts.append(f"`{param.name.upper()}` (`{_type_name(param)}`): {_one_line(help_text)}")
    parts.append("\n".join(_option_rows(command)))
    return "\n\n".join(parts)


def render_manual() -> str:
    """docs/cli.md: the intro, the top-level options, then every command in the order `--help` lists them."""
    group = typer.main.get_command(app)
    top = ["## `deeptrack`", (group.help or "").strip(), "\n".join(_option_rows(group))]
    sections = [INTRO, "\n\n".join(top)]
    sections += [render_command(name, command) for name, command in group.commands.items()]
    return "\n\n".join(sections) + "\n"


if __name__ == "__main__":
    print(render_manual(), end="")
