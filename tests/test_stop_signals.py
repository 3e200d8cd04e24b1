"""Ctrl-C and SIGTERM (t2lm_jax/interrupts.py): one line, exit 130 / 143, nothing half written, no traceback —
in this process for the context's paths, in subprocesses for the hard stop and for the commands themselves
(experiments/signal_battery.py at fewer moments than its 20)."""

from __future__ import annotations

import gc
import importlib.util
import io
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path
from types import SimpleNamespace

import pytest

from t2lm_jax import interrupts
from t2lm_jax.files import MANIFEST, staged_folder
from t2lm_jax.interrupts import StopSignals

REPO = Path(__file__).resolve().parents[1]


def test_a_signal_raises_in_the_main_thread_and_the_context_reports_it():
    stream = io.StringIO()
    reached = []
    with StopSignals("t2lm demo", stream=stream) as stops:
        signal.raise_signal(signal.SIGTERM)
        reached.append("after the signal")
    assert reached == [] and stops.exit_code == 143
    assert stream.getvalue() == "t2lm demo: interrupted by SIGTERM; nothing written\n"
    with StopSignals("t2lm demo", stream=stream) as stops:  # a clean run after it: exit code 0, no line
        pass
    assert stops.exit_code == 0 and stream.getvalue().count("\n") == 1


def test_an_output_being_written_is_removed_and_the_previous_one_kept(tmp_path):
    out = tmp_path / "out"
    with staged_folder(out) as staging:
        (staging / "old.txt").write_text("the previous output")
    stream = io.StringIO()
    with StopSignals("t2lm demo", stream=stream) as stops:
        with staged_folder(out, overwrite=True) as staging:
            (staging / "new.txt").write_text("half")
            signal.raise_signal(signal.SIGINT)
            (staging / "more.txt").write_text("never")
    assert stops.exit_code == 130 and "nothing written" in stream.getvalue()
    assert sorted(p.name for p in out.iterdir()) == [MANIFEST, "old.txt"]
    assert [p.name for p in tmp_path.iterdir()] == ["out"]  # no staging folder beside it


def test_a_signal_during_the_commit_lets_it_finish_and_names_what_was_kept(tmp_path):
    out = tmp_path / "out"
    stream = io.StringIO()
    with StopSignals("t2lm demo", stream=stream) as stops:
        with interrupts.deferred():
            with staged_folder(out) as staging:
                (staging / "motion.txt").write_text("complete")
            signal.raise_signal(signal.SIGINT)  # recorded, raised when the deferred block ends
            (tmp_path / "inside.txt").write_text("the block finishes")
        (tmp_path / "after.txt").write_text("never")
    assert stops.exit_code == 130
    assert stream.getvalue() == f"t2lm demo: interrupted by SIGINT; kept {out} (complete)\n"
    assert (out / "motion.txt").read_text() == "complete" and (tmp_path / "inside.txt").exists()
    assert not (tmp_path / "after.txt").exists()


def _signal_inside_a_garbage_collection_callback(grace: float) -> tuple[StopSignals, str, float]:
    """Raises SIGINT from a gc callback inside a stop context (where Python drops the handler's exception) and
    waits up to 20 s for it to be raised again; returns the context, the line it printed and the seconds the
    main thread ran on after the signal."""
    fired, armed = [], []

    def callback(phase, info):
        # armed inside the context only: an automatic collection before it would raise a real KeyboardInterrupt
        if phase == "start" and armed and not fired:
            fired.append(time.monotonic())
            signal.raise_signal(signal.SIGINT)  # the handler raises here, where Python drops the exception

    stream = io.StringIO()
    gc.callbacks.append(callback)
    try:
        with StopSignals("t2lm demo", grace=grace, stream=stream) as stops:
            armed.append(True)
            gc.collect()
            deadline = time.monotonic() + 20
            while time.monotonic() < deadline:
                time.sleep(0.01)
    finally:
        gc.callbacks.remove(callback)
    assert fired
    return stops, stream.getvalue(), time.monotonic() - fired[0]


def test_a_signal_dropped_inside_a_garbage_collection_callback_is_raised_again(capsys):
    stops, line, ran_on = _signal_inside_a_garbage_collection_callback(grace=5.0)
    assert stops.exit_code == 130
    assert ran_on < 5.0, ran_on  # raised again by the watchdog, long before its grace (or the 20 s loop) ran out
    assert "Exception ignored" not in capsys.readouterr().err
    assert line == "t2lm demo: interrupted by SIGINT; nothing written\n"


