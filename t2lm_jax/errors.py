"""The one exception type for errors a user can cause (bad files, flags or values)."""


class T2LMError(ValueError):
    """A user-facing error. The message names the offending file, flag or value.

    The CLI turns it into one line on stderr and exit code 2.
    """
