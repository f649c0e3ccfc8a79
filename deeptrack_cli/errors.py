"""The one error type the command line turns into a one-line message and exit code 2."""

from __future__ import annotations

import contextlib
from collections.abc import Iterator

# every character str.splitlines breaks a line at
LINE_BREAKS = "\n\r\x0b\x0c\x1c\x1d\x1e\x85\u2028\u2029"


class UserInputError(ValueError):
    """Input the user can fix: the message names the problem and the fix, in one line."""


def one_line(text: object) -> str:
    """``text`` with its line breaks written as escapes (\\n, \\x0b, ...): a value quoted in a message
    (a path, a field as typed) may hold some, and the message must stay one line."""
    return "".join(repr(c)[1:-1] if c in LINE_BREAKS else c for c in str(text))


# what reading an HDF5 file that passed its format checks can still raise, when it is damaged
READ_FAULTS = (OSError, KeyError, RuntimeError, ValueError, TypeError, AttributeError, IndexError)


@contextlib.contextmanager
def damaged_file(path: object, fix: str) -> Iterator[None]:
    """A fault while reading ``path`` (an attribute garbled or missing past the format checks) as one
    UserInputError naming the file and ``fix``; a UserInputError passes as it is."""
    try:
        yield
    except UserInputError:
        raise
    except READ_FAULTS as err:
        raise UserInputError(f"{path} is damaged ({type(err).__name__}: {one_line(err)[:100]}); {fix}") from None
