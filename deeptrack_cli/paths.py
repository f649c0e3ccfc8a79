"""The one check every command's output paths go through before any work starts.

A command names its outputs (files it writes, run folders it makes) and its inputs (files it
reads); ``check_outputs`` refuses, in one line naming the option and the fix, everything that
would lose a file or fail only after the work is done: an output that is one of the inputs,
two outputs on one path, a folder where a file goes, a path under a file, a folder that is not
writable, an empty name, and an existing file where the command has ``--overwrite`` and it is
not given. Nothing is created or written here.
"""

from __future__ import annotations

import os
from collections.abc import Iterable, Mapping
from pathlib import Path

from deeptrack_cli.errors import UserInputError, one_line

PathLike = str | Path
Paths = Mapping[str, PathLike | Iterable[PathLike] | None]

# what OpenCV's imwrite (info --gallery, evaluate --gallery) chooses a writer by
IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff", ".webp")
# what matplotlib's savefig (evaluate --confusion, --scatter) chooses a format by
PLOT_SUFFIXES = (".png", ".jpg", ".jpeg", ".pdf", ".svg", ".svgz", ".eps", ".ps", ".tif", ".tiff", ".webp")
# a file name offered in the message when a folder is given where the file goes
EXAMPLES = {"--json": "figures.json", "--confusion": "confusion.png", "--scatter": "scatter.png",
            "--gallery": "gallery.png"}


def check_outputs(outputs: Paths, inputs: Paths | None = None, overwrite: bool | None = None,
                  folders: Paths | None = None, images: Iterable[str] = (), plots: Iterable[str] = ()) -> None:
    """Refuse outputs that would lose a file or fail after the work; a None value is an output not asked for.

    ``outputs``: option -> file the command writes; ``folders``: option -> folder it makes or continues
    (a run folder: whether an existing one may be reused is the command's own rule). ``inputs``: option
    (or a description such as 'the dataset being relabelled') -> file or files it reads. ``overwrite``:
    the command's ``--overwrite`` (None where it has none: an existing file is then replaced, as before).
    ``images``, ``plots``: the options in ``outputs`` written by OpenCV and by matplotlib, whose suffix
    must name a format the writer knows.
    """
    files = _named(outputs)
    dirs = _named(folders or {})
    sources = [(flag, path) for flag, path in _named(inputs or {}) if path.strip() and "\x00" not in path]
    for flag, path in files + dirs:
        if not str(path).strip():
            raise UserInputError(f"{flag} is empty; name the {'folder' if (flag, path) in dirs else 'file'} "
                                 f"to write, or leave {flag} out for the default")
        if "\x00" in str(path):
            raise UserInputError(f"{flag} {_quoted(path)!r} holds a NUL character, which no file name may; "
                                 f"choose another {flag}")
    for flag, path in files + dirs:
        for source, read in sources:
            if _same(Path(path), Path(read)):
                what = f"the file {source} reads" if source.startswith("-") else source
                raise UserInputError(f"{flag} {_quoted(path)} is {what}; writing it would destroy it: "
                                     f"choose another {flag}")
    written = files + dirs
    for k, (flag, path) in enumerate(written):
        for other, there in written[k + 1:]:
            if _same(Path(path), Path(there)):
                raise UserInputError(f"{flag} and {other} are both {_quoted(path)}; give each its own path")
            if _inside(Path(path), Path(there)):
                raise UserInputError(f"{flag} {_quoted(path)} and {other} {_quoted(there)} lie one inside the "
                                     "other; give each its own path")
    for flag, path in files:
        formats = IMAGE_SUFFIXES if flag in images else PLOT_SUFFIXES if flag in plots else ()
        _check_file(flag, Path(path), overwrite, formats)
    for flag, path in dirs:
        _check_folder(flag, Path(path))


def _check_file(flag: str, path: Path, overwrite: bool | None, formats: tuple[str, ...]) -> None:
    if path.is_dir():
        example = EXAMPLES.get(flag)
        raise UserInputError(f"{flag} {_quoted(path)} is a folder; name a file in it"
                             + (f", e.g. {_quoted(path / example)}" if example else ""))
    _check_parents(flag, path)
    if formats and path.suffix.lower() not in formats:
        raise UserInputError(f"{flag} {_quoted(path)} names no image format the writer knows; end it in "
                             f"{', '.join(formats[:-1])} or {formats[-1]}")
    if overwrite is False and path.exists():
        raise UserInputError(f"{flag} {_quoted(path)} exists; pass --overwrite to replace it or choose another {flag}")


def _check_folder(flag: str, path: Path) -> None:
    if path.exists() and not path.is_dir():
        raise UserInputError(f"{flag} {_quoted(path)} is a file, not a folder; choose another {flag}")
    if path.is_dir():
        if not os.access(path, os.W_OK | os.X_OK):
            raise UserInputError(f"{flag} {_quoted(path)}: the folder is not writable; choose another {flag}")
        return
    _check_parents(flag, path)


def _check_parents(flag: str, path: Path) -> None:
    """The nearest existing folder above ``path`` is a folder this process may write in."""
    above = next((p for p in path.absolute().parents if p.exists()), Path("."))
    if not above.is_dir():
        raise UserInputError(f"{flag} {_quoted(path)}: {_quoted(above)} is a file, not a folder; choose another {flag}")
    if not os.access(above, os.W_OK | os.X_OK):
        raise UserInputError(f"{flag} {_quoted(path)}: folder {_quoted(above)} is not writable; "
                             f"choose another {flag}")


def _named(paths: Paths) -> list[tuple[str, str]]:
    named = []
    for flag, value in paths.items():
        if value is None:
            continue
        values = [value] if isinstance(value, str | Path) else list(value)
        named += [(flag, str(v)) for v in values]
    return named


def _same(a: Path, b: Path) -> bool:
    """One path, however spelled: equal once resolved, or one file under two names (a link)."""
    try:
        if a.resolve() == b.resolve():
            return True
        return a.exists() and b.exists() and os.path.samefile(a, b)
    except (OSError, ValueError):
        return False


def _inside(a: Path, b: Path) -> bool:
    """One path below the other (a file written inside another output's folder, or into a file)."""
    try:
        a, b = a.resolve(), b.resolve()
    except (OSError, ValueError):
        return False
    return a in b.parents or b in a.parents


def _quoted(path: object) -> str:
    return one_line(path)
