"""The VQ-VAE stage: loss, validation and `train_and_evaluate(config, workdir)`.

    t2lm train --config=vqvae:tiny --workdir=W

Train batches come from `data.batching.vqvae_batch` (a pure function of seed and step: random crops,
time resampling, mirroring); the update is the shared `train.state.make_update_fn` on a data-parallel
mesh; checkpoints, logs and resumption are `train.loop.run_training`'s. Validation reports the
reconstruction loss, MPJPE (mm, recovered global joints) and per-book code usage / perplexity over
deterministic windows of the validation split. With `config.transition.num_latents` > 0 (the T2LM
transition-latents ablation) training decodes z_q with random spans replaced by the learned transition
vectors (see `make_loss_fn`); validation always decodes the plain codes.
"""

from __future__ import annotations

import functools
import logging
from pathlib import Path
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from t2lm_jax.data.batching import MotionWindows, eval_windows, vqvae_batch
from t2lm_jax.data.humanml3d import HumanML3DDataset
from t2lm_jax.errors import T2LMError
from t2lm_jax.models import quantizer as q
from t2lm_jax.models import transition as transition_lib
from t2lm_jax.models.configs import config_from_mapping
from t2lm_jax.models.vqvae import VQVAE, VQVAEConfig
from t2lm_jax.models.vqvae_loss import LOSS_KINDS, reconstruction_loss
from t2lm_jax.train.loop import LoopConfig, run_training
from t2lm_jax.train.distributed import local_rows
from t2lm_jax.train.mesh import batch_sharding, make_mesh, shard_batch
from t2lm_jax.train.state import create_train_state, make_update_fn, optimizer_from_config

logger = logging.getLogger("t2lm_jax.train")


# fold_in stream of the loss rng that drives the transition substitution (only used when num_latents > 0, so
# the standard VQ-VAE's random streams are the ones it always had).
_TRANSITION_RNG_STREAM = 0x7452


def transition_settings(config) -> tuple[int, float]:
    """(num_latents, prob) of `config.transition`; (0, 0.0) when the config has no such section (configs
    written before the ablation existed). Bad values raise T2LMError naming the flag."""
    section = config.get("transition") if hasattr(config, "get") else getattr(config, "transition", None)
    if section is None:
        return 0, 0.0
    num, prob = section.get("num_latents", 0), section.get("prob", 0.5)
    if not isinstance(num, int) or isinstance(num, bool) or num < 0:
        raise T2LMError(f"--config.transition.num_latents must be a non-negative integer, got {num!r}")
    if isinstance(prob, bool) or not isinstance(prob, (int, float)) or not 0.0 <= float(prob) <= 1.0:
        raise T2LMError(f"--config.transition.prob must be a number in [0, 1], got {prob!r}")
    return num, float(prob)


def build_vqvae(config) -> VQVAE:
    """The model described by `config.model`, `config.quantizer` and `config.transition.num_latents`; values
    the models refuse raise T2LMError naming them."""
    model = VQVAEConfig.from_mapping(dict(config.model))
    quantizer = config_from_mapping(q.QuantizerConfig, config.quantizer, "quantizer", code_dim=config.model.code_dim)
    return VQVAE(model, quantizer, transition_latents=transition_settings(config)[0])


def _book_metrics(prefix: str, values) -> dict:
    return {f"{prefix}_book{k}": values[k] for k in range(values.shape[0])}


