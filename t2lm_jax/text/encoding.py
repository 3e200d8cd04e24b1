"""What every frozen text encoder shares: length-bucketed padding, length-sorted batches, embed / encode_tokens.

A subclass sets `params`, `dim`, `hidden_size`, `max_length`, `length_bucket`, `pad_token_id`, `model_dir`,
`model_calls`, the jitted `_sentence_fn(params, ids, mask) -> [B, dim]` and `_hidden_fn(params, ids, mask)
-> [B, L, hidden_size]`, and implements `_token_lists(texts) -> list[list[int]]` (unpadded token ids).
Padding lengths to multiples of `length_bucket` and rows to powers of two keeps compilations few.

Tokenizers are read from a Hugging Face folder's ``tokenizer.json`` by the `tokenizers` library
(`load_tokenizer`): the same ids as transformers' fast tokenizers, without importing transformers.
"""

from __future__ import annotations

import functools
import hashlib
import os
from pathlib import Path
from typing import NamedTuple, Sequence

import numpy as np

from t2lm_jax.errors import T2LMError
from t2lm_jax.text.bert import WEIGHTS_FILE


class TokenBatch(NamedTuple):
    """Padded token ids and attention mask, int32 ``[N, L]``."""

    input_ids: np.ndarray
    attention_mask: np.ndarray


class TokenOutputs(NamedTuple):
    """Token-level outputs: ``hidden_states`` float32 ``[N, L, H]`` (zero at padding), mask int32 ``[N, L]``."""

    hidden_states: np.ndarray
    attention_mask: np.ndarray


def load_tokenizer(folder: str | os.PathLike, max_length: int, what: str):
    """The `tokenizers.Tokenizer` of `folder`/tokenizer.json: no padding, truncated to `max_length` tokens
    (special tokens included), as transformers' fast tokenizer with ``truncation=True, padding=False``.
    T2LMError naming the file when it is missing or unreadable."""
    from tokenizers import Tokenizer

    path = Path(folder) / "tokenizer.json"
    if not path.is_file():
        raise T2LMError(f"{path}: missing; the {what} tokenizer is read from tokenizer.json (transformers' fast "
                        "tokenizer writes it: AutoTokenizer.from_pretrained(folder).save_pretrained(folder))")
    try:
        tokenizer = Tokenizer.from_file(str(path))
    except Exception as error:  # the Rust library raises its own exception type
        raise T2LMError(f"{path}: cannot read the {what} tokenizer ({error})") from None
    tokenizer.no_padding()
    tokenizer.enable_truncation(int(max_length))
    return tokenizer


def special_token_id(folder: str | os.PathLike, tokenizer, name: str) -> int | None:
    """The id of the special token `name` ("pad_token", "unk_token", ...) as `folder`'s tokenizer_config.json or
    special_tokens_map.json names it; None when neither names it."""
    import json

    for file in ("tokenizer_config.json", "special_tokens_map.json"):
        path = Path(folder) / file
        if not path.is_file():
            continue
        token = json.loads(path.read_text(encoding="utf-8")).get(name)
        if isinstance(token, dict):
            token = token.get("content")
        if isinstance(token, str):
            return tokenizer.token_to_id(token)
    return None


def token_ids(tokenizer, texts: Sequence[str], add_special_tokens: bool = True) -> list[list[int]]:
    """Token ids of each text (`load_tokenizer`'s truncation applies)."""
    return [list(encoding.ids) for encoding in tokenizer.encode_batch(list(texts), add_special_tokens=add_special_tokens)]


@functools.lru_cache(maxsize=16)
def _sha256_cached(path: str, size: int, mtime_ns: int) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as handle:
        for block in iter(lambda: handle.read(1 << 22), b""):
            digest.update(block)
    return digest.hexdigest()


def file_sha256(path: str | os.PathLike) -> str:
    """Hex SHA-256 of a file's bytes (memoised per path, size and modification time)."""
    stat = os.stat(path)
    return _sha256_cached(str(Path(path).resolve()), stat.st_size, stat.st_mtime_ns)


