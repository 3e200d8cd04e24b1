"""t2lm_jax: long-term 3-D human motion generation from a stream of sentences, in JAX/Flax."""

from t2lm_jax.errors import T2LMError

__all__ = ["T2LMError"]
__version__ = "0.1.0"
