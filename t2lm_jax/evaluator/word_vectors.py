"""Word vectors and part-of-speech one-hots for the evaluator's text encoder, with the official conventions.

The official vocabulary is three files in one folder (GloVe 300-d vectors restricted to the HumanML3D words):
``our_vab_data.npy`` (vectors [V, 300]), ``our_vab_words.pkl`` (list of words) and ``our_vab_idx.pkl``
(dict word → row of the vectors). The two pickles are read by a restricted unpickler (`read_pickle`) that
builds plain containers, strings, numbers and numpy arrays only: a pickle that names any other global (a
function it would call, such as ``os.system``) is refused with one line naming the file and the global, and
nothing of it runs. The official files name no global at all (protocol 3: a list and a dict of str → int).

A HumanML3D caption is a list of ``word/POS`` tokens (spaCy universal tags). One token becomes (vector,
one-hot over the 15 POS categories):
- a word in the vocabulary gets its vector; if it is one of the "very important" words below, its category is
  that VIP category whatever its tag, else the category of its tag (tags outside the 15 → OTHER);
- a word outside the vocabulary gets the vector of ``unk`` and OTHER, whatever its tag.
For the evaluator a caption becomes ``sos/OTHER`` + its first 20 tokens + ``eos/OTHER``, padded with
``unk/OTHER`` to 22 steps; sent_len counts sos and eos (3..22).
"""

from __future__ import annotations

import io
import pickle
from pathlib import Path
from typing import Mapping, Sequence

import numpy as np

from t2lm_jax.errors import T2LMError, first_line
from t2lm_jax.files import read_npy

POS_CATEGORIES = ("VERB", "NOUN", "DET", "ADP", "NUM", "AUX", "PRON", "ADJ", "ADV",
                  "Loc_VIP", "Body_VIP", "Obj_VIP", "Act_VIP", "Desc_VIP", "OTHER")
POS_INDEX = {category: index for index, category in enumerate(POS_CATEGORIES)}
OTHER_POS = "OTHER"

# The VIP word lists of the reference, checked in this order (the first list holding a word wins).
# The reference's action list names 'dance' twice; a tuple membership test makes that harmless.
VIP_WORDS: dict[str, tuple[str, ...]] = {
    "Loc_VIP": ("left", "right", "clockwise", "counterclockwise", "anticlockwise", "forward", "back",
                "backward", "up", "down", "straight", "curve"),
    "Body_VIP": ("arm", "chin", "foot", "feet", "face", "hand", "mouth", "leg", "waist", "eye", "knee",
                 "shoulder", "thigh"),
    "Obj_VIP": ("stair", "dumbbell", "chair", "window", "floor", "car", "ball", "handrail", "baseball",
                "basketball"),
    "Act_VIP": ("walk", "run", "swing", "pick", "bring", "kick", "put", "squat", "throw", "hop", "dance", "jump",
                "turn", "stumble", "dance", "stop", "sit", "lift", "lower", "raise", "wash", "stand", "kneel",
                "stroll", "rub", "bend", "balance", "flap", "jog", "shuffle", "lean", "rotate", "spin", "spread",
                "climb"),
    "Desc_VIP": ("slowly", "carefully", "fast", "careful", "slow", "quickly", "happy", "angry", "sad", "happily",
                 "angrily", "sadly"),
}

UNKNOWN_WORD = "unk"
START_TOKEN = "sos/OTHER"
END_TOKEN = "eos/OTHER"
PAD_TOKEN = "unk/OTHER"
MAX_TEXT_LEN = 20  # tokens kept per caption; the evaluator sees MAX_TEXT_LEN + 2 steps
OFFICIAL_PREFIX = "our_vab"


def pos_category(word: str, tag: str) -> str:
    """The POS category of an in-vocabulary `word` tagged `tag`: its VIP category, else the tag, else OTHER."""
    for category, words in VIP_WORDS.items():
        if word in words:
            return category
    return tag if tag in POS_INDEX else OTHER_POS


def pos_onehot(category: str) -> np.ndarray:
    """One-hot [15] float32 of a POS category (unknown names → OTHER)."""
    onehot = np.zeros(len(POS_CATEGORIES), np.float32)
    onehot[POS_INDEX.get(category, POS_INDEX[OTHER_POS])] = 1.0
    return onehot


def split_token(token: str) -> tuple[str, str]:
    """'word/POS' → (word, POS). The tag is after the last '/'; a token without '/' raises T2LMError."""
    if not isinstance(token, str) or "/" not in token:
        raise T2LMError(f"caption token {token!r} is not of the form 'word/POS'")
    word, tag = token.rsplit("/", 1)
    return word, tag


