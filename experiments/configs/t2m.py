"""The packaged `t2m` config by path: `t2lm train --config=experiments/configs/t2m.py:ARG` is `--config=t2m:ARG`
(`t2lm_jax/configs/t2m.py`, where its variants are written)."""

from t2lm_jax.configs.t2m import get_config  # noqa: F401
