"""Ctrl-C (SIGINT) and SIGTERM for the commands: stop within a second, one line, exit 130 / 143, never a
traceback, never a half-written output.

`StopSignals` (the CLI runs every command inside one) installs handlers that raise `Interrupted` in the main
thread; the output being written at that moment is removed by its own `except` path (`t2lm_jax.files` registers
every staging folder and temporary file here while it is being written: `pending`), and the context prints one
line — "interrupted by SIGINT; nothing written", or what was complete and kept — and gives the exit code.

Two things can keep a Python handler from stopping the run in time, and both are covered:
  * the main thread is inside a long C call (an XLA compilation, a NumPy kernel): Python runs handlers only
    between bytecodes. The C-level handler also writes the signal's number to a wake-up pipe
    (`signal.set_wakeup_fd`), which a watchdog thread reads at once; when the main thread has not finished
    `grace` seconds later, the watchdog removes the pending outputs itself, prints the line and ends the process
    (`os._exit`);
  * the handler ran inside a garbage-collection callback (JAX registers one), where an exception is reported
    as "Exception ignored in ..." and dropped: during the context, such reports of `Interrupted` are silenced
    and the interrupt is raised again in the main thread (`_thread.interrupt_main`).

A commit (renaming a finished output into place) runs inside `deferred()`: a signal arriving then is recorded
and the commit finishes, so an output is either absent or complete; the watchdog waits for it too.
A command that handles the signals itself (training saves its current step first: `t2lm_jax.train.loop`) runs
inside `handled_by_caller()`, and the watchdog leaves it alone.

This module imports nothing of the project: `t2lm_jax.files` and the training loop use it.
"""

from __future__ import annotations

import _thread
import contextlib
import os
import signal
import sys
import threading
import time
from pathlib import Path
from typing import Iterator

__all__ = ["Interrupted", "StopSignals", "exit_on_stop_signals", "exit_process", "deferred", "nothing_to_lose", "handled_by_caller", "pending", "note_written",
           "raise_if_interrupted", "STOP_SIGNALS"]

STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)


class Interrupted(BaseException):
    """A stop signal reached a command. A BaseException, like KeyboardInterrupt, so that library code catching
    `Exception` does not swallow it."""

    def __init__(self, signal_number: int):
        super().__init__(signal_number)
        self.signal_number = signal_number

    @property
    def exit_code(self) -> int:
        return 128 + int(self.signal_number)

    def __str__(self) -> str:
        return f"interrupted by {signal.Signals(self.signal_number).name}"


def _close_progress_bars() -> None:
    """Closes the open tqdm bars, so that the interrupt line starts a line of its own and no bar is redrawn
    after it."""
    tqdm_module = sys.modules.get("tqdm")
    for bar in list(getattr(getattr(tqdm_module, "tqdm", None), "_instances", None) or ()):
        with contextlib.suppress(Exception):
            bar.close()


def _write_line(stream, line: str) -> None:
    """`line` on `stream`, or straight to file descriptor 2 for the real stderr: a handler may run while the
    main thread is inside a write to sys.stderr, where a second buffered write would fail as reentrant."""
    if stream is None and sys.stderr is not None and sys.stderr is sys.__stderr__:
        with contextlib.suppress(Exception):
            sys.stderr.flush()
        with contextlib.suppress(OSError):
            os.write(2, (line + "\n").encode("utf-8", "replace"))
        return
    with contextlib.suppress(Exception):
        stream = stream or sys.stderr
        stream.write(line + "\n")
        stream.flush()


def exit_on_stop_signals() -> None:
    """Outside a `StopSignals` context: a stop signal ends the process at once with the one line and 128 + its
    number. The program entry points call it first thing, so that a signal while the interpreter is still
    importing the CLI (nothing is written yet) gives no traceback either, nor one while it shuts down after the
    command (the line then names what the command wrote)."""
    command = sys.argv[1] if len(sys.argv) > 1 and sys.argv[1].isidentifier() else ""
    prefix = f"t2lm {command}".rstrip()

    def stop(number, frame):
        _write_line(None, f"{prefix}: {_describe(number)}")
        os._exit(128 + int(number))

    if threading.current_thread() is threading.main_thread():
        for number in STOP_SIGNALS:
            signal.signal(number, stop)


def exit_process(code: int) -> None:
    """Ends a program run with `code` the way `sys.exit` would (non-daemon threads joined, atexit functions
    run, streams flushed) but without the interpreter's own finalisation, during which signal handlers are
    reset and a late Ctrl-C would kill the process silently with the signal: the stop handlers of
    `exit_on_stop_signals` stay in place until the end."""
    import atexit
    import logging

    exit_on_stop_signals()
    for thread in threading.enumerate():
        if thread is not threading.current_thread() and not thread.daemon:
            thread.join()
    atexit._run_exitfuncs()
    logging.shutdown()
    for stream in (sys.stdout, sys.stderr):
        with contextlib.suppress(Exception):
            stream.flush()
    os._exit(code)


