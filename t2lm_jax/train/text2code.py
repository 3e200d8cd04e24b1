"""The text-to-code stage: codes precomputed once from a VQ-VAE run, then H1/H2 trained on them.

    t2lm train --config=t2m:tiny --workdir=W --config.vqvae_workdir=V

1. Codes (`t2lm_jax.data.codes`). Every entry of the train split is encoded once by the VQ-VAE of
   `config.vqvae_workdir` (its newest checkpoint, normalised with the Mean/Std of the data it was trained on)
   in augmented variants: start
   offsets `config.codes.offsets` (frames; a shift by less than l = 4 frames gives a different code sequence)
   and, with `config.codes.mirror`, the left-right mirrored motion with its mirrored captions. Windows are
   the longest multiple of l frames that fits, at most `config.data.max_frames`. Each (variant, caption)
   pair is one training item. Captions are embedded by the frozen text backbone (`config.text.backbone`,
   cached on disk); with `config.text.tokens = L > 0` the first L token states of each caption are kept too
   (float16) for H1 to attend to. The result is written to WORKDIR/codes_train.npz (and codes_val.npz without
   augmentation) and reused as long as its recorded sources (the captions' text included) match.
2. Training. The batch of step s is a pure function of (seed, s): items drawn uniformly with
   `default_rng([seed, s])`. The H2 inputs are corrupted (`corrupt_codes`, T2M-GPT style) with probability
   `config.corruption.prob` per code step (drawn uniformly in [0, prob) per batch with
   `config.corruption.uniform`), the loss is the cross-entropy against the clean codes; the update, mesh,
   checkpoints, logs and resumption are the shared `train.state` / `train.loop` machinery.
3. Validation: teacher-forced loss and accuracy on the validation codes.
"""

from __future__ import annotations

import dataclasses
import functools
import logging
import os
from pathlib import Path
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from t2lm_jax.data.codes import CodeSet, cached_code_set
from t2lm_jax.data.humanml3d import HumanML3DDataset, read_mean_std
from t2lm_jax.decode import MotionDecoder
from t2lm_jax.errors import T2LMError
from t2lm_jax.models.text2code import (
    Text2Code,
    Text2CodeConfig,
    corrupt_codes,
    init_text2code,
    step_mask,
    text2code_config,
    text2code_loss,
)
from t2lm_jax.models.vqvae import VQVAE
from t2lm_jax.text.features import TextFeatures, text_features
from t2lm_jax.text.select import load_text_backbone
from t2lm_jax.train.checkpoint import read_checkpoint, read_run_config
from t2lm_jax.train.loop import LoopConfig, run_training
from t2lm_jax.train.distributed import local_rows
from t2lm_jax.train.mesh import batch_sharding, make_mesh, shard_batch
from t2lm_jax.train.state import create_train_state, make_update_fn, optimizer_from_config
from t2lm_jax.train.vqvae import build_vqvae, count_parameters

logger = logging.getLogger("t2lm_jax.train")


# ----------------------------------------------------------------------------------------------------------
# the VQ-VAE run


@dataclasses.dataclass(frozen=True)
class VQVAERun:
    """A trained VQ-VAE read from its workdir: the model, its arrays, the normalisation it was trained with."""

    vqvae: VQVAE
    params: Any
    extra: Any
    mean: np.ndarray
    std: np.ndarray
    step: int
    workdir: str

    @property
    def frames_per_code(self) -> int:
        return self.vqvae.model.frames_per_code

    @property
    def num_books(self) -> int:
        return self.vqvae.quantizer.num_books

    @functools.cached_property
    def _encode(self):
        return jax.jit(self.vqvae.encode)

    def encode(self, normalized) -> np.ndarray:
        """Codes int32 [B, T / l, K] of normalised features [B, T, D] (T a multiple of l); the encoder of
        `t2lm_jax.data.codes`."""
        return np.asarray(self._encode(self.params, self.extra, jnp.asarray(normalized)))

    @functools.cached_property
    def decoder(self) -> MotionDecoder:
        """The run's decoder bound to its arrays (`t2lm_jax.decode.MotionDecoder`)."""
        return MotionDecoder.of(self.vqvae, self.params, self.extra, self.mean, self.std)

    def reconstruct(self, normalized: jax.Array) -> jax.Array:
        """Normalised features [B, T, D] encoded to codes and decoded again (T a multiple of l)."""
        return self.vqvae.decode(self.params, self.extra, self.vqvae.encode(self.params, self.extra, normalized))