class WordVectorizer:
    """Word → vector lookup with the official POS conventions.

    Build it with `from_folder(folder)` (the official ``our_vab_*`` files) or `from_arrays(words, vectors)`.
    The vocabulary must hold ``unk`` (used for every unknown word and for padding).
    """

    def __init__(self, word_to_row: Mapping[str, int], vectors: np.ndarray, source: str = "<memory>"):
        vectors = np.asarray(vectors)
        if vectors.ndim != 2 or not np.issubdtype(vectors.dtype, np.number):
            raise T2LMError(f"word vectors {source}: expected a numeric [V, dim] array, got shape {vectors.shape} "
                            f"and dtype {vectors.dtype}")
        self.vectors = vectors.astype(np.float32)
        self.word_to_row = dict(word_to_row)
        self.source = source
        for word, row in self.word_to_row.items():
            if not isinstance(row, (int, np.integer)) or not 0 <= row < len(self.vectors):
                raise T2LMError(f"word vectors {source}: row {row!r} of word {word!r} is outside the "
                                f"{len(self.vectors)} vectors")
        if UNKNOWN_WORD not in self.word_to_row:
            raise T2LMError(f"word vectors {source}: the vocabulary has no {UNKNOWN_WORD!r} entry (needed for "
                            f"unknown words and padding)")

    @classmethod
    def from_arrays(cls, words: Sequence[str], vectors: np.ndarray, source: str = "<memory>") -> "WordVectorizer":
        """A vectorizer whose word `words[i]` has vector `vectors[i]` ([V, dim])."""
        words = list(words)
        vectors = np.asarray(vectors)
        if vectors.ndim != 2 or len(words) != len(vectors):
            raise T2LMError(f"word vectors {source}: {len(words)} words but vectors of shape {vectors.shape}")
        if len(set(words)) != len(words):
            duplicates = sorted({word for word in words if words.count(word) > 1})
            raise T2LMError(f"word vectors {source}: repeated words {duplicates[:5]}")
        return cls({word: row for row, word in enumerate(words)}, vectors, source)

    @classmethod
    def from_folder(cls, folder: Path | str, prefix: str = OFFICIAL_PREFIX) -> "WordVectorizer":
        """The official vocabulary: ``{prefix}_data.npy``, ``{prefix}_words.pkl``, ``{prefix}_idx.pkl`` in `folder`.

        As in the reference, the vocabulary is the word list; each word's row comes from the index file.
        """
        folder = Path(folder)
        data_path = folder / f"{prefix}_data.npy"
        words_path = folder / f"{prefix}_words.pkl"
        index_path = folder / f"{prefix}_idx.pkl"
        for required in (data_path, words_path, index_path):
            if not required.is_file():
                raise T2LMError(f"word-vector file {required} does not exist")
        vectors = read_npy(data_path, "word-vector file")
        words = read_pickle(words_path)
        word_to_row = read_pickle(index_path)
        if not isinstance(words, (list, tuple)) or not all(isinstance(word, str) for word in words):
            raise T2LMError(f"word-vector file {words_path}: expected a list of words")
        if not isinstance(word_to_row, Mapping):
            raise T2LMError(f"word-vector file {index_path}: expected a dict word → row")
        missing = [word for word in words if word not in word_to_row]
        if missing:
            raise T2LMError(f"word-vector file {index_path} has no row for word {missing[0]!r} of {words_path}")
        vocabulary = {word: word_to_row[word] for word in words}
        return cls(vocabulary, vectors, source=str(data_path))

    @property
    def dim(self) -> int:
        """Size of one word vector (300 officially)."""
        return int(self.vectors.shape[1])

    def __len__(self) -> int:
        return len(self.word_to_row)

    def __contains__(self, word: str) -> bool:
        return word in self.word_to_row

    def vector(self, word: str) -> np.ndarray:
        """The vector [dim] of `word`, or of 'unk' when `word` is not in the vocabulary."""
        return self.vectors[self.word_to_row.get(word, self.word_to_row[UNKNOWN_WORD])]

    def lookup(self, token: str) -> tuple[np.ndarray, np.ndarray]:
        """'word/POS' → (vector [dim] float32, POS one-hot [15] float32), the reference's ``__getitem__``."""
        word, tag = split_token(token)
        if word in self.word_to_row:
            return self.vectors[self.word_to_row[word]], pos_onehot(pos_category(word, tag))
        return self.vectors[self.word_to_row[UNKNOWN_WORD]], pos_onehot(OTHER_POS)

    __getitem__ = lookup

    def encode_caption(self, tokens: Sequence[str], max_text_len: int = MAX_TEXT_LEN
                       ) -> tuple[np.ndarray, np.ndarray, int]:
        """HumanML3D caption tokens → (word_embs [max_text_len+2, dim], pos_onehot [max_text_len+2, 15], sent_len).

        sos + the first `max_text_len` tokens + eos, padded with unk/OTHER; sent_len counts sos and eos.
        """
        if max_text_len < 1:
            raise T2LMError(f"max_text_len must be positive, got {max_text_len}")
        steps = [START_TOKEN] + list(tokens)[:max_text_len] + [END_TOKEN]
        sent_len = len(steps)
        steps = steps + [PAD_TOKEN] * (max_text_len + 2 - sent_len)
        vectors, onehots = zip(*(self.lookup(token) for token in steps))
        return np.stack(vectors).astype(np.float32), np.stack(onehots).astype(np.float32), sent_len

    def encode_captions(self, captions: Sequence[Sequence[str]], max_text_len: int = MAX_TEXT_LEN
                        ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """A batch of token lists → (word_embs [B, L, dim], pos_onehot [B, L, 15], sent_lens [B] int32), L =
        max_text_len + 2, in input order (the reference sorts batches by sent_len; the Flax evaluator need not)."""
        encoded = [self.encode_caption(tokens, max_text_len) for tokens in captions]
        if not encoded:
            steps = max_text_len + 2
            return (np.zeros((0, steps, self.dim), np.float32), np.zeros((0, steps, len(POS_CATEGORIES)), np.float32),
                    np.zeros((0,), np.int32))
        word_embs, onehots, lengths = zip(*encoded)
        return np.stack(word_embs), np.stack(onehots), np.asarray(lengths, np.int32)


# The globals a word-vector pickle may name: containers pickled by reference (protocols 0-2 spell builtins
# __builtin__), bytes of protocols 0-2 (_codecs.encode of a str, a codec of the standard library's encodings
# package), and numpy's array, dtype and scalar reconstruction (numpy 1.x writes numpy.core.*, numpy 2
# numpy._core.*). Each of them only builds data. (The official files, protocol 3, name none of them.)
ALLOWED_PICKLE_GLOBALS = frozenset({
    ("builtins", "set"), ("builtins", "frozenset"), ("__builtin__", "set"), ("__builtin__", "frozenset"),
    ("collections", "OrderedDict"), ("_codecs", "encode"),
    ("numpy", "ndarray"), ("numpy", "dtype"),
    ("numpy.core.multiarray", "_reconstruct"), ("numpy._core.multiarray", "_reconstruct"),
    ("numpy.core.multiarray", "scalar"), ("numpy._core.multiarray", "scalar"),
    ("numpy.core.numeric", "_frombuffer"), ("numpy._core.numeric", "_frombuffer"),  # protocol 5 arrays
})


class RestrictedUnpickler(pickle.Unpickler):
    """A `pickle.Unpickler` whose `find_class` resolves only ALLOWED_PICKLE_GLOBALS; any other global raises
    T2LMError naming the file (`path`) and the global, before anything of the pickle is called."""

    def __init__(self, file, path: str | Path):
        super().__init__(file)
        self.path = path

    def find_class(self, module: str, name: str):
        if (module, name) not in ALLOWED_PICKLE_GLOBALS:
            raise T2LMError(f"word-vector file {self.path} refers to the global {module}.{name}, which is not "
                            f"allowed (only plain containers, strings, numbers and numpy arrays): refused")
        if module.startswith("numpy.core."):  # numpy 2 keeps numpy.core only as a deprecated alias
            try:
                return super().find_class("numpy._core." + module.removeprefix("numpy.core."), name)
            except (ImportError, AttributeError):
                pass
        return super().find_class(module, name)


def read_pickle(path: str | Path):
    """The data in the pickle file `path`, read by `RestrictedUnpickler`; T2LMError with one line naming the file
    (and the refused global, for a pickle that names one) otherwise."""
    try:
        with open(path, "rb") as handle:
            data = handle.read()
        return RestrictedUnpickler(io.BytesIO(data), path).load()
    except T2LMError:
        raise
    except Exception as error:  # noqa: BLE001 - whatever a damaged pickle makes the unpickler raise
        raise T2LMError(f"word-vector file {path} cannot be read: {first_line(error, limit=None)}") from None