def test_a_watchdog_scheduled_late_still_raises_a_dropped_signal_again(monkeypatch):
    """On a busy machine the watchdog thread may first run again after its grace has passed: the main thread
    that dropped the signal in a callback is not stuck, so it gets the interrupt again instead of the hard
    stop (which would end the process)."""
    hard_stops = []
    monkeypatch.setattr(StopSignals, "_stop_now", lambda self, number: hard_stops.append(number))
    calls = []

    def late_clock():  # the watchdog's clock: after its first reading it is descheduled past the grace
        calls.append(None)
        if len(calls) == 1:
            now = time.monotonic()
            time.sleep(0.3)  # meanwhile the main thread drops the interrupt and records that it did
            return now
        return time.monotonic() + 1.0

    monkeypatch.setattr(interrupts, "time", SimpleNamespace(monotonic=late_clock))
    stops, line, ran_on = _signal_inside_a_garbage_collection_callback(grace=0.5)
    assert hard_stops == [] and stops.exit_code == 130
    assert line == "t2lm demo: interrupted by SIGINT; nothing written\n" and ran_on < 10.0, ran_on


def test_a_second_signal_does_not_cut_the_clean_up_short(tmp_path):
    stream = io.StringIO()
    out = tmp_path / "out"
    cleaned = []
    with StopSignals("t2lm demo", stream=stream) as stops:
        try:
            with staged_folder(out) as staging:
                (staging / "a.txt").write_text("x")
                signal.raise_signal(signal.SIGINT)
        finally:
            signal.raise_signal(signal.SIGTERM)  # inside the clean-up: recorded only
            cleaned.append(True)
    assert cleaned and stops.exit_code == 130 and stream.getvalue().count("\n") == 1
    assert not out.exists() and list(tmp_path.iterdir()) == []


HARD_STOP_SCRIPT = textwrap.dedent('''
    import hashlib, sys
    from pathlib import Path
    from t2lm_jax.files import staged_folder
    from t2lm_jax.interrupts import StopSignals

    with StopSignals("t2lm demo") as stops:
        with staged_folder(sys.argv[1]) as staging:
            (staging / "part.txt").write_text("half")
            print("writing", flush=True)
            hashlib.pbkdf2_hmac("sha256", b"password", b"salt", 10 ** 9)  # minutes in C, no signal checks
    sys.exit(stops.exit_code)
''')


@pytest.mark.parametrize("number", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_a_main_thread_stuck_in_c_is_stopped_by_the_watchdog(tmp_path, number):
    out = tmp_path / "out"
    process = subprocess.Popen([sys.executable, "-c", HARD_STOP_SCRIPT, str(out)], cwd=REPO,
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    assert process.stdout.readline().strip() == "writing"
    time.sleep(0.2)
    sent = time.monotonic()
    process.send_signal(number)
    _, err = process.communicate(timeout=60)
    stopped_after = time.monotonic() - sent
    assert process.returncode == 128 + number, err
    assert err == f"t2lm demo: interrupted by {signal.Signals(number).name}; nothing written\n"
    assert stopped_after < 3.0, stopped_after  # grace 0.5 s; generous for a loaded CI machine
    assert list(tmp_path.iterdir()) == []  # the staging folder was removed before the exit


def _battery():
    spec = importlib.util.spec_from_file_location("signal_battery", REPO / "experiments" / "signal_battery.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # its dataclass looks its module up
    spec.loader.exec_module(module)
    return module


@pytest.mark.parametrize("command", ["generate", "edit", "render", "prepare"])
def test_commands_stop_cleanly_at_spread_moments(tmp_path, command):
    records, durations = _battery().battery([command], moments=4, work=tmp_path, limit=3.0, timed_runs=1)
    assert len(records) == 4
    problems = [(r["moment"], r["signal"], r["problems"]) for r in records if r["problems"]]
    assert not problems, (durations, problems)
    stopped = [r for r in records if r["exit"] in (130, 143)]
    assert stopped, records  # at least the early moments were interrupted, not finished
    assert all(r["output"] == "absent" or "kept" in r["line"] for r in stopped), records