class _State:
    """What the handlers, the watchdog and `files` share (one stop context at a time, in the main thread)."""

    def __init__(self):
        self.lock = threading.RLock()  # held by a commit (`deferred`) and by the watchdog's clean-up
        self.active = False
        self.signal_number: int | None = None
        self.deferred_depth = 0
        self.caller_depth = 0
        self.exit_at_once = 0
        self.pending: dict[Path, None] = {}  # outputs being written (staging folders, temporary files)
        self.written: list[Path] = []  # outputs committed while the context was active
        self.finished: list[Path] = []  # those of the last context, once it ended
        self.reported = False


_STATE = _State()
_EXIT_LOCK = threading.Lock()  # taken by whoever ends the process, never released


@contextlib.contextmanager
def pending(path: str | os.PathLike) -> Iterator[Path]:
    """Registers `path` (a staging folder or temporary file being written) for removal if the process is stopped
    by the watchdog before the block ends."""
    path = Path(path)
    with _STATE.lock:
        _STATE.pending[path] = None
    try:
        yield path
    finally:
        with _STATE.lock:
            _STATE.pending.pop(path, None)


def note_written(path: str | os.PathLike) -> None:
    """Records that the output `path` was committed complete (named in the interrupt line as kept)."""
    if _STATE.active:
        with _STATE.lock:
            _STATE.written.append(Path(path))


@contextlib.contextmanager
def deferred() -> Iterator[None]:
    """A block a stop signal does not cut short: a signal arriving inside it is recorded and raised as
    `Interrupted` when the block ends (the watchdog waits for it too)."""
    with _STATE.lock:
        _STATE.deferred_depth += 1
        try:
            yield
        finally:
            _STATE.deferred_depth -= 1
    raise_if_interrupted()


@contextlib.contextmanager
def nothing_to_lose() -> Iterator[None]:
    """A block during which nothing is being written (loading jaxlib, whose initialisation a Python exception
    would abort): a stop signal ends the process at once, from the handler or the watchdog, without raising."""
    _STATE.exit_at_once += 1
    try:
        yield
    finally:
        _STATE.exit_at_once -= 1


@contextlib.contextmanager
def handled_by_caller() -> Iterator[None]:
    """A block that installs its own stop-signal handlers (training: stop after the step, save it); the watchdog
    does not end the process while it runs."""
    _STATE.caller_depth += 1
    try:
        yield
    finally:
        _STATE.caller_depth -= 1


def raise_if_interrupted() -> None:
    """Raises `Interrupted` when a stop signal arrived during the active context (a commit point calls it, so an
    interrupt that was dropped somewhere never lets an output be committed afterwards)."""
    number = _STATE.signal_number
    if _STATE.active and number is not None and _STATE.deferred_depth == 0:
        raise Interrupted(number)


def _remove_pending() -> None:
    import shutil

    for path in list(_STATE.pending):
        if path.is_dir() and not path.is_symlink():
            shutil.rmtree(path, ignore_errors=True)
        else:
            with contextlib.suppress(OSError):
                path.unlink()
    _STATE.pending.clear()


def _describe(number: int) -> str:
    name = signal.Signals(number).name
    written = _STATE.written if _STATE.active else _STATE.finished
    if written:
        kept = ", ".join(str(path) for path in written)
        return f"interrupted by {name}; kept {kept} (complete)"
    return f"interrupted by {name}; nothing written"