def _reconstruction(vqvae: VQVAE, mean, std, config):
    """reconstruction_loss(pred, target) with the config's weights and kind, for this model's features."""
    if config.loss.kind not in LOSS_KINDS:
        raise T2LMError(f"--config.loss.kind must be one of {', '.join(LOSS_KINDS)}, got {config.loss.kind!r}")
    weights = {"features": config.loss.features, "joints": config.loss.joints, "velocity": config.loss.velocity,
               "pose": config.loss.get("pose", 0.0),  # runs from before these terms existed: 0
               "trajectory": config.loss.get("trajectory", 0.0)}
    return functools.partial(reconstruction_loss, mean=jnp.asarray(mean), std=jnp.asarray(std),
                             joints_num=(vqvae.model.input_dim + 1) // 12, weights=weights, kind=config.loss.kind)


def make_loss_fn(vqvae: VQVAE, mean: np.ndarray, std: np.ndarray, config):
    """loss_fn(params, extra, batch, rng) -> (loss, (extra, metrics)) for `make_update_fn`.

    With transition latents (vqvae.transition_latents = n > 0), each sequence's z_q, with probability
    `config.transition.prob`, has n consecutive steps replaced by `params["transition"]` before decoding
    (`models.transition.substitute_transitions`, rng folded from the loss rng). The reconstruction loss stays on
    the whole original motion, frames under the substituted span included: the decoder has to bridge the span
    from the context on both sides. The quantizer losses and EMA update see the encoder's latents unchanged.
    Metric `transition_fraction`: the fraction of sequences that got a span.
    """
    recon_terms = _reconstruction(vqvae, mean, std, config)
    _, transition_prob = transition_settings(config)

    def loss_fn(params, extra, batch, rng):
        motion = batch["motion"]
        init_rng, reset_rng = jax.random.split(rng)
        latents = vqvae.encode_latents(params, motion)
        if vqvae.quantizer.ema:
            quantizer_state = q.maybe_init_from_batch(extra["quantizer"], latents, vqvae.quantizer, init_rng)
            codebooks = quantizer_state["codebooks"]
        else:
            codebooks = params["codebooks"]
        quantized = q.quantize(latents, codebooks, vqvae.quantizer)
        decoder_input, substituted = quantized.z_q, None
        if vqvae.transition_latents:
            decoder_input, substituted = transition_lib.substitute_transitions(
                quantized.z_q, vqvae.transition(params), jax.random.fold_in(rng, _TRANSITION_RNG_STREAM),
                transition_prob)
        recon = vqvae.decode_latents(params, decoder_input)
        recon_loss, metrics = recon_terms(recon, motion)
        if substituted is not None:
            metrics = dict(metrics, transition_fraction=jnp.mean(jnp.any(substituted, axis=1).astype(jnp.float32)))
        loss = recon_loss + quantized.loss
        metrics = dict(metrics, recon_loss=recon_loss, quantizer_loss=quantized.loss,
                       commitment_loss=quantized.commitment_loss, codebook_loss=quantized.codebook_loss,
                       **_book_metrics("usage", quantized.usage), **_book_metrics("perplexity", quantized.perplexity))
        new_extra = extra
        if vqvae.quantizer.ema:
            new_state, ema_metrics = q.ema_update(quantizer_state, jax.lax.stop_gradient(latents), quantized.codes,
                                                  vqvae.quantizer, reset_rng)
            new_extra = {"quantizer": new_state}
            metrics["code_resets"] = ema_metrics["resets_total"]
        return loss, (new_extra, metrics)

    return loss_fn


def make_validation_fn(vqvae: VQVAE, val_batch: dict, mean, std, config, chunk: int):
    """eval_fn(state) -> metrics over fixed validation windows (usage and perplexity over all of them)."""
    recon_terms = _reconstruction(vqvae, mean, std, config)

    @jax.jit
    def forward(params, extra, motion):
        codes = vqvae.encode(params, extra, motion)
        _, metrics = recon_terms(vqvae.decode(params, extra, codes), motion)
        return codes, metrics

    motions = val_batch["motion"]

    def eval_fn(state) -> dict:
        totals: dict[str, float] = {}
        histograms = np.zeros((vqvae.quantizer.num_books, vqvae.quantizer.codebook_size))
        count = 0
        for start in range(0, len(motions), chunk):
            part = motions[start:start + chunk]
            codes, metrics = jax.device_get(forward(state.params, state.extra, part))
            for key, value in metrics.items():
                totals[key] = totals.get(key, 0.0) + float(value) * len(part)
            for book in range(histograms.shape[0]):
                histograms[book] += np.bincount(codes[..., book].ravel(), minlength=histograms.shape[1])
            count += len(part)
        result = {key: value / count for key, value in totals.items()}
        for book, counts in enumerate(histograms):
            probabilities = counts / counts.sum()
            nonzero = probabilities[probabilities > 0]
            result[f"usage_book{book}"] = float((counts > 0).mean())
            result[f"perplexity_book{book}"] = float(np.exp(-(nonzero * np.log(nonzero)).sum()))
        return result

    return eval_fn


def train_and_evaluate(config, workdir: str | Path) -> Any:
    """Trains the VQ-VAE of `config` in `workdir` (resuming from its latest checkpoint); returns the state."""
    workdir = Path(workdir)
    train_set = HumanML3DDataset(config.data.root, split=config.data.train_split, normalize=True)
    val_set = HumanML3DDataset(config.data.root, split=config.data.val_split, normalize=True)
    window = config.data.window
    for split, dataset in ((config.data.train_split, train_set), (config.data.val_split, val_set)):
        longest = max((len(motion) for motion in dataset.motions.values()), default=0)
        if longest < window:
            raise T2LMError(f"--config.data.window={window}: no motion of {config.data.root} ({split} split) has "
                            f"that many frames (the longest has {longest}); lower --config.data.window")
    train_windows = MotionWindows.from_dataset(train_set, window=window)
    val_windows = MotionWindows(list(val_set.motions.values()), train_set.mean, train_set.std,
                                list(val_set.motions), window)
    val_batch = eval_windows(val_windows, window=window, max_items=config.data.val_items)
    vqvae = build_vqvae(config)
    if vqvae.model.input_dim != train_set.feature_dim:
        raise T2LMError(f"--config.model.input_dim={vqvae.model.input_dim} but {config.data.root} has "
                        f"{train_set.feature_dim}-d features")
    window_codes = window // vqvae.model.frames_per_code
    if vqvae.transition_latents >= window_codes:
        raise T2LMError(f"--config.transition.num_latents={vqvae.transition_latents} must be smaller than the "
                        f"{window_codes} code steps of a --config.data.window={window} training crop")

    mesh = make_mesh()
    if config.data.batch_size % mesh.size:
        raise T2LMError(f"--config.data.batch_size={config.data.batch_size} is not divisible by {mesh.size} devices")
    optimizer, schedule = optimizer_from_config(config.optim)
    state, state_sharding = create_train_state(vqvae.init, optimizer, jax.random.PRNGKey(config.seed), mesh)
    update = make_update_fn(make_loss_fn(vqvae, train_set.mean, train_set.std, config), optimizer, mesh,
                            state_sharding, batch_sharding(mesh), learning_rate_fn=schedule)
    speed_range = None if config.data.speed_min == config.data.speed_max == 1.0 else (
        config.data.speed_min, config.data.speed_max)
    batch_fn = functools.partial(_train_batch, train_windows, config.seed, config.data.batch_size, window,
                                 speed_range, config.data.mirror_prob,
                                 rows=local_rows(batch_sharding(mesh), config.data.batch_size))
    eval_fn = make_validation_fn(vqvae, val_batch, train_set.mean, train_set.std, config,
                                 chunk=config.data.batch_size)
    logger.info("VQ-VAE: %d parameters; %d train motions, %d validation windows of %d frames; %d devices",
                count_parameters(state.params), len(train_windows.ids), len(val_batch["motion"]), window, mesh.size)
    loop = LoopConfig(workdir=str(workdir), **config.train.to_dict())
    return run_training(loop, state, update, batch_fn, eval_fn, config=config,
                        shard_fn=lambda batch: shard_batch(batch, mesh))


def _train_batch(windows, seed, batch_size, window, speed_range, mirror_prob, step: int,
                 rows: slice = slice(None)) -> dict:
    batch = vqvae_batch(windows, seed, step, batch_size, window=window, speed_range=speed_range,
                        mirror_prob=mirror_prob, rows=rows)
    return {"motion": batch["motion"]}


def count_parameters(params) -> int:
    return int(sum(np.prod(leaf.shape) for leaf in jax.tree_util.tree_leaves(params)))
