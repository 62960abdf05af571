"""Errors that reach the user: each says which value was wrong and what was expected."""


class UsageError(ValueError):
    """Bad input from the user (a parameter, a file); the CLI prints it on one line, exit 2."""


class FMUError(RuntimeError):
    """The FMU answered an FMI call with an error status; the message is the FMU's own log."""


def counted(count: int, noun: str) -> str:
    """'1 angle', '3 angles': a count in a message, with the noun's plural where it needs one."""
    return f"{count} {noun}" if count == 1 else f"{count} {noun}s"
