"""VQ-VAE paper config on this machine: parameter count and train-step time at batch B x 64 frames.

    python3 experiments/bench/vqvae_step.py [--batch 128] [--steps 3] [--config paper] [--reference]

Random normalised features (the step cost does not depend on the data); one compile step, then the
mean of `--steps` timed steps of the jitted, donated update. `--reference` also times, in the same run, an
eager PyTorch step of the same network in T2M-GPT's layout (the test-only re-statement
tests/t2mgpt_reference.py; one codebook of K*C entries) with T2M-GPT's loss (smooth L1 on the features, 0.5 x
the same on the root-relative joint positions, 0.02 x commitment, EMA codebook update) and AdamW, and the
project's step with that loss's terms only (`--config.loss.joints=0 --config.loss.velocity=0`).
"""

from __future__ import annotations

import argparse

import jax
import numpy as np
from step_timing import matmul_ceiling_gflops, time_update

from t2lm_jax.train.config_files import load_config
from t2lm_jax.train.mesh import batch_sharding, make_mesh, shard_batch
from t2lm_jax.train.state import adamw_with_warmup_step_decay, create_train_state, make_update_fn
from t2lm_jax.train.vqvae import build_vqvae, count_parameters, make_loss_fn


def jax_step(config, batch_size: int, window: int, steps: int):
    """(state, vqvae, devices, TFLOP per step, first-call seconds, timed step seconds) of the project's update."""
    vqvae = build_vqvae(config)
    mesh = make_mesh()
    optimizer = adamw_with_warmup_step_decay(config.optim.lr, 10, (), grad_clip=config.optim.grad_clip)
    state, sharding = create_train_state(vqvae.init, optimizer, jax.random.PRNGKey(0), mesh)
    dim = config.model.input_dim
    update = make_update_fn(make_loss_fn(vqvae, np.zeros(dim, np.float32), np.ones(dim, np.float32), config),
                            optimizer, mesh, sharding, batch_sharding(mesh))
    rng = np.random.default_rng(0)
    batch = {"motion": rng.normal(size=(batch_size, window, dim)).astype(np.float32)}
    state, tflop, first, times = time_update(update, state, shard_batch(batch, mesh), steps)
    return state, vqvae, mesh.size, tflop, first, times


