"""Text files of number lines ('v, w' class tables and scenarios, 't, v, w' timed scenarios).

One parser, one set of errors. The syntax: one ``v, w`` (or ``v w``) a line; blank lines and
``#`` comments are skipped, as is a header naming the columns (``v,w``). Every fault is a
UserInputError naming the file, the line and what was expected.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path

import numpy as np

from deeptrack_cli.errors import UserInputError


def read_text_file(path: str | Path, what: str, columns: tuple[str, ...] = ("v", "w")) -> str:
    """The file's text (UTF-8), or a UserInputError when it is missing, unreadable or binary."""
    path = Path(path)
    line = "'" + ", ".join(columns) + "'"
    if not path.is_file():
        raise UserInputError(f"{what} {path} does not exist; write one {line} a line")
    try:
        data = path.read_bytes()
    except OSError as err:
        raise UserInputError(f"{what} {path} cannot be read ({err.strerror or err}); check its permissions") from None
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError:
        text = None
    if text is None or "\x00" in text:
        raise UserInputError(f"{what} {path} is not a text file (binary or not UTF-8); write one {line} a line")
    return text


def parse_vw_lines(path: str | Path, what: str, text: str | None = None,
                   check: Callable[[float, float], str | None] | None = None) -> np.ndarray:
    """The (N, 2) float64 rows of a 'v, w' file; ``text`` when already read.

    ``check(v, w)`` may return a problem with a row (e.g. outside the velocity ranges); it
    becomes the error of that line.
    """
    return parse_number_lines(path, what, ("v", "w"), text, check)


def parse_number_lines(path: str | Path, what: str, columns: tuple[str, ...], text: str | None = None,
                       check: Callable[..., str | None] | None = None) -> np.ndarray:
    """The (N, len(columns)) float64 rows of a file of comma- or space-separated numbers.

    A header line naming the columns is skipped; ``check(*row)`` may return a problem with a
    row, which becomes the error of that line.
    """
    if text is None:
        text = read_text_file(path, what, columns)
    expected = ", ".join(columns)
    headers = {",".join(columns), "".join(columns)}
    rows = []
    for number, raw in enumerate(text.splitlines(), start=1):
        line = raw.split("#", 1)[0].strip()
        if not line or line.replace(" ", "").lower() in headers:
            continue
        try:
            values = [float(x) for x in line.replace(",", " ").split()]
        except ValueError:
            values = []
        if len(values) != len(columns) or not all(math.isfinite(x) for x in values):
            raise UserInputError(f"{what} {path}, line {number}: expected '{expected}' "
                                 f"({len(columns)} finite numbers), got {line!r}")
        problem = check(*values) if check else None
        if problem:
            raise UserInputError(f"{what} {path}, line {number}: {problem}")
        rows.append(values)
    return np.asarray(rows, dtype=np.float64).reshape(-1, len(columns))
