"""Offline word vectors for the evaluator's text encoder, and their on-disk form.

The official evaluator reads 300-d GloVe vectors of the HumanML3D vocabulary (``our_vab_*`` files, see
`t2lm_jax.evaluator.word_vectors`). Without those files, the default here is MiniLM's static token embeddings: the
word vector of a word is the mean of the rows of all-MiniLM-L6-v2's word-piece embedding table
(``params["embeddings"]["word_embeddings"]["embedding"]``, [30522, 384]) over the word's WordPiece
tokenization, without special tokens and without context (no position or type embeddings, no LayerNorm,
no Transformer layers). A word the tokenizer turns into no piece at all gets the row of the tokenizer's
unknown token.

The vocabulary of a dataset is every word of its captions' ``word/POS`` tokens, plus ``sos``, ``eos`` and
``unk`` (the evaluator's start, end and padding / unknown words), sorted.

On disk a vocabulary is two files in a folder: ``words.json`` (a JSON list of V words) and ``vectors.npy``
(float32 [V, dim], row i the vector of word i).
"""

from __future__ import annotations

import functools
import json
import os
from pathlib import Path
from typing import Iterable, Sequence

import numpy as np

from t2lm_jax.errors import T2LMError
from t2lm_jax.files import read_json, read_npy
from t2lm_jax.evaluator.word_vectors import UNKNOWN_WORD, WordVectorizer, split_token
from t2lm_jax.text.encoding import token_ids

MINILM_SOURCE = "minilm"
SPECIAL_WORDS = ("sos", "eos", UNKNOWN_WORD)
WORDS_FILE = "words.json"
VECTORS_FILE = "vectors.npy"

__all__ = [
    "MINILM_SOURCE",
    "SPECIAL_WORDS",
    "WORDS_FILE",
    "VECTORS_FILE",
    "caption_vocabulary",
    "dataset_vocabulary",
    "default_minilm_encoder",
    "minilm_embedding_table",
    "minilm_static_vectors",
    "minilm_word_vectorizer",
    "word_vectorizer_for",
    "save_word_vectors",
    "load_word_vectors",
]


def caption_vocabulary(captions: Iterable[Sequence[str]]) -> list[str]:
    """Sorted unique words of `captions` (each a sequence of ``word/POS`` tokens) plus sos, eos and unk."""
    words = set(SPECIAL_WORDS)
    for tokens in captions:
        if isinstance(tokens, str):
            raise T2LMError(f"caption_vocabulary: expected token lists, got the string {tokens!r}")
        for token in tokens:
            word, _ = split_token(token)
            if word:
                words.add(word)
    return sorted(words)


def dataset_vocabulary(dataset) -> list[str]:
    """`caption_vocabulary` of every caption of every entry of a `HumanML3DDataset`."""
    return caption_vocabulary(caption.tokens for entry in dataset.entries for caption in entry.captions)


@functools.lru_cache(maxsize=1)
def default_minilm_encoder():
    """The default `MiniLMEncoder` (loaded once per process; its weights come from the PyPI package)."""
    from t2lm_jax.text.minilm import MiniLMEncoder

    return MiniLMEncoder()


def minilm_embedding_table(encoder) -> np.ndarray:
    """The word-piece embedding table [vocab_size, hidden] float32 of a MiniLM/BERT encoder's Flax params."""
    try:
        table = encoder.params["embeddings"]["word_embeddings"]["embedding"]
    except (KeyError, TypeError):
        raise T2LMError(f"{encoder!r}: its params have no embeddings/word_embeddings/embedding table") from None
    table = np.asarray(table, np.float32)
    if table.ndim != 2:
        raise T2LMError(f"{encoder!r}: word-piece embedding table has shape {table.shape}, expected [V, D]")
    return table


