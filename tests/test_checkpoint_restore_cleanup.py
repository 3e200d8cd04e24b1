"""A restore that fails half-way leaves nothing running: Orbax reads the arrays of a step concurrently on an event
loop of its own, and when one read fails the others are still in flight; their completions must not land on a
closed loop (an unraisable `RuntimeError('Event loop is closed')` printed with a traceback on stderr)."""

from __future__ import annotations

import gc
import sys
import time

import numpy as np
import pytest

from t2lm_jax.errors import T2LMError
from t2lm_jax.train import Checkpointer
from t2lm_jax.train.checkpoint import read_checkpoint

from test_faults import _damage, _loop
from test_train_machinery import _assert_trees_equal, _host, _setup

ROUNDS = 100


@pytest.fixture
def unraisable(monkeypatch):
    """Every unraisable exception of the test (`sys.unraisablehook`), as text."""
    seen: list[str] = []
    monkeypatch.setattr(sys, "unraisablehook", lambda event: seen.append(f"{event.object!r}: {event.exc_value!r}"))
    return seen


def _settle() -> None:
    """Gives late callbacks of other threads a moment, then collects what the failed restores left."""
    time.sleep(0.2)
    gc.collect()


@pytest.mark.filterwarnings("error::pytest.PytestUnraisableExceptionWarning")
def test_a_hundred_fallbacks_from_a_truncated_checkpoint_leave_no_unraisable_exception(tmp_path, unraisable):
    state, _, update, _ = _setup()
    _loop(tmp_path, 6, update, state)  # checkpoints 2, 4, 6
    with Checkpointer(tmp_path) as checkpointer:
        expected = _host(checkpointer.restore(4, state))
    _damage(tmp_path / "checkpoints" / "6", "truncated array file")
    for _ in range(ROUNDS):
        step, tree = read_checkpoint(tmp_path)  # the newest readable one: falls back from 6 to 4
        assert step == 4
        np.testing.assert_array_equal(np.asarray(tree["params"]["dense1"]["kernel"]),
                                      expected.params["dense1"]["kernel"])
        with pytest.raises(T2LMError, match="checkpoint cannot be read"):
            read_checkpoint(tmp_path, 6)
    _settle()
    assert unraisable == [], unraisable[:3]


@pytest.mark.filterwarnings("error::pytest.PytestUnraisableExceptionWarning")
def test_the_training_loop_falls_back_without_unraisable_exceptions(tmp_path, unraisable, capsys):
    """The resume path (`Checkpointer.restore` of the newest step, then the previous one) ROUNDS times, then one
    real resume through the loop that sets the damaged step aside and finishes with the uninterrupted result."""
    state, _, update, _ = _setup()
    reference = _host(_loop(tmp_path / "reference", 8, update, state))
    state, _, update, _ = _setup()  # (a run donates its state)
    _loop(tmp_path / "run", 6, update, state)
    _damage(tmp_path / "run" / "checkpoints" / "6", "truncated array file")
    template, _, _, _ = _setup(seed=3)  # shapes and shardings only
    with Checkpointer(tmp_path / "run") as checkpointer:
        step_4 = _host(checkpointer.restore(4, template))
        for _ in range(ROUNDS):
            with pytest.raises(Exception, match="zarr|OCDBT|Error"):
                checkpointer.restore(6, template)
            _assert_trees_equal(_host(checkpointer.restore(4, template)), step_4)
    fresh, _, update, _ = _setup(seed=3)  # everything must come from the checkpoint
    final = _loop(tmp_path / "run", 8, update, fresh)
    err = capsys.readouterr().err
    assert "restored step 4 from" in err and "Traceback" not in err and "Event loop is closed" not in err, err
    _assert_trees_equal(_host(final), reference, atol=1e-6)
    _settle()
    assert unraisable == [], unraisable[:3]
