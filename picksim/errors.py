"""The one error type that the command line turns into a one-line message and exit 2."""


class UsageError(Exception):
    """Bad input from the user: a wrong argument, file or data set, never a bug."""