def next_multiple(value: int, multiple: int) -> int:
    return -(-value // multiple) * multiple


def batch_bucket(count: int, batch_size: int) -> int:
    """Rows a batch of `count` texts is padded to: the next power of two, at most `batch_size`."""
    return min(batch_size, 1 << max(count - 1, 0).bit_length())


class BucketedTextEncoder:
    """Shared padding, batching and encoding of the frozen text encoders (see the module docstring)."""

    _weights_hash: str | None = None

    def _token_lists(self, texts: Sequence[str]) -> list[list[int]]:  # pragma: no cover - abstract
        raise NotImplementedError

    @property
    def weights_hash(self) -> str:
        """SHA-256 of the weights file: cached embeddings are keyed by it."""
        if self._weights_hash is None:
            self._weights_hash = file_sha256(self.model_dir / WEIGHTS_FILE)
        return self._weights_hash

    def _padded_length(self, token_lists: Sequence[Sequence[int]]) -> int:
        longest = max((len(ids) for ids in token_lists), default=1)
        return min(next_multiple(longest, self.length_bucket), self.max_length)

    def _pad(self, token_lists: Sequence[Sequence[int]], length: int | None = None, rows: int | None = None):
        length = self._padded_length(token_lists) if length is None else length
        rows = len(token_lists) if rows is None else rows
        input_ids = np.full((rows, length), self.pad_token_id, np.int32)
        attention_mask = np.zeros((rows, length), np.int32)
        for row, ids in enumerate(token_lists):
            input_ids[row, : len(ids)] = ids
            attention_mask[row, : len(ids)] = 1
        return input_ids, attention_mask

    def tokenize(self, texts: Sequence[str]) -> TokenBatch:
        """Token ids and mask of ``texts``, padded (with the pad id) to the bucketed longest length."""
        return TokenBatch(*self._pad(self._token_lists(texts)))

    def _batches(self, token_lists: list[list[int]], batch_size: int):
        """Yields ``(original indices, ids, mask)``; texts sorted by length so batches pad little."""
        if batch_size < 1:
            raise T2LMError(f"batch_size={batch_size} must be ≥ 1")
        order = sorted(range(len(token_lists)), key=lambda i: -len(token_lists[i]))
        for start in range(0, len(order), batch_size):
            indices = order[start: start + batch_size]
            ids, mask = self._pad([token_lists[i] for i in indices], rows=batch_bucket(len(indices), batch_size))
            yield indices, ids, mask

    def embed(self, texts: Sequence[str], batch_size: int = 64) -> np.ndarray:
        """Text embeddings float32 ``[N, dim]`` in the order of ``texts``."""
        token_lists = self._token_lists(texts)
        out = np.zeros((len(token_lists), self.dim), np.float32)
        for indices, ids, mask in self._batches(token_lists, batch_size):
            self.model_calls += 1
            vectors = np.asarray(self._sentence_fn(self.params, ids, mask))
            out[indices] = vectors[: len(indices)]
        return out

    def encode_tokens(self, texts: Sequence[str], batch_size: int = 64) -> TokenOutputs:
        """Last hidden states (zero at padding) and mask of every text, padded to the bucketed longest length."""
        token_lists = self._token_lists(texts)
        length = self._padded_length(token_lists)
        hidden = np.zeros((len(token_lists), length, self.hidden_size), np.float32)
        mask = np.zeros((len(token_lists), length), np.int32)
        for indices, batch_ids, batch_mask in self._batches(token_lists, batch_size):
            self.model_calls += 1
            states = np.asarray(self._hidden_fn(self.params, batch_ids, batch_mask))
            width = states.shape[1]
            hidden[indices, :width] = states[: len(indices)]
            mask[indices, :width] = batch_mask[: len(indices)]
        return TokenOutputs(hidden, mask)

    def __call__(self, texts: Sequence[str], batch_size: int = 64) -> np.ndarray:
        return self.embed(texts, batch_size=batch_size)
