"""The packaged `vqvae` config by path: `t2lm train --config=experiments/configs/vqvae.py:ARG` is `--config=vqvae:ARG`
(`t2lm_jax/configs/vqvae.py`, where its variants are written)."""

from t2lm_jax.configs.vqvae import get_config  # noqa: F401
