"""Frozen text backbones (MiniLM by default), their Flax BERT, and the on-disk embedding cache."""

from t2lm_jax.text.bert import (
    BertConfig,
    BertModel,
    bert_apply,
    init_bert_params,
    l2_normalize,
    load_bert_params,
    mean_pool,
)
from t2lm_jax.text.cache import CachedTextBackbone, EmbeddingCache, TextBackbone, default_cache_dir, text_key
from t2lm_jax.text.minilm import (
    MINILM_INSTALL,
    MINILM_NAME,
    MiniLMEncoder,
    TokenBatch,
    TokenOutputs,
    file_sha256,
    minilm_model_dir,
)

__all__ = [
    "BertConfig",
    "BertModel",
    "bert_apply",
    "init_bert_params",
    "l2_normalize",
    "load_bert_params",
    "mean_pool",
    "CachedTextBackbone",
    "EmbeddingCache",
    "TextBackbone",
    "default_cache_dir",
    "text_key",
    "MINILM_INSTALL",
    "MINILM_NAME",
    "MiniLMEncoder",
    "TokenBatch",
    "TokenOutputs",
    "file_sha256",
    "minilm_model_dir",
]
