"""The evaluator's word-vector pickles are read without running code (`word_vectors.read_pickle`): plain data of
every pickle protocol loads as `pickle.load` would, a pickle whose `__reduce__` names a callable is refused with
one line naming the file and the global, and nothing of it runs."""

import os
import pickle
from collections import OrderedDict

import numpy as np
import pytest

from t2lm_jax.errors import T2LMError
from t2lm_jax.evaluator.word_vectors import WordVectorizer, read_pickle

WORDS = ["walk", "run", "wave", "jump", "unk"]


class RunsACommand:
    """Unpickled by a plain `pickle.load`, this runs `touch MARKER` (what a hostile file could do)."""

    def __init__(self, marker):
        self.marker = str(marker)

    def __reduce__(self):
        return (os.system, (f"touch {self.marker}",))


class CallsEval:
    def __reduce__(self):
        return (eval, ("1 + 1",))


@pytest.mark.parametrize("protocol", range(pickle.HIGHEST_PROTOCOL + 1))
def test_plain_data_of_every_protocol_reads_as_pickle_load_would(tmp_path, protocol):
    rng = np.random.default_rng(protocol)
    data = {"words": WORDS, "index": {word: row for row, word in enumerate(WORDS)},
            "nested": [(1, 2.5, None, True), {"a": b"bytes", "b": frozenset({3})}, {7, 8}],
            "ordered": OrderedDict(x=1), "vectors": rng.normal(size=(4, 3)).astype(np.float32),
            "scalar": np.float64(rng.normal()), "text": "naïve ✓"}
    path = tmp_path / f"data{protocol}.pkl"
    path.write_bytes(pickle.dumps(data, protocol=protocol))
    loaded = read_pickle(path)
    expected = pickle.loads(path.read_bytes())
    assert loaded.keys() == expected.keys()
    for key in data:
        if isinstance(expected[key], np.ndarray):
            np.testing.assert_array_equal(loaded[key], expected[key])
            assert loaded[key].dtype == expected[key].dtype
        else:
            assert loaded[key] == expected[key], key


@pytest.mark.parametrize("protocol", [0, 2, pickle.HIGHEST_PROTOCOL])
def test_a_pickle_that_would_run_a_command_is_refused_and_runs_nothing(tmp_path, protocol):
    marker = tmp_path / "ran"
    path = tmp_path / "our_vab_words.pkl"
    path.write_bytes(pickle.dumps(RunsACommand(marker), protocol=protocol))
    with pytest.raises(T2LMError) as caught:
        read_pickle(path)
    message = str(caught.value)
    assert str(path) in message and "system" in message and "\n" not in message
    assert not marker.exists()
    # the control: the same file, read by a plain pickle.load, does run the command
    pickle.loads(path.read_bytes())
    assert marker.exists()


def test_a_callable_inside_plain_containers_is_refused(tmp_path):
    path = tmp_path / "our_vab_idx.pkl"
    path.write_bytes(pickle.dumps({"walk": 0, "run": [1, CallsEval()]}))
    with pytest.raises(T2LMError, match="builtins.eval"):
        read_pickle(path)


def _official_folder(folder, words_payload):
    rng = np.random.default_rng(0)
    folder.mkdir()
    np.save(folder / "our_vab_data.npy", rng.normal(size=(len(WORDS), 300)).astype(np.float32))
    (folder / "our_vab_words.pkl").write_bytes(words_payload)
    (folder / "our_vab_idx.pkl").write_bytes(pickle.dumps({word: row for row, word in enumerate(WORDS)},
                                                          protocol=3))
    return folder


def test_the_official_layout_loads_and_a_hostile_words_file_is_refused(tmp_path):
    good = _official_folder(tmp_path / "good", pickle.dumps(WORDS, protocol=3))
    vectorizer = WordVectorizer.from_folder(good)
    assert sorted(vectorizer.word_to_row) == sorted(WORDS)
    marker = tmp_path / "ran"
    bad = _official_folder(tmp_path / "bad", pickle.dumps(RunsACommand(marker)))
    with pytest.raises(T2LMError, match="our_vab_words.pkl"):
        WordVectorizer.from_folder(bad)
    assert not marker.exists()