def torch_step_times(config, batch_size: int, window: int, steps: int) -> tuple[list[float], float]:
    """(seconds of `steps` eager PyTorch train steps (after one untimed) of the same network in T2M-GPT's
    layout with T2M-GPT's loss (see the module doc), PyTorch's own float32 4096 x 4096 matmul GFLOP/s)."""
    import os
    import sys
    import time
    from pathlib import Path

    import torch
    import torch.nn.functional as F

    sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "tests"))
    from t2mgpt_reference import VQVAE

    torch.manual_seed(0)
    torch.set_num_threads(os.cpu_count() or 1)
    m, q = config.model, config.quantizer
    model = VQVAE(m.input_dim, m.width, m.code_dim, q.num_books * q.codebook_size, m.down_levels, m.depth,
                  m.dilation_growth)
    optimizer = torch.optim.AdamW(model.parameters(), lr=config.optim.lr, weight_decay=0.0)
    motion = torch.randn(batch_size, window, m.input_dim)
    joints_end = 4 + ((m.input_dim + 1) // 12 - 1) * 3

    def step() -> None:
        latents = model.encoder(motion.permute(0, 2, 1))  # [B, d, T / l]
        with torch.no_grad():
            codes = model.quantizer.codes(latents)
        quantized = model.quantizer.codebook[codes].permute(0, 2, 1)
        commitment = F.mse_loss(latents, quantized.detach())
        decoded = model.decoder(latents + (quantized - latents).detach()).permute(0, 2, 1)
        loss = (F.smooth_l1_loss(decoded, motion)
                + 0.5 * F.smooth_l1_loss(decoded[..., 4:joints_end], motion[..., 4:joints_end]) + 0.02 * commitment)
        optimizer.zero_grad()
        loss.backward()
        torch.nn.utils.clip_grad_norm_(model.parameters(), config.optim.grad_clip)
        optimizer.step()
        with torch.no_grad():  # EMA codebook update, as T2M-GPT's QuantizeEMAReset
            flat = latents.permute(0, 2, 1).reshape(-1, m.code_dim)
            onehot = F.one_hot(codes.reshape(-1), model.quantizer.codebook.shape[0]).float()
            model.quantizer.code_sum.mul_(0.99).add_(0.01 * onehot.T @ flat)
            model.quantizer.code_count.mul_(0.99).add_(0.01 * onehot.sum(0))
            model.quantizer.codebook.copy_(model.quantizer.code_sum / model.quantizer.code_count[:, None].clamp(min=1e-5))

    step()
    big = torch.randn(4096, 4096)
    big @ big
    start = time.perf_counter()
    for _ in range(3):
        big @ big
    torch_ceiling = 3 * 2.0 * 4096 ** 3 / (time.perf_counter() - start) / 1e9
    times = []
    for _ in range(steps):
        start = time.perf_counter()
        step()
        times.append(time.perf_counter() - start)
    return times, torch_ceiling


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--config", default="paper", choices=["paper", "tiny"])
    parser.add_argument("--batch", type=int, default=128)
    parser.add_argument("--window", type=int, default=64)
    parser.add_argument("--steps", type=int, default=3)
    parser.add_argument("--reference", action="store_true", help="also time the PyTorch reference step")
    args = parser.parse_args()
    config = load_config("vqvae", args.config)
    ceiling = matmul_ceiling_gflops()
    state, vqvae, devices, tflop, compile_seconds, times = jax_step(config, args.batch, args.window, args.steps)
    encoder = count_parameters(state.params["encoder"])
    decoder = count_parameters(state.params["decoder"])
    books = count_parameters(vqvae.codebooks(state.params, state.extra))
    print(f"config {args.config}: K={vqvae.quantizer.num_books} C={vqvae.quantizer.codebook_size} "
          f"d={vqvae.model.code_dim} width={vqvae.model.width}; {jax.devices()[0].platform} x{devices}")
    print(f"parameters: encoder {encoder:,} + decoder {decoder:,} + codebooks {books:,} = {encoder + decoder + books:,}")
    print(f"batch {args.batch} x {args.window} frames: first step {compile_seconds:.2f} s; "
          f"step {np.mean(times):.3f} s mean of {args.steps} ({', '.join(f'{t:.3f}' for t in times)}); "
          f"XLA cost analysis: {tflop:.2f} TFLOP per step")
    print(f"matmul ceiling (jitted float32 4096 x 4096): {ceiling:.1f} GFLOP/s; the step: "
          f"{tflop * 1e3 / np.mean(times):.1f} GFLOP/s = {100 * tflop * 1e3 / np.mean(times) / ceiling:.0f}% of it")
    if args.reference:
        del state
        light = load_config("vqvae", args.config)
        light.loss.update(joints=0.0, velocity=0.0)
        light_tflop, light_times = jax_step(light, args.batch, args.window, args.steps)[3::2]
        torch_times, torch_ceiling = torch_step_times(config, args.batch, args.window, args.steps)
        print(f"JAX, the reference's loss terms only: step {np.mean(light_times):.3f} s mean of {args.steps} "
              f"({', '.join(f'{t:.3f}' for t in light_times)})")
        print(f"PyTorch eager reference: step {np.mean(torch_times):.3f} s mean of {args.steps} "
              f"({', '.join(f'{t:.3f}' for t in torch_times)}); PyTorch's own 4096 x 4096 matmul "
              f"{torch_ceiling:.1f} GFLOP/s")
        rate = light_tflop * 1e3 / np.mean(torch_times)
        print(f"at the reference's work ({light_tflop:.2f} TFLOP, XLA's count of the same loss terms): PyTorch "
              f"{rate:.1f} GFLOP/s = {100 * rate / ceiling:.0f}% of the JAX matmul ceiling; a step 1.5x faster "
              f"than it needs {1.5 * rate:.1f} GFLOP/s = {150 * rate / ceiling:.0f}% of that ceiling")
        print(f"PyTorch / JAX: {np.mean(torch_times) / np.mean(times):.2f} (full loss), "
              f"{np.mean(torch_times) / np.mean(light_times):.2f} (the reference's loss terms)")


if __name__ == "__main__":
    main()
