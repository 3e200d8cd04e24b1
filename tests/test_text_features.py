"""`text_features` runs each distinct sentence through the backbone once: a stream that repeats its sentences
gets, for every repeat, the features of its first occurrence, and the distinct sentences get exactly what
they get alone."""

from __future__ import annotations

import numpy as np

from t2lm_jax.text.features import TextFeatures, text_features


class CountingBackbone:
    """A stand-in backbone: deterministic features of each text (its bytes), recording every text it is asked."""

    name = "counting"

    def __init__(self):
        self.asked: list[str] = []

    def _vector(self, text: str, size: int) -> np.ndarray:
        rng = np.random.default_rng(list(text.encode("utf-8")))
        return rng.normal(size=size).astype(np.float32)

    def embed(self, texts, batch_size=64):
        self.asked.extend(texts)
        return np.stack([self._vector(text, 6) for text in texts])

    def encode_tokens(self, texts, batch_size=64):
        from t2lm_jax.text.encoding import TokenOutputs

        self.asked.extend(texts)
        lengths = [1 + len(text) % 5 for text in texts]
        hidden = np.zeros((len(texts), 5, 4), np.float32)
        mask = np.zeros((len(texts), 5), np.int32)
        for row, (text, length) in enumerate(zip(texts, lengths)):
            hidden[row, :length] = self._vector(text + "#tokens", length * 4).reshape(length, 4)
            mask[row, :length] = 1
        return TokenOutputs(hidden, mask)


def test_repeated_sentences_are_encoded_once_and_copied():
    rng = np.random.default_rng(0)
    distinct = [f"sentence number {index}" for index in range(9)]
    texts = [distinct[i] for i in rng.integers(0, len(distinct), 70)]
    for tokens in (0, 3):
        backbone = CountingBackbone()
        features = text_features(backbone, texts, tokens)
        first_order = list(dict.fromkeys(texts))
        calls = 1 if tokens == 0 else 2
        assert backbone.asked == first_order * calls  # each distinct text once per backbone call
        alone = {text: text_features(CountingBackbone(), [text], tokens) for text in first_order}
        assert isinstance(features, TextFeatures) and features.batch_size == len(texts)
        for row, text in enumerate(texts):
            for field, expected in zip(features, alone[text]):
                if expected is None:
                    assert field is None
                else:
                    np.testing.assert_array_equal(field[row], expected[0])


def test_distinct_sentences_go_to_the_backbone_as_they_are():
    backbone = CountingBackbone()
    texts = ["b", "a", "c"]
    features = text_features(backbone, texts, 2)
    assert backbone.asked == texts * 2
    direct = CountingBackbone()
    np.testing.assert_array_equal(features.embedding, direct.embed(texts))
