"""The one error type the command line turns into a one-line message and exit code 2."""

# every character str.splitlines breaks a line at
LINE_BREAKS = "\n\r\x0b\x0c\x1c\x1d\x1e\x85\u2028\u2029"


class UserInputError(ValueError):
    """Input the user can fix: the message names the problem and the fix, in one line."""


def one_line(text: object) -> str:
    """``text`` with its line breaks written as escapes (\\n, \\x0b, ...): a value quoted in a message
    (a path, a field as typed) may hold some, and the message must stay one line."""
    return "".join(repr(c)[1:-1] if c in LINE_BREAKS else c for c in str(text))
