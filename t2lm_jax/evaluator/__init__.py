"""The Guo et al. evaluator (the text and motion encoders every paper of the field scores with) in Flax:
the modules (`model`), the import of the official PyTorch checkpoints (`convert`), word vectors and their
part-of-speech one-hots (`word_vectors`, `static_vectors`), the evaluator folder that `t2lm evaluate`
loads (`pretrained`), and its training on a dataset of your own (`training`, `t2lm train
--config=evaluator:ARG`). The metrics and protocols that use it are in `t2lm_jax.eval`."""

from t2lm_jax.evaluator.convert import convert_state_dicts, load_flax_evaluator, load_official_evaluator, save_flax_evaluator
from t2lm_jax.evaluator.model import (
    BidirectionalGRU,
    EvaluatorConfig,
    MotionEncoderBiGRUCo,
    MovementConvEncoder,
    TextEncoderBiGRUCo,
    build_modules,
    embed_motions,
    embed_texts,
    init_evaluator,
    parameter_shapes,
)
from t2lm_jax.evaluator.pretrained import Evaluator, load_evaluator, save_evaluator
from t2lm_jax.evaluator.word_vectors import POS_CATEGORIES, POS_INDEX, VIP_WORDS, WordVectorizer, pos_category, pos_onehot

__all__ = [
    "Evaluator",
    "load_evaluator",
    "save_evaluator",
    "convert_state_dicts",
    "load_flax_evaluator",
    "load_official_evaluator",
    "save_flax_evaluator",
    "BidirectionalGRU",
    "EvaluatorConfig",
    "MotionEncoderBiGRUCo",
    "MovementConvEncoder",
    "TextEncoderBiGRUCo",
    "build_modules",
    "embed_motions",
    "embed_texts",
    "init_evaluator",
    "parameter_shapes",
    "POS_CATEGORIES",
    "POS_INDEX",
    "VIP_WORDS",
    "WordVectorizer",
    "pos_category",
    "pos_onehot",
]
