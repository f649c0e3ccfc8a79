"""The one error type the command line turns into a one-line message and exit code 2."""


class UserInputError(ValueError):
    """Input the user can fix: the message names the problem and the fix, in one line."""
