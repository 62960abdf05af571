"""Errors that reach the user: each says which value was wrong and what was expected."""


class UsageError(ValueError):
    """Bad input from the user (a parameter, a file); the CLI prints it on one line, exit 2."""


class FMUError(RuntimeError):
    """The FMU answered an FMI call with an error status; the message is the FMU's own log."""
