"""Text-to-code paper config on this machine: parameter count and train-step time at batch B.

    python3 experiments/bench/t2m_step.py [--batch 128] [--steps 3] [--config paper] [--books 2 --codebook 256]

Random codes of the longest length (49 code steps) and random unit text embeddings (384-d, MiniLM's size; the
step cost does not depend on the data); one compile step, then the mean of `--steps` timed steps of the
jitted, donated update with the stage's loss (corrupted inputs, dropout).
"""

from __future__ import annotations

import argparse

import jax
import numpy as np
from step_timing import time_update

from t2lm_jax.configs import t2m as t2m_configs
from t2lm_jax.models.text2code import init_text2code, text2code_config
from t2lm_jax.text.features import TextFeatures
from t2lm_jax.train.mesh import batch_sharding, make_mesh, shard_batch
from t2lm_jax.train.state import adamw_with_warmup_step_decay, create_train_state, make_update_fn
from t2lm_jax.train.text2code import make_loss_fn
from t2lm_jax.train.vqvae import count_parameters


def build_step(config_name: str, batch_size: int, books: int = 2, codebook: int = 256):
    """(update, state, sharded batch, Text2CodeConfig, stage config, mesh): the project's jitted, donated
    text-to-code update and a random batch of `batch_size` (see the module doc)."""
    config = t2m_configs.get_config(config_name)
    code_steps = config.data.max_frames // 4
    cfg = text2code_config(config.model, text_dim=384, num_books=books, codebook_size=codebook,
                           max_code_len=code_steps, text_tokens=config.text.tokens,
                           token_dim=384 if config.text.tokens else 0)
    mesh = make_mesh()
    optimizer = adamw_with_warmup_step_decay(config.optim.lr, 10, (), grad_clip=config.optim.grad_clip)
    state, sharding = create_train_state(lambda rng: (init_text2code(cfg, rng, batch=1)["params"], {}), optimizer,
                                         jax.random.PRNGKey(0), mesh)
    update = make_update_fn(make_loss_fn(cfg, config.corruption.prob, config.corruption.uniform), optimizer, mesh,
                            sharding, batch_sharding(mesh))
    rng = np.random.default_rng(0)
    embedding = rng.normal(size=(batch_size, 384)).astype(np.float32)
    embedding /= np.linalg.norm(embedding, axis=1, keepdims=True)
    tokens = (rng.normal(size=(batch_size, config.text.tokens, 384)).astype(np.float32),
              np.ones((batch_size, config.text.tokens), bool)) if config.text.tokens else (None, None)
    batch = {"codes": rng.integers(0, codebook, size=(batch_size, code_steps, books)).astype(np.int32),
             "lengths": np.full(batch_size, code_steps, np.int32), "text": TextFeatures(embedding, *tokens)}
    return update, state, shard_batch(batch, mesh), cfg, config, mesh


def jax_step(config_name: str, batch_size: int, steps: int, books: int = 2, codebook: int = 256):
    """(state, Text2CodeConfig, stage config, devices, TFLOP per step, first-call seconds, timed step seconds) of
    the project's text-to-code update at `batch_size` on random data (see the module doc)."""
    update, state, batch, cfg, config, mesh = build_step(config_name, batch_size, books, codebook)
    state, tflop, first, times = time_update(update, state, batch, steps)
    return state, cfg, config, mesh.size, tflop, first, times


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--config", default="paper", choices=["paper", "tiny", "demo"])
    parser.add_argument("--batch", type=int, default=128)
    parser.add_argument("--steps", type=int, default=3)
    parser.add_argument("--books", type=int, default=2)
    parser.add_argument("--codebook", type=int, default=256)
    args = parser.parse_args()
    state, cfg, config, devices, tflop, compile_seconds, times = jax_step(args.config, args.batch, args.steps,
                                                                          args.books, args.codebook)
    steps = config.data.max_frames // 4
    print(f"config {args.config}: width {cfg.width}, H1 {config.model.h1_layers} + H2 {config.model.h2_layers} layers, "
          f"K={args.books} C={args.codebook}; {jax.devices()[0].platform} x{devices}; "
          f"{count_parameters(state.params):,} parameters")
    print(f"batch {args.batch} x {steps} code steps: first step {compile_seconds:.2f} s; "
          f"step {np.mean(times):.3f} s mean of {args.steps} ({', '.join(f'{t:.3f}' for t in times)}); "
          f"XLA cost analysis: {tflop:.2f} TFLOP per step")


if __name__ == "__main__":
    main()