def load_vqvae_run(workdir: str | os.PathLike, step: int | None = None) -> VQVAERun:
    """The VQ-VAE of a `t2lm train` run (config.json + Orbax checkpoint; newest step by default)."""
    config = read_run_config(workdir)
    if config.get("stage") != "vqvae":
        raise T2LMError(f"{Path(workdir) / 'config.json'}: stage is {config.get('stage')!r}, not 'vqvae'")
    vqvae = build_vqvae(config)
    step, tree = read_checkpoint(workdir, step)
    mean, std = read_mean_std(config.data.root, (vqvae.model.input_dim + 1) // 12)
    to_device = functools.partial(jax.tree.map, jnp.asarray)
    return VQVAERun(vqvae, to_device(tree["params"]), to_device(tree.get("extra") or {}),
                    np.asarray(mean, np.float32), np.asarray(std, np.float32), step,
                    str(Path(workdir).absolute()))


# ----------------------------------------------------------------------------------------------------------
# model, loss, validation


def code_sources(run: VQVAERun, backbone, text_tokens: int) -> dict:
    """What a code set of `run` and `backbone` is made from (`t2lm_jax.data.codes`: part of its meta)."""
    return {"vqvae_workdir": run.workdir, "vqvae_step": run.step, "text_backbone": backbone.name,
            "text_weights_sha256": backbone.weights_hash, "text_tokens": int(text_tokens)}


def model_batch(code_set: CodeSet, items: np.ndarray) -> dict:
    """`code_set.batch(items)` as the model takes it: {"codes", "lengths", "text": TextFeatures}."""
    batch = code_set.batch(items)
    text = TextFeatures(batch.pop("text_emb"), batch.pop("token_states", None), batch.pop("token_mask", None))
    return dict(batch, text=text)


def text_tokens_of(config) -> int:
    """config.text.tokens: how many token states H1 attends to (0, the paper's design, for configs written
    before the field existed)."""
    tokens = config.text.get("tokens", 0) if hasattr(config.text, "get") else getattr(config.text, "tokens", 0)
    if isinstance(tokens, bool) or not isinstance(tokens, int) or tokens < 0:
        raise T2LMError(f"--config.text.tokens must be an integer >= 0, got {tokens!r}")
    return tokens


def text2code_config_from(config, vqvae: VQVAE, text_dim: int, token_dim: int = 0) -> Text2CodeConfig:
    """The Text2CodeConfig of `config.model` (`models.text2code.text2code_config`: values the model refuses raise
    T2LMError naming them); books, codebook size and code length follow the VQ-VAE and config.data.max_frames,
    text_dim (and token_dim) the backbone, text_tokens config.text.tokens."""
    return text2code_config(config.model, text_dim=text_dim, num_books=vqvae.quantizer.num_books,
                            codebook_size=vqvae.quantizer.codebook_size,
                            max_code_len=config.data.max_frames // vqvae.model.frames_per_code,
                            text_tokens=text_tokens_of(config), token_dim=token_dim)


def make_loss_fn(cfg: Text2CodeConfig, corruption_prob: float, uniform_corruption: bool):
    """loss_fn(params, extra, batch, rng) -> (loss, (extra, metrics)) for `make_update_fn`."""
    model = Text2Code(cfg)

    def loss_fn(params, extra, batch, rng):
        prob_rng, corrupt_rng, dropout_rng = jax.random.split(rng, 3)
        codes, lengths = batch["codes"], batch["lengths"]
        mask = step_mask(lengths, codes.shape[1])
        prob = corruption_prob * jax.random.uniform(prob_rng) if uniform_corruption else corruption_prob
        inputs = corrupt_codes(codes, corrupt_rng, prob, cfg.codebook_size, mask)
        logits = model.apply({"params": params}, batch["text"], lengths, inputs, deterministic=False,
                             rngs={"dropout": dropout_rng})
        loss, metrics = text2code_loss(logits, codes, mask)
        metrics = dict(metrics, corruption_prob=jnp.asarray(prob, jnp.float32))
        return loss, (extra, metrics)

    return loss_fn


def make_validation_fn(cfg: Text2CodeConfig, code_set: CodeSet, max_items: int, chunk: int):
    """eval_fn(state) -> teacher-forced loss / accuracy (clean inputs, no dropout) over the first max_items
    validation items, weighted by real code steps."""
    model = Text2Code(cfg)
    items = np.arange(min(len(code_set), max_items))

    @jax.jit
    def forward(params, batch):
        mask = step_mask(batch["lengths"], batch["codes"].shape[1])
        logits = model.apply({"params": params}, batch["text"], batch["lengths"], batch["codes"])
        return text2code_loss(logits, batch["codes"], mask)[1]

    def eval_fn(state) -> dict:
        totals: dict[str, float] = {}
        steps = 0.0
        for start in range(0, len(items), chunk):
            part = items[start:start + chunk]
            padded = np.concatenate([part, np.full(chunk - len(part), part[-1])])  # one compilation
            batch = model_batch(code_set, padded)
            batch["lengths"] = np.where(np.arange(chunk) < len(part), batch["lengths"], 0).astype(np.int32)
            metrics = jax.device_get(forward(state.params, batch))
            weight = float(metrics.pop("num_steps"))
            for key, value in metrics.items():
                totals[key] = totals.get(key, 0.0) + float(value) * weight
            steps += weight
        return {key: value / max(steps, 1.0) for key, value in totals.items()}

    return eval_fn


def _train_batch(code_set: CodeSet, seed: int, batch_size: int, step: int, rows: slice = slice(None)) -> dict:
    """Rows `rows` of the batch of step `step` (all of them in one process): items drawn from (seed, step)."""
    rng = np.random.default_rng([seed, step])
    return model_batch(code_set, rng.integers(0, len(code_set), size=batch_size)[rows])


def train_and_evaluate(config, workdir: str | os.PathLike) -> Any:
    """Trains the text-to-code model of `config` in `workdir` (resuming from its latest checkpoint)."""
    workdir = Path(workdir)
    if not config.vqvae_workdir:
        raise T2LMError("--config.vqvae_workdir is required: the workdir of a trained VQ-VAE run")
    run = load_vqvae_run(config.vqvae_workdir)
    backbone = load_text_backbone(config.text.backbone, cache=config.text.cache_dir or None)
    progress = bool(config.train.progress)
    train_set = HumanML3DDataset(config.data.root, split=config.data.train_split, normalize=False)
    val_set = HumanML3DDataset(config.data.root, split=config.data.val_split, normalize=False)
    if train_set.feature_dim != run.vqvae.model.input_dim:
        raise T2LMError(f"{config.data.root} has {train_set.feature_dim}-d features, the VQ-VAE of "
                        f"{config.vqvae_workdir} {run.vqvae.model.input_dim}-d")
    max_frames = config.data.max_frames
    text_tokens = text_tokens_of(config)
    embed = functools.partial(text_features, backbone, max_tokens=text_tokens)
    sources = code_sources(run, backbone, text_tokens)
    train_codes = cached_code_set(workdir / "codes_train.npz", train_set, run, embed, sources,
                                  tuple(config.codes.offsets), config.codes.mirror, max_frames, progress)
    val_codes = cached_code_set(workdir / "codes_val.npz", val_set, run, embed, sources, (0,), False, max_frames,
                                progress)
    token_dim = train_codes.token_states.shape[2] if text_tokens else 0
    cfg = text2code_config_from(config, run.vqvae, backbone.dim, token_dim)

    mesh = make_mesh()
    if config.data.batch_size % mesh.size:
        raise T2LMError(f"--config.data.batch_size={config.data.batch_size} is not divisible by {mesh.size} devices")
    optimizer, schedule = optimizer_from_config(config.optim)

    def init_fn(rng):
        return init_text2code(cfg, rng, batch=1)["params"], {}

    state, state_sharding = create_train_state(init_fn, optimizer, jax.random.PRNGKey(config.seed), mesh)
    loss_fn = make_loss_fn(cfg, config.corruption.prob, config.corruption.uniform)
    update = make_update_fn(loss_fn, optimizer, mesh, state_sharding, batch_sharding(mesh),
                            learning_rate_fn=schedule)
    batch_fn = functools.partial(_train_batch, train_codes, config.seed, config.data.batch_size,
                                 rows=local_rows(batch_sharding(mesh), config.data.batch_size))
    eval_fn = make_validation_fn(cfg, val_codes, config.data.val_items, chunk=config.data.batch_size)
    logger.info("text2code: %d parameters; %d train items (%d windows), %d validation items; %d devices",
                count_parameters(state.params), len(train_codes), len(train_codes.lengths), len(val_codes),
                mesh.size)
    loop = LoopConfig(workdir=str(workdir), **config.train.to_dict())
    return run_training(loop, state, update, batch_fn, eval_fn, config=config,
                        shard_fn=lambda batch: shard_batch(batch, mesh))


# ----------------------------------------------------------------------------------------------------------
# export


def export_model(workdir: str | os.PathLike, out: str | os.PathLike, step: int | None = None,
                 overwrite: bool = False) -> Path:
    """Writes the model folder (`t2lm_jax.models.bundle`) of a text-to-code run: its checkpoint (newest by
    default), the VQ-VAE checkpoint its codes were made from, that VQ-VAE's Mean/Std, the text backbone and
    the frame range of the training windows, and the caption index of its training captions (uncalibrated:
    experiments/understanding.py records the verdict's threshold). Returns the folder."""
    from t2lm_jax.models.bundle import T2LMModel, save_model

    workdir = Path(workdir)
    config = read_run_config(workdir)
    if config.get("stage") != "t2m":
        raise T2LMError(f"{workdir / 'config.json'}: stage is {config.get('stage')!r}, not 't2m'")
    codes_path = workdir / "codes_train.npz"
    if not codes_path.is_file():
        raise T2LMError(f"{codes_path}: missing (the run never got to training)")
    codes = CodeSet.load(codes_path)
    run = load_vqvae_run(codes.meta["vqvae_workdir"], codes.meta["vqvae_step"])
    t2m_step, tree = read_checkpoint(workdir, step)
    token_dim = codes.token_states.shape[2] if codes.token_states is not None else 0
    cfg = text2code_config_from(config, run.vqvae, codes.text_emb.shape[1], token_dim)
    min_frames, max_frames = codes.frames_range
    info = {
        "vqvae_workdir": run.workdir, "vqvae_step": run.step, "t2m_workdir": str(workdir.absolute()),
        "t2m_step": t2m_step, "data_root": codes.meta["data_root"], "train_items": len(codes),
        "text_weights_sha256": codes.meta["text_weights_sha256"],
    }
    model = T2LMModel.of(run.vqvae, run.params, run.extra, run.mean, run.std, cfg, tree["params"],
                         config.text.backbone, min_frames, max_frames, info)
    from t2lm_jax.motion.quality import dataset_reference_levels

    from t2lm_jax.models.caption_index import build_caption_index, caption_labels

    reference = dataset_reference_levels(codes.meta["data_root"], config.data.train_split)
    captions = build_caption_index(codes.texts, codes.text_emb, caption_labels(codes.meta["data_root"],
                                   config.data.train_split), config.text.backbone, codes.meta["text_weights_sha256"])
    return save_model(dataclasses.replace(model, quality_reference=reference, captions=captions), out,
                      overwrite=overwrite)
