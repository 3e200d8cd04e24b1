"""VQ-VAE paper config on this machine: parameter count and train-step time at batch B x 64 frames.

    python3 experiments/bench/vqvae_step.py [--batch 128] [--steps 3] [--config paper]

Random normalised features (the step cost does not depend on the data); one compile step, then the
mean of `--steps` timed steps of the jitted, donated update.
"""

from __future__ import annotations

import argparse

import jax
import numpy as np
from step_timing import time_update

from t2lm_jax.train.config_files import load_config
from t2lm_jax.train.mesh import batch_sharding, make_mesh, shard_batch
from t2lm_jax.train.state import adamw_with_warmup_step_decay, create_train_state, make_update_fn
from t2lm_jax.train.vqvae import build_vqvae, count_parameters, make_loss_fn


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--config", default="paper", choices=["paper", "tiny"])
    parser.add_argument("--batch", type=int, default=128)
    parser.add_argument("--window", type=int, default=64)
    parser.add_argument("--steps", type=int, default=3)
    args = parser.parse_args()
    config = load_config("vqvae", args.config)
    vqvae = build_vqvae(config)
    mesh = make_mesh()
    optimizer = adamw_with_warmup_step_decay(config.optim.lr, 10, (), grad_clip=config.optim.grad_clip)
    state, sharding = create_train_state(vqvae.init, optimizer, jax.random.PRNGKey(0), mesh)
    dim = config.model.input_dim
    update = make_update_fn(make_loss_fn(vqvae, np.zeros(dim, np.float32), np.ones(dim, np.float32), config),
                            optimizer, mesh, sharding, batch_sharding(mesh))
    rng = np.random.default_rng(0)
    batch = {"motion": rng.normal(size=(args.batch, args.window, dim)).astype(np.float32)}
    state, tflop, compile_seconds, times = time_update(update, state, shard_batch(batch, mesh), args.steps)
    encoder = count_parameters(state.params["encoder"])
    decoder = count_parameters(state.params["decoder"])
    books = count_parameters(vqvae.codebooks(state.params, state.extra))
    print(f"config {args.config}: K={vqvae.quantizer.num_books} C={vqvae.quantizer.codebook_size} "
          f"d={vqvae.model.code_dim} width={vqvae.model.width}; {jax.devices()[0].platform} x{mesh.size}")
    print(f"parameters: encoder {encoder:,} + decoder {decoder:,} + codebooks {books:,} = {encoder + decoder + books:,}")
    print(f"batch {args.batch} x {args.window} frames: first step {compile_seconds:.2f} s; "
          f"step {np.mean(times):.3f} s mean of {args.steps} ({', '.join(f'{t:.3f}' for t in times)}); "
          f"XLA cost analysis: {tflop:.2f} TFLOP per step")


if __name__ == "__main__":
    main()
