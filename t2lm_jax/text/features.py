"""What the text-to-code model reads of a sentence: the pooled embedding and, optionally, the token states.

`TextFeatures(embedding [B, text_dim], tokens [B, L, token_dim] | None, token_mask [B, L] bool | None)` is a
pytree (a NamedTuple), so it passes through `jax.jit` and `lax.scan` like an array. A model configured with
`text_tokens = L > 0` attends to the first L token states of the frozen backbone (its last hidden layer,
[CLS] and [SEP] included, longer sentences truncated); with L = 0 it reads the pooled embedding only (the
paper's design) and `tokens` / `token_mask` are None.

`text_features(backbone, texts, max_tokens)` computes them: the embedding through `backbone.embed` (the on-disk
cache when the backbone has one), the token states through `backbone.encode_tokens`.
"""

from __future__ import annotations

from typing import Any, NamedTuple, Sequence

import numpy as np

from t2lm_jax.errors import T2LMError

__all__ = ["TextFeatures", "text_features", "fixed_length_tokens", "select_rows", "pad_rows"]


class TextFeatures(NamedTuple):
    """embedding float [B, text_dim]; tokens float [B, L, token_dim] and token_mask bool [B, L] (or None)."""

    embedding: Any
    tokens: Any = None
    token_mask: Any = None

    @property
    def batch_size(self) -> int:
        return int(np.shape(self.embedding)[0])


def fixed_length_tokens(hidden: np.ndarray, mask: np.ndarray, length: int) -> tuple[np.ndarray, np.ndarray]:
    """Token states [N, L', H] and mask [N, L'] cut or zero-padded to exactly `length` tokens."""
    hidden, mask = np.asarray(hidden), np.asarray(mask).astype(bool)
    if hidden.ndim != 3 or mask.shape != hidden.shape[:2]:
        raise T2LMError(f"token states {hidden.shape} and mask {mask.shape} do not match")
    count, current, width = hidden.shape
    if current >= length:
        hidden, mask = hidden[:, :length], mask[:, :length]
    else:
        hidden = np.concatenate([hidden, np.zeros((count, length - current, width), hidden.dtype)], axis=1)
        mask = np.concatenate([mask, np.zeros((count, length - current), bool)], axis=1)
    hidden = np.where(mask[..., None], hidden, 0).astype(np.float32)
    return hidden, mask


def text_features(backbone, texts: Sequence[str], max_tokens: int = 0, batch_size: int = 64) -> TextFeatures:
    """TextFeatures of `texts` (numpy, float32): pooled embeddings, plus the first `max_tokens` token states
    when max_tokens > 0. A text that occurs several times is run through the backbone once (a long stream
    repeats its sentences; the rows of a repeat are copies of its first occurrence)."""
    texts = list(texts)
    if not texts:
        raise T2LMError("no texts to embed")
    distinct = list(dict.fromkeys(texts))
    if len(distinct) < len(texts):
        row_of = {text: row for row, text in enumerate(distinct)}
        features = text_features(backbone, distinct, max_tokens, batch_size)
        return select_rows(features, np.array([row_of[text] for text in texts]))
    embedding = np.asarray(backbone.embed(texts, batch_size=batch_size), np.float32)
    if not max_tokens:
        return TextFeatures(embedding)
    if not hasattr(backbone, "encode_tokens"):
        raise T2LMError(f"text backbone {getattr(backbone, 'name', backbone)!r} gives no token states; the model "
                        f"needs {max_tokens} of them per sentence")
    outputs = backbone.encode_tokens(texts, batch_size=batch_size)
    tokens, mask = fixed_length_tokens(outputs.hidden_states, outputs.attention_mask, int(max_tokens))
    return TextFeatures(embedding, tokens, mask)


def select_rows(features: TextFeatures, rows) -> TextFeatures:
    """The features of rows `rows` (an index array) of every present field."""
    return TextFeatures(*(None if field is None else np.asarray(field)[rows] for field in features))


def pad_rows(features: TextFeatures, rows: int) -> TextFeatures:
    """The features with their last row repeated until there are `rows` rows (fixed batch shapes)."""
    count = features.batch_size
    if not 1 <= count <= rows:
        raise T2LMError(f"cannot pad {count} rows of text features to {rows}")
    index = np.minimum(np.arange(rows), count - 1)
    return select_rows(features, index)