class StopSignals:
    """The stop context of one command (main thread only; elsewhere it does nothing). `prefix` starts the
    line it prints ("t2lm generate"); `exit_code` is 0, or 128 + the signal's number after a stop. An
    `Interrupted` or `KeyboardInterrupt` leaving the block is reported and not propagated."""

    def __init__(self, prefix: str, grace: float = 0.5, stream=None):
        self.prefix = prefix
        self.grace = grace
        self.stream = stream
        self.exit_code = 0
        self._installed = False
        self._done = threading.Event()
        self._redeliver = False  # an Interrupted was dropped in a callback: raise it again
        self._raise_again = False

    # -- the handlers (main thread) ------------------------------------------------------------------------
    def _handle(self, number, frame) -> None:
        first = _STATE.signal_number is None
        if first:
            _STATE.signal_number = number
        again, self._raise_again = self._raise_again, False
        if _STATE.exit_at_once:
            self._stop_now(number)
        if _STATE.deferred_depth == 0 and (first or again):  # a second signal never cuts the clean-up short
            raise Interrupted(_STATE.signal_number)

    def _unraisable(self, unraisable) -> None:
        if isinstance(unraisable.exc_value, (Interrupted, KeyboardInterrupt)):
            # dropped inside a callback (garbage collection): the watchdog raises it again in the main thread
            # once the callback is over (plain assignments only here: a wait would run the handler again)
            self._redeliver = True
            return
        self._previous_unraisable(unraisable)

    # -- the watchdog (its own thread) --------------------------------------------------------------------
    def _watch(self, read_fd: int) -> None:
        while True:
            try:
                data = os.read(read_fd, 64)
            except OSError:
                return
            if not data or self._done.is_set():
                return
            numbers = [byte for byte in data if byte in STOP_SIGNALS]
            if not numbers or _STATE.caller_depth:
                continue
            deadline = time.monotonic() + (0 if _STATE.exit_at_once else self.grace)
            redelivered = 0
            while True:
                if self._redeliver and redelivered < 10:
                    # the main thread ran the handler, so it is not stuck: raise it again there and give it the
                    # grace anew (a watchdog scheduled late on a busy machine must not mistake it for stuck)
                    self._redeliver, self._raise_again = False, True
                    redelivered += 1
                    _thread.interrupt_main(_STATE.signal_number or numbers[0])
                    deadline = max(deadline, time.monotonic() + self.grace)
                if time.monotonic() >= deadline:
                    break
                if self._done.wait(0.02):
                    return
            self._stop_now(numbers[0])

    def _stop_now(self, number: int) -> None:
        with contextlib.nullcontext() if _STATE.exit_at_once else _STATE.lock:  # waits for a commit in progress
            if self._done.is_set():
                return
            _remove_pending()
            with _EXIT_LOCK:  # the handler and the watchdog may both get here: one writes the line and exits
                self._report(_STATE.signal_number or number)
                with contextlib.suppress(Exception):
                    sys.stdout.flush()
                os._exit(128 + int(_STATE.signal_number or number))

    def _report(self, number: int) -> None:
        with _STATE.lock:
            if _STATE.reported:
                return
            _STATE.reported = True
        _close_progress_bars()
        _write_line(self.stream, f"{self.prefix}: {_describe(number)}")

    # -- the context ----------------------------------------------------------------------------------------
    def __enter__(self) -> "StopSignals":
        if threading.current_thread() is not threading.main_thread():
            return self
        _STATE.active, _STATE.signal_number, _STATE.reported = True, None, False
        _STATE.written.clear()
        _STATE.finished = []
        self._previous_handlers = {number: signal.signal(number, self._handle) for number in STOP_SIGNALS}
        self._read_fd, self._write_fd = os.pipe()
        os.set_blocking(self._write_fd, False)
        self._previous_wakeup = signal.set_wakeup_fd(self._write_fd, warn_on_full_buffer=False)
        self._previous_unraisable = sys.unraisablehook
        sys.unraisablehook = self._unraisable
        self._watchdog = threading.Thread(target=self._watch, args=(self._read_fd,), name="t2lm-stop-watchdog",
                                          daemon=True)
        self._watchdog.start()
        self._installed = True
        return self

    def __exit__(self, kind, error, traceback) -> bool:
        if not self._installed:
            return False
        _STATE.deferred_depth += 1  # a signal from here on is recorded, not raised inside this clean-up
        with _STATE.lock:
            self._done.set()
        with contextlib.suppress(OSError):
            os.write(self._write_fd, b"\0")  # wakes the watchdog, which sees `_done` and returns
        self._watchdog.join(timeout=1.0)
        signal.set_wakeup_fd(self._previous_wakeup)
        for number, handler in self._previous_handlers.items():
            signal.signal(number, handler)
        sys.unraisablehook = self._previous_unraisable
        for fd in (self._read_fd, self._write_fd):
            with contextlib.suppress(OSError):
                os.close(fd)
        number = _STATE.signal_number  # after a stop signal, an error on the way out is its consequence
        if isinstance(error, Interrupted):
            number = error.signal_number
        elif isinstance(error, KeyboardInterrupt):
            number = number or signal.SIGINT
        stopped = number is not None
        if stopped:
            with _STATE.lock:
                _remove_pending()
            self._report(number)
            self.exit_code = 128 + int(number)
        _STATE.finished = list(_STATE.written)
        _STATE.active, _STATE.signal_number = False, None
        _STATE.written.clear()
        _STATE.deferred_depth -= 1
        return stopped
