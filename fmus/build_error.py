"""The one error type of the FMU build: a message a user can act on."""


class BuildError(Exception):
    """An FMU could not be built.

    The message names what was wrong and, where there is one, the file and
    line (``path:line: message``). The CLI prints it and exits non-zero,
    without a traceback.
    """
