"""The packaged `evaluator` config by path: `t2lm train --config=experiments/configs/evaluator.py:ARG` is `--config=evaluator:ARG`
(`t2lm_jax/configs/evaluator.py`, where its variants are written)."""

from t2lm_jax.configs.evaluator import get_config  # noqa: F401