def minilm_static_vectors(words: Sequence[str], encoder=None) -> np.ndarray:
    """Static vectors [len(words), hidden] float32: per word, the mean of the embedding-table rows of its
    word pieces (tokenized alone, no special tokens). `encoder` defaults to `default_minilm_encoder()`."""
    if isinstance(words, str):
        raise T2LMError(f"minilm_static_vectors: expected a list of words, got the string {words!r}")
    words = list(words)
    encoder = default_minilm_encoder() if encoder is None else encoder
    table = minilm_embedding_table(encoder)
    tokenizer = encoder.tokenizer
    vectors = np.zeros((len(words), table.shape[1]), np.float32)
    if not words:
        return vectors
    pieces = token_ids(tokenizer, words, add_special_tokens=False)
    unknown_id = tokenizer.token_to_id(tokenizer.model.unk_token)
    for row, ids in enumerate(pieces):
        ids = list(ids) or [unknown_id]
        vectors[row] = table[np.asarray(ids, np.int64)].mean(axis=0, dtype=np.float64)
    return vectors


def minilm_word_vectorizer(words: Sequence[str], encoder=None) -> WordVectorizer:
    """A `WordVectorizer` of `words` (sos, eos and unk added when missing) with MiniLM static vectors."""
    words = list(dict.fromkeys(list(words) + [w for w in SPECIAL_WORDS if w not in words]))
    return WordVectorizer.from_arrays(words, minilm_static_vectors(words, encoder), source=MINILM_SOURCE)


def word_vectorizer_for(source: str, dataset=None, flag: str = "--config.words.source") -> WordVectorizer:
    """The word vectors named by `source`: ``"minilm"`` (static MiniLM vectors of `dataset`'s vocabulary,
    see `dataset_vocabulary`) or a folder holding the official ``our_vab_*`` files (GloVe). Errors name
    `flag`."""
    if not isinstance(source, str) or not source:
        raise T2LMError(f"{flag} must be {MINILM_SOURCE!r} or a folder with the our_vab_* word-vector files, "
                        f"got {source!r}")
    if source == MINILM_SOURCE:
        if dataset is None:
            raise T2LMError(f"{flag}={MINILM_SOURCE}: needs the dataset whose caption words it covers")
        return minilm_word_vectorizer(dataset_vocabulary(dataset))
    folder = Path(source)
    if not folder.is_dir():
        raise T2LMError(f"{flag}={source}: neither {MINILM_SOURCE!r} nor an existing folder (expected the "
                        f"official our_vab_data.npy / our_vab_words.pkl / our_vab_idx.pkl)")
    return WordVectorizer.from_folder(folder)


def save_word_vectors(folder: str | os.PathLike, vectorizer: WordVectorizer) -> Path:
    """Writes `vectorizer` as ``folder/words.json`` + ``folder/vectors.npy`` (one row per word, in the
    vectorizer's vocabulary order). Returns the folder."""
    folder = Path(folder)
    words = list(vectorizer.word_to_row)
    rows = np.asarray([vectorizer.word_to_row[word] for word in words], np.int64)
    vectors = np.ascontiguousarray(vectorizer.vectors[rows], np.float32)
    folder.mkdir(parents=True, exist_ok=True)
    (folder / WORDS_FILE).write_text(json.dumps(words, ensure_ascii=False) + "\n", encoding="utf-8")
    np.save(folder / VECTORS_FILE, vectors, allow_pickle=False)
    return folder


def load_word_vectors(folder: str | os.PathLike) -> WordVectorizer:
    """The `WordVectorizer` written by `save_word_vectors` to `folder`."""
    folder = Path(folder)
    words_path, vectors_path = folder / WORDS_FILE, folder / VECTORS_FILE
    for required in (words_path, vectors_path):
        if not required.is_file():
            raise T2LMError(f"word vectors {folder}: missing {required.name} ({required})")
    words = read_json(words_path, "word list", kind=list)
    if not all(isinstance(word, str) for word in words):
        raise T2LMError(f"word list {words_path}: expected a JSON list of strings")
    vectors = read_npy(vectors_path, "word vectors")
    return WordVectorizer.from_arrays(words, vectors, source=str(vectors_path))
