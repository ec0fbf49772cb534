"""The exception types the command-line front ends turn into one line and an exit code."""


class LapWarpError(Exception):
    """Raised with a message that says what was wrong and what is valid.

    The command-line front ends print it without a traceback and exit non-zero.
    """


class Interrupted(Exception):
    """A run stopped by a signal; the message says what was saved. The front
    ends exit with 128 + the signal's number, as a shell does."""

    def __init__(self, message: str, signum: int):
        super().__init__(message)
        self.signum = signum

    @property
    def exit_code(self) -> int:
        return 128 + self.signum
