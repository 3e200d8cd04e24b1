"""The text-to-code stage: codes precomputed once from a VQ-VAE run, then H1/H2 trained on them.

    t2lm train --config=t2m:tiny --workdir=W --config.vqvae_workdir=V

1. Codes. Every entry of the train split is encoded once by the VQ-VAE of `config.vqvae_workdir` (its newest
   checkpoint, normalised with the Mean/Std of the data it was trained on) in augmented variants: start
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
import hashlib
import json
import logging
import os
from pathlib import Path
from typing import Any, Sequence

import jax
import jax.numpy as jnp
import numpy as np
from tqdm.auto import tqdm

from t2lm_jax.data.batching import mirror_permutation
from t2lm_jax.data.humanml3d import HumanML3DDataset, read_mean_std
from t2lm_jax.decode import MotionDecoder
from t2lm_jax.errors import T2LMError
from t2lm_jax.files import atomic_write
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
from t2lm_jax.train.mesh import batch_sharding, make_mesh, shard_batch
from t2lm_jax.train.state import create_train_state, make_update_fn, optimizer_from_config
from t2lm_jax.train.vqvae import build_vqvae, count_parameters

logger = logging.getLogger("t2lm_jax.train")

CODES_FORMAT = "t2lm_jax.codes/1"
ENCODE_BATCH = 32  # windows per encoder call (padded by repetition: one compilation per window length)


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
# precomputed codes


@dataclasses.dataclass
class CodeSet:
    """Code sequences of motion windows and the captions that describe them.

    codes int16 [V, S, K] (steps >= lengths[v] are 0), lengths int32 [V] (code steps), item_variant /
    item_text int32 [N] (item n = window item_variant[n] described by texts[item_text[n]]), texts (unique
    caption strings), text_emb float32 [len(texts), text_dim], meta (what the codes were made from); for a
    model that attends to token states, token_states float16 [len(texts), L, token_dim] and token_mask bool
    [len(texts), L] (None otherwise).
    """

    codes: np.ndarray
    lengths: np.ndarray
    item_variant: np.ndarray
    item_text: np.ndarray
    texts: list[str]
    text_emb: np.ndarray
    meta: dict
    token_states: np.ndarray | None = None
    token_mask: np.ndarray | None = None

    @property
    def text_tokens(self) -> int:
        return 0 if self.token_states is None else int(self.token_states.shape[1])

    def __len__(self) -> int:
        return len(self.item_variant)

    @property
    def frames_range(self) -> tuple[int, int]:
        """(shortest, longest) window in frames."""
        frames = int(self.meta["frames_per_code"])
        return int(self.lengths.min()) * frames, int(self.lengths.max()) * frames

    def batch(self, items: np.ndarray) -> dict:
        """{"codes" int32 [B, S, K], "lengths" int32 [B], "text": TextFeatures (embedding float32 [B, text_dim];
        tokens float32 [B, L, token_dim] and token_mask [B, L] when the set has token states)} of item indices."""
        variants = self.item_variant[items]
        rows = self.item_text[items]
        if self.token_states is None:
            text = TextFeatures(self.text_emb[rows])
        else:
            text = TextFeatures(self.text_emb[rows], self.token_states[rows].astype(np.float32),
                                self.token_mask[rows])
        return {"codes": self.codes[variants].astype(np.int32), "lengths": self.lengths[variants], "text": text}

    def save(self, path: Path) -> None:
        tokens = {} if self.token_states is None else {"token_states": self.token_states,
                                                         "token_mask": self.token_mask}
        with atomic_write(path) as handle:
            np.savez(handle, codes=self.codes, lengths=self.lengths, item_variant=self.item_variant,
                     item_text=self.item_text, texts=np.array(self.texts, dtype=str), text_emb=self.text_emb,
                     meta=np.array(json.dumps(self.meta, sort_keys=True)), **tokens)

    @classmethod
    def load(cls, path: Path) -> "CodeSet":
        with np.load(path, allow_pickle=False) as data:
            tokens = (data["token_states"], data["token_mask"]) if "token_states" in data.files else (None, None)
            return cls(data["codes"], data["lengths"], data["item_variant"], data["item_text"],
                       [str(text) for text in data["texts"]], data["text_emb"], json.loads(str(data["meta"])),
                       *tokens)


def _windows(length: int, offsets: Sequence[int], frames_per_code: int, max_frames: int):
    """(offset, frames) windows of a motion of `length` frames: frames a positive multiple of
    frames_per_code, at most max_frames."""
    for offset in offsets:
        frames = min((length - offset) // frames_per_code * frames_per_code, max_frames)
        if frames >= frames_per_code:
            yield offset, frames


def encode_dataset(run: VQVAERun, dataset: HumanML3DDataset, offsets: Sequence[int] = (0,), mirror: bool = False,
                   max_frames: int = 196, progress: bool = True) -> tuple[np.ndarray, np.ndarray, list]:
    """Codes of every entry of `dataset` (raw features, normalised here with the run's Mean/Std) in each
    (mirror, offset) variant. Returns (codes int16 [V, max_frames / l, K], lengths int32 [V], captions):
    captions[v] are the caption strings of window v (mirrored for mirrored windows)."""
    vqvae = run.vqvae
    frames_per_code = vqvae.model.frames_per_code
    if max_frames % frames_per_code:
        raise T2LMError(f"--config.data.max_frames={max_frames} is not a multiple of {frames_per_code}")
    windows, captions = [], []  # (entry index, mirrored, offset, frames)
    for index, entry in enumerate(dataset.entries):
        for mirrored in (False, True) if mirror else (False,):
            texts = [(c.mirrored() if mirrored else c).caption for c in entry.captions]
            for offset, frames in _windows(entry.length, offsets, frames_per_code, max_frames):
                windows.append((index, mirrored, offset, frames))
                captions.append(texts)
    if not windows:
        raise T2LMError(f"{dataset.root}: split {dataset.split!r} has no motion of at least {frames_per_code} frames")
    num_steps = max_frames // frames_per_code
    codes = np.zeros((len(windows), num_steps, vqvae.quantizer.num_books), np.int16)
    lengths = np.array([frames // frames_per_code for *_, frames in windows], np.int32)
    encode = jax.jit(vqvae.encode)
    mirror_index, mirror_sign = mirror_permutation(dataset.feature_dim)  # mirror_features as a signed permutation
    by_length: dict[int, list[int]] = {}
    for row, (*_, frames) in enumerate(windows):
        by_length.setdefault(frames, []).append(row)
    bar = tqdm(total=len(windows), desc=f"encoding {dataset.split}", unit="window", disable=not progress)
    for frames, rows in sorted(by_length.items()):
        for start in range(0, len(rows), ENCODE_BATCH):
            part = rows[start:start + ENCODE_BATCH]
            motions = []
            for row in part:
                index, mirrored, offset, _ = windows[row]
                raw = dataset.entry_motion(index)[offset:offset + frames]
                if mirrored:
                    raw = raw[:, mirror_index] * mirror_sign
                motions.append((np.asarray(raw, np.float32) - run.mean) / run.std)
            motions += [motions[-1]] * (ENCODE_BATCH - len(motions))  # fixed batch: one compile per length
            batch_codes = np.asarray(encode(run.params, run.extra, jnp.asarray(np.stack(motions))))
            codes[part, :frames // frames_per_code] = batch_codes[:len(part)]
            bar.update(len(part))
    bar.close()
    return codes, lengths, captions


def build_code_set(run: VQVAERun, dataset: HumanML3DDataset, backbone, offsets: Sequence[int], mirror: bool,
                   max_frames: int, progress: bool = True, text_tokens: int = 0) -> CodeSet:
    """Encodes `dataset` (see `encode_dataset`) and embeds its captions with `backbone` (and keeps the first
    `text_tokens` token states of each, float16, when text_tokens > 0)."""
    codes, lengths, captions = encode_dataset(run, dataset, offsets, mirror, max_frames, progress)
    texts = list(dict.fromkeys(text for texts in captions for text in texts))
    position = {text: row for row, text in enumerate(texts)}
    item_variant = np.array([v for v, texts_v in enumerate(captions) for _ in texts_v], np.int32)
    item_text = np.array([position[text] for texts_v in captions for text in texts_v], np.int32)
    logger.info("embedding %d captions with %s", len(texts), backbone.name)
    features = text_features(backbone, texts, text_tokens)
    meta = code_set_meta(run, dataset, backbone, offsets, mirror, max_frames, text_tokens)
    tokens = (None, None) if features.tokens is None else (features.tokens.astype(np.float16), features.token_mask)
    return CodeSet(codes, lengths, item_variant, item_text, texts, features.embedding, meta, *tokens)


def code_set_meta(run: VQVAERun, dataset: HumanML3DDataset, backbone, offsets, mirror, max_frames,
                  text_tokens: int = 0) -> dict:
    """What a code set depends on (the captions' text included); a stored set is reused only when this matches
    exactly."""
    split_file = Path(dataset.root) / f"{dataset.split}.txt"
    captions = hashlib.sha256()
    for entry in dataset.entries:
        for caption in entry.captions:
            captions.update(caption.caption.encode("utf-8") + b"\n")
    return {
        "format": CODES_FORMAT,
        "vqvae_workdir": run.workdir,
        "vqvae_step": run.step,
        "data_root": str(Path(dataset.root).absolute()),
        "split": dataset.split,
        "split_sha256": hashlib.sha256(split_file.read_bytes()).hexdigest(),
        "offsets": [int(o) for o in offsets],
        "mirror": bool(mirror),
        "max_frames": int(max_frames),
        "frames_per_code": run.vqvae.model.frames_per_code,
        "text_backbone": backbone.name,
        "text_weights_sha256": backbone.weights_hash,
        "captions_sha256": captions.hexdigest(),
        "text_tokens": int(text_tokens),
    }


def cached_code_set(path: Path, run: VQVAERun, dataset: HumanML3DDataset, backbone, offsets, mirror,
                    max_frames: int, progress: bool = True, text_tokens: int = 0) -> CodeSet:
    """The code set stored at `path` when it was made from the same sources; otherwise builds and stores it."""
    meta = code_set_meta(run, dataset, backbone, offsets, mirror, max_frames, text_tokens)
    if path.is_file():
        stored = CodeSet.load(path)
        if stored.meta == meta:
            logger.info("reusing %s (%d windows, %d items)", path, len(stored.lengths), len(stored))
            return stored
        logger.info("%s was made from other sources; recomputing it", path)
    code_set = build_code_set(run, dataset, backbone, offsets, mirror, max_frames, progress, text_tokens)
    path.parent.mkdir(parents=True, exist_ok=True)
    code_set.save(path)
    return code_set


# ----------------------------------------------------------------------------------------------------------
# model, loss, validation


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
            batch = code_set.batch(padded)
            batch["lengths"] = np.where(np.arange(chunk) < len(part), batch["lengths"], 0).astype(np.int32)
            metrics = jax.device_get(forward(state.params, batch))
            weight = float(metrics.pop("num_steps"))
            for key, value in metrics.items():
                totals[key] = totals.get(key, 0.0) + float(value) * weight
            steps += weight
        return {key: value / max(steps, 1.0) for key, value in totals.items()}

    return eval_fn


def _train_batch(code_set: CodeSet, seed: int, batch_size: int, step: int) -> dict:
    rng = np.random.default_rng([seed, step])
    return code_set.batch(rng.integers(0, len(code_set), size=batch_size))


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
    train_codes = cached_code_set(workdir / "codes_train.npz", run, train_set, backbone,
                                  tuple(config.codes.offsets), config.codes.mirror, max_frames, progress,
                                  text_tokens)
    val_codes = cached_code_set(workdir / "codes_val.npz", run, val_set, backbone, (0,), False, max_frames,
                                progress, text_tokens)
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
    batch_fn = functools.partial(_train_batch, train_codes, config.seed, config.data.batch_size)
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
    the frame range of the training windows. Returns the folder."""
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
    return save_model(model, out, overwrite=overwrite)
