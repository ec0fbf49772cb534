"""The one exception type for mistakes a user can make (bad task, key, file...)."""


class LapWarpError(Exception):
    """Raised with a message that says what was wrong and what is valid.

    The command-line front ends print it without a traceback and exit non-zero.
    """
