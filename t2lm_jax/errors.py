"""The exceptions a user sees: errors they can cause, and the two ways a training run stops early."""


class T2LMError(ValueError):
    """A user-facing error. The message names the offending file, flag or value.

    The CLI turns it into one line on stderr and exit code 2.
    """


class NonFiniteError(RuntimeError):
    """Training produced a NaN or Inf (the message names the step and the metric); nothing of that state was
    saved. The CLI prints one line and exits with code 3."""

    exit_code = 3


class TrainingStopped(Exception):
    """A run was stopped by SIGINT or SIGTERM after saving its current step (`saved_step`). The CLI exits with
    128 + the signal's number (130 for SIGINT, 143 for SIGTERM), without a traceback."""

    def __init__(self, signal_number: int, saved_step: int | None, message: str):
        super().__init__(message)
        self.signal_number = signal_number
        self.saved_step = saved_step

    @property
    def exit_code(self) -> int:
        return 128 + int(self.signal_number)


def first_line(error: BaseException, limit: int | None = 200) -> str:
    """The first non-blank line of an error's message (its type name without one), cut to `limit` characters
    (None: whole): what a one-line message quotes of a library's multi-line error."""
    lines = [line.strip() for line in str(error).splitlines() if line.strip()]
    text = lines[0] if lines else type(error).__name__
    return text if limit is None or len(text) <= limit else text[: limit - 3] + "..."


def warn_line(message: str, module: str) -> None:
    """`message` as one line of RuntimeWarning, attributed to `module` (its name, not a file, so no source line
    is printed under it) at the caller's line: how derived data that cannot be read says so (the caches, a model
    folder's quality reference and caption index). The message names the file."""
    import inspect
    import warnings

    warnings.warn_explicit(message, RuntimeWarning, module, inspect.currentframe().f_back.f_lineno)
