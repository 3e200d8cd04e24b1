"""Diagnostic: the demo VQ-VAE's encoder and decoder trained WITHOUT the quantizer (continuous latents).

    python3 experiments/continuous_autoencoder.py --data=data/starter --steps=1000 [--pose=50]

Same batches (`data.batching.vqvae_batch`, seed 0), same reconstruction loss (`t2lm_jax/configs/vqvae.py:demo`
weights), AdamW 5e-4 with 200 warm-up steps, batch 64 × 64 frames; `--pose` sets the weight of the pose term
(mean squared error of root-aligned joints). Prints the validation wrist errors of the arm families (root-aligned,
mean of both wrists, mm). It separates the quantizer from the auto-encoder and the loss as the cause of one-arm
motions decoding with both arms hanging.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import optax

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from t2lm_jax.data.batching import MotionWindows, vqvae_batch  # noqa: E402
from t2lm_jax.data.humanml3d import HumanML3DDataset  # noqa: E402
from t2lm_jax.eval.reconstruction import joint_errors  # noqa: E402
from t2lm_jax.motion.representation import features_to_joints  # noqa: E402
from t2lm_jax.train.config_files import load_config  # noqa: E402
from t2lm_jax.train.vqvae import _reconstruction, build_vqvae  # noqa: E402

ARM_FAMILIES = ("wave", "raise_arms", "punch", "clap")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--data", default="data/starter")
    parser.add_argument("--steps", type=int, default=1000)
    parser.add_argument("--pose", type=float, default=0.0, help="weight of the pose term")
    args = parser.parse_args()
    config = load_config("vqvae", "demo")
    config.loss.pose = args.pose
    train = HumanML3DDataset(args.data, split="train", normalize=True)
    windows = MotionWindows.from_dataset(train, window=64)
    vqvae = build_vqvae(config)
    params, _ = vqvae.init(jax.random.PRNGKey(0))
    params = {"encoder": params["encoder"], "decoder": params["decoder"]}
    recon = _reconstruction(vqvae, train.mean, train.std, config)
    optimizer = optax.chain(optax.clip_by_global_norm(1.0),
                            optax.adamw(optax.warmup_constant_schedule(0.0, 5e-4, 200), weight_decay=0.0))
    opt_state = optimizer.init(params)

    @jax.jit
    def update(params, opt_state, motion):
        def loss_fn(p):
            return recon(vqvae.decode_latents(p, vqvae.encode_latents(p, motion)), motion)[0]

        loss, grads = jax.value_and_grad(loss_fn)(params)
        updates, opt_state = optimizer.update(grads, opt_state, params)
        return optax.apply_updates(params, updates), opt_state, loss

    started = time.perf_counter()
    for step in range(args.steps):
        batch = vqvae_batch(windows, 0, step, 64, window=64)
        params, opt_state, loss = update(params, opt_state, jnp.asarray(batch["motion"]))
        if step % 250 == 0:
            print(f"step {step}: loss {float(loss):.4f} ({time.perf_counter() - started:.0f} s)", flush=True)
    metadata = json.loads((Path(args.data) / "metadata.json").read_text())["motions"]
    wrists: dict[str, list[float]] = {}
    for motion_id in (Path(args.data) / "val.txt").read_text().split():
        family = metadata.get(motion_id, {}).get("family")
        if family not in ARM_FAMILIES:
            continue
        raw = np.load(Path(args.data) / "new_joint_vecs" / f"{motion_id}.npy")
        raw = raw[:len(raw) // 4 * 4]
        normalized = jnp.asarray(((raw - train.mean) / train.std)[None])
        out = np.asarray(vqvae.decode_latents(params, vqvae.encode_latents(params, normalized)))[0]
        errors = joint_errors(np.asarray(features_to_joints(raw)),
                              np.asarray(features_to_joints(out * train.std + train.mean)))
        wrists.setdefault(family, []).append(errors["wrist_mm"])
    print(f"pose weight {args.pose}, {args.steps} steps, continuous latents: validation wrist error (mm) "
          + ", ".join(f"{family} {np.mean(values):.1f}" for family, values in sorted(wrists.items())))


if __name__ == "__main__":
    main()
