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
    0 for SIGINT and 128 + 15 = 143 for SIGTERM, without a traceback."""

    def __init__(self, signal_number: int, saved_step: int | None, message: str):
        super().__init__(message)
        self.signal_number = signal_number
        self.saved_step = saved_step

    @property
    def exit_code(self) -> int:
        import signal

        return 128 + signal.SIGTERM if self.signal_number == signal.SIGTERM else 0
