"""The evaluator stage: Guo et al.'s text-motion matching networks trained on any HumanML3D-layout folder.

    t2lm train --config=evaluator:tiny --workdir=W [--config.data.root=DIR ...]

As in the reference (text-to-motion `train_decomp_v3.py` + `train_tex_mot_match.py`), two phases:

1. Movement autoencoder ("Decomp", `DecompTrainerV3`), in WORKDIR/decomp/: the movement encoder
   (`MovementConvEncoder`, dropout on) and a `MovementConvDecoder` reconstruct 40-frame windows of the train
   split (evaluator normalisation): L1(reconstruction of all D channels, window) + 0.001·mean|latents| +
   0.001·L1(latents[1:], latents[:-1]). Skipped when `config.decomp.steps` is 0.
2. Matching (`TextMotionMatchTrainer`), in WORKDIR/: the text encoder and the motion encoder learn a shared
   embedding with Guo's contrastive loss; the movement encoder from phase 1 is frozen and run without dropout
   (the reference loads it from the Decomp checkpoint, keeps it in eval mode and detaches its output). With
   `config.match.freeze_movement=False` it is trained jointly instead (dropout on), an ablation.

Each phase is one `train.loop.run_training` (checkpoints, JSONL/TensorBoard logs, resumption); a rerun
finds phase 1 finished and continues phase 2 from its newest checkpoint.

Contrastive loss (the reference `ContrastiveLoss`, margin 10): d = ||text - motion + 1e-6|| (torch's
`pairwise_distance`); positives: mean d² over the batch's matched pairs; negatives: each text against the
motion `shift` places further in the batch (one shift per step): mean max(margin - d, 0)²; loss = sum of the
two. Deviations, both explicit: the shift is drawn from 1..B-1 (the reference draws 0..B-2, so one step in
B-1 scores the positive pairs as negatives), and with `config.loss.exclude_same_text` negatives whose caption
equals the text's own are left out (the reference keeps them).

Batches (a pure function of (seed, step), `numpy.random.default_rng([seed, step])`): B distinct entries of
the train split (`choice(..., replace=False)`), each `HumanML3DDataset.get` (a random caption and a random
window of min(T, 196) frames rounded down to a multiple of 4), then per item a coin with probability
`config.data.shorten_prob` (the reference: 1/3) that drops the last 4 frames, then the negative shift.
Motions are zero-padded to 196 frames; captions are encoded by the word vectors (sos + 20 tokens + eos).

Validation: R-precision top-1/2/3 and the matching score (`eval.metrics.r_precision`, pools of
`config.eval.pool_size` = 32) on fixed items of the validation split (one random caption and window per
entry, drawn once), plus the contrastive loss on them. After each validation and at the end, the evaluator
folder WORKDIR/evaluator/ is (re)written (`t2lm_jax.evaluator.pretrained`): weights, normalisation, word vectors
and info.json; `t2lm_jax.evaluator.pretrained.load_evaluator` reads it.

Word vectors: `config.words.source` = "minilm" (static MiniLM vectors of the train split's caption words,
384-d, `t2lm_jax.evaluator.static_vectors`) or a folder with the official our_vab_* GloVe files (300-d). They are
stored once in WORKDIR/word_vectors/ and reused when the run resumes.
"""

from __future__ import annotations

import functools
import hashlib
import json
import logging
import os
from pathlib import Path
from typing import Any, Callable, Mapping, Optional

import chex
import flax.linen as nn
import jax
import jax.numpy as jnp
import numpy as np
import optax

from t2lm_jax.data.batching import MotionWindows, eval_windows, vqvae_batch
from t2lm_jax.data.humanml3d import HumanML3DDataset
from t2lm_jax.errors import T2LMError, warn_line
from t2lm_jax.evaluator.model import (
    DOWNSAMPLING,
    LEAKY_SLOPE,
    EvaluatorConfig,
    build_modules,
    embed_motions,
    embed_texts,
    init_evaluator,
)
from t2lm_jax.eval.metrics import r_precision
from t2lm_jax.evaluator.pretrained import save_evaluator
from t2lm_jax.evaluator.static_vectors import (
    MINILM_SOURCE,
    default_minilm_encoder,
    load_word_vectors,
    save_word_vectors,
    word_vectorizer_for,
)
from t2lm_jax.evaluator.word_vectors import WordVectorizer
from t2lm_jax.files import staged_folder
from t2lm_jax.models.configs import config_from_mapping
from t2lm_jax.train.loop import LoopConfig, run_training
from t2lm_jax.train.distributed import local_rows
from t2lm_jax.train.mesh import batch_sharding, make_mesh, shard_batch
from t2lm_jax.train.state import create_train_state, make_update_fn, optimizer_from_config

logger = logging.getLogger("t2lm_jax.train")

DECOMP_SUBDIR = "decomp"
EVALUATOR_SUBDIR = "evaluator"
WORDS_SUBDIR = "word_vectors"
WORDS_SOURCE_FILE = "source.json"
INFO_FORMAT = "t2lm_jax.evaluator/1"
PAIR_DISTANCE_EPS = 1e-6  # torch.nn.functional.pairwise_distance adds eps to the difference
_VAL_STREAM = 0x5E1  # second seed word of the validation items' generator (train batches use [seed, step])

__all__ = [
    "MovementConvDecoder",
    "pair_distance",
    "contrastive_loss",
    "evaluator_config_from",
    "matching_batch",
    "validation_items",
    "make_decomp_loss_fn",
    "make_matching_loss_fn",
    "matching_optimizer",
    "make_matching_eval_fn",
    "train_and_evaluate",
]


# ----------------------------------------------------------------------------------------------------------
# model pieces


class MovementConvDecoder(nn.Module):
    """The reference movement decoder: movements [B, S, latent] → features [B, 4S, output_size].

    ConvTranspose k4 s2 p1 → LeakyReLU 0.2 → ConvTranspose k4 s2 p1 → LeakyReLU 0.2 → linear. torch's
    ConvTranspose1d padding p=1 is a convolution of the stride-dilated input padded by k-1-p = 2 frames on each
    side, hence the explicit ((2, 2),) (each layer doubles the length exactly).
    """

    hidden_size: int
    output_size: int

    @nn.compact
    def __call__(self, movements: jax.Array) -> jax.Array:
        chex.assert_rank(movements, 3)
        conv = functools.partial(nn.ConvTranspose, kernel_size=(4,), strides=(2,), padding=((2, 2),),
                                 kernel_init=nn.initializers.xavier_normal(), bias_init=nn.initializers.zeros)
        hidden = nn.leaky_relu(conv(self.hidden_size, name="deconv_0")(movements.astype(jnp.float32)), LEAKY_SLOPE)
        hidden = nn.leaky_relu(conv(self.output_size, name="deconv_1")(hidden), LEAKY_SLOPE)
        features = nn.Dense(self.output_size, kernel_init=nn.initializers.xavier_normal(),
                            bias_init=nn.initializers.zeros, name="out_net")(hidden)
        chex.assert_shape(features, (movements.shape[0], movements.shape[1] * DOWNSAMPLING, self.output_size))
        return features


def evaluator_config_from(config, dim_pose: int, dim_word: int) -> EvaluatorConfig:
    """The EvaluatorConfig of `config.model` (but the decomposition decoder's width) and
    `config.words.max_text_len`; dim_pose follows the data, dim_word the vectors."""
    try:
        return config_from_mapping(EvaluatorConfig, config.model, "evaluator", exclude=("dim_movement_dec_hidden",),
                                   dim_pose=int(dim_pose), dim_word=int(dim_word),
                                   max_text_len=config.words.max_text_len)
    except T2LMError as error:
        raise T2LMError(f"--config.model: {error}") from None


# ----------------------------------------------------------------------------------------------------------
# the contrastive loss


def pair_distance(a: jax.Array, b: jax.Array) -> jax.Array:
    """Row-wise Euclidean distance [B] of [B, D] arrays as torch's pairwise_distance: ||a - b + 1e-6||."""
    chex.assert_rank([a, b], 2)
    chex.assert_equal_shape([a, b])
    return jnp.sqrt(jnp.sum(jnp.square(a - b + PAIR_DISTANCE_EPS), axis=-1))


def contrastive_loss(text_emb: jax.Array, motion_emb: jax.Array, negative_index: jax.Array,
                     negative_weight: Optional[jax.Array] = None, margin: float = 10.0
                     ) -> tuple[jax.Array, dict[str, jax.Array]]:
    """Guo et al.'s matching loss and its parts.

    text_emb, motion_emb [B, E]: row i is a matched pair. negative_index [B] int: text i is paired with
    motion negative_index[i] as a negative. negative_weight [B] (default ones): weight of each negative pair;
    the negative term is sum(w · max(margin - d, 0)²) / max(sum(w), 1), which with all-ones weights is the
    reference's mean. Returns (loss_pos + loss_neg, {"loss_pos", "loss_neg", "pos_distance",
    "neg_distance"}), distances being batch means.
    """
    chex.assert_rank([text_emb, motion_emb], 2)
    chex.assert_equal_shape([text_emb, motion_emb])
    batch = text_emb.shape[0]
    chex.assert_shape(negative_index, (batch,))
    weight = jnp.ones((batch,), jnp.float32) if negative_weight is None else negative_weight.astype(jnp.float32)
    chex.assert_shape(weight, (batch,))
    pos_distance = pair_distance(text_emb, motion_emb)
    neg_distance = pair_distance(text_emb, motion_emb[negative_index])
    loss_pos = jnp.mean(jnp.square(pos_distance))
    neg_terms = jnp.square(jnp.maximum(margin - neg_distance, 0.0))
    loss_neg = jnp.sum(weight * neg_terms) / jnp.maximum(jnp.sum(weight), 1.0)
    metrics = {"loss_pos": loss_pos, "loss_neg": loss_neg, "pos_distance": jnp.mean(pos_distance),
               "neg_distance": jnp.sum(weight * neg_distance) / jnp.maximum(jnp.sum(weight), 1.0)}
    return loss_pos + loss_neg, metrics


# ----------------------------------------------------------------------------------------------------------
# batches


def _pad_motion(motion: np.ndarray, length: int, frames: int) -> np.ndarray:
    padded = np.zeros((frames, motion.shape[1]), np.float32)
    padded[:length] = motion[:length]
    return padded


def _same_text(captions: list[str], negative_index: np.ndarray) -> np.ndarray:
    normalized = [" ".join(caption.lower().split()) for caption in captions]
    return np.array([normalized[i] == normalized[j] for i, j in enumerate(negative_index)], bool)


def matching_batch(dataset: HumanML3DDataset, vectorizer: WordVectorizer, seed: int, step: int, batch_size: int,
                   *, max_motion_length: int = 196, shorten_prob: float = 1.0 / 3.0, unit_length: int = 4,
                   max_text_len: int = 20, exclude_same_text: bool = False) -> dict:
    """The matching batch of step `step`: a pure function of (seed, step) and the arguments.

    Draws from `default_rng([seed, step])`, in this order: B distinct entry indices (with replacement only
    when the split has fewer than B entries), per item `dataset.get` (caption, window start), one shortening
    coin per item (drop the last `unit_length` frames with probability `shorten_prob`), the negative shift in
    1..B-1. Returns motion [B, max_motion_length, D] float32 (dataset normalisation, zeros past each length),
    length [B] int32, word_embs [B, L, W], pos_onehot [B, L, 15], sent_len [B] int32 (L = max_text_len + 2),
    negative_index [B] int32 ((i + shift) % B) and negative_weight [B] float32 (0 for negatives with the
    same caption as the text when exclude_same_text, else 1).
    """
    if batch_size < 2:
        raise T2LMError(f"--config.data.batch_size={batch_size}: the shifted negatives need at least 2 items")
    if not len(dataset):
        raise T2LMError(f"{dataset.root}: split {dataset.split!r} has no usable entry")
    rng = np.random.default_rng([int(seed), int(step)])
    indices = rng.choice(len(dataset), size=batch_size, replace=batch_size > len(dataset))
    records = [dataset.get(int(index), rng) for index in indices]
    shorten = rng.random(batch_size) < shorten_prob
    shift = int(rng.integers(1, batch_size))
    lengths = np.array([r.length - (unit_length if cut and r.length - unit_length >= unit_length else 0)
                        for r, cut in zip(records, shorten)], np.int32)
    if lengths.max() > max_motion_length:
        raise T2LMError(f"a motion window of {lengths.max()} frames exceeds max_motion_length={max_motion_length}")
    motion = np.stack([_pad_motion(r.motion, length, max_motion_length) for r, length in zip(records, lengths)])
    word_embs, pos_onehot, sent_len = vectorizer.encode_captions([r.tokens for r in records], max_text_len)
    negative_index = ((np.arange(batch_size) + shift) % batch_size).astype(np.int32)
    negative_weight = np.ones(batch_size, np.float32)
    if exclude_same_text:
        negative_weight[_same_text([r.caption for r in records], negative_index)] = 0.0
    return {"motion": motion, "length": lengths, "word_embs": word_embs, "pos_onehot": pos_onehot,
            "sent_len": sent_len, "negative_index": negative_index, "negative_weight": negative_weight}


def validation_items(dataset: HumanML3DDataset, vectorizer: WordVectorizer, seed: int, max_items: int, *,
                     max_motion_length: int = 196, shorten_prob: float = 1.0 / 3.0, unit_length: int = 4,
                     max_text_len: int = 20) -> dict:
    """Fixed validation rows: up to `max_items` entries in a shuffled order (`default_rng([seed, 0x5E1])`),
    each once with a random caption and window and the shortening coin (as in training and in the
    reference's evaluation loader). Same arrays as `matching_batch` (without the negatives) plus
    "captions" (list of str)."""
    rng = np.random.default_rng([int(seed), _VAL_STREAM])
    order = rng.permutation(len(dataset))[:max_items]
    records = [dataset.get(int(index), rng) for index in order]
    shorten = rng.random(len(records)) < shorten_prob
    lengths = np.array([r.length - (unit_length if cut and r.length - unit_length >= unit_length else 0)
                        for r, cut in zip(records, shorten)], np.int32)
    motion = np.stack([_pad_motion(r.motion, length, max_motion_length) for r, length in zip(records, lengths)])
    word_embs, pos_onehot, sent_len = vectorizer.encode_captions([r.tokens for r in records], max_text_len)
    return {"motion": motion, "length": lengths, "word_embs": word_embs, "pos_onehot": pos_onehot,
            "sent_len": sent_len, "captions": [r.caption for r in records]}


# ----------------------------------------------------------------------------------------------------------
# losses and optimizers


def make_decomp_loss_fn(cfg: EvaluatorConfig, decoder_hidden: int, lambda_sparsity: float, lambda_smooth: float):
    """loss_fn(params {"movement_encoder", "movement_decoder"}, extra, batch {"motion" [B, W, D]}, rng) for
    `make_update_fn`: the reference DecompTrainerV3 loss (dropout on in the encoder)."""
    encoder = build_modules(cfg)["movement_encoder"]
    decoder = MovementConvDecoder(decoder_hidden, cfg.dim_pose)

    def forward(params, motion, rng):
        deterministic = rng is None
        latents = encoder.apply({"params": params["movement_encoder"]}, motion[..., :cfg.motion_input_dim],
                                deterministic=deterministic, rngs=None if deterministic else {"dropout": rng})
        recon = decoder.apply({"params": params["movement_decoder"]}, latents)
        loss_rec = jnp.mean(jnp.abs(recon - motion))
        loss_sparsity = jnp.mean(jnp.abs(latents))
        loss_smooth = jnp.mean(jnp.abs(latents[:, 1:] - latents[:, :-1]))
        loss = loss_rec + lambda_sparsity * loss_sparsity + lambda_smooth * loss_smooth
        return loss, {"loss_rec": loss_rec, "loss_sparsity": loss_sparsity, "loss_smooth": loss_smooth}

    def loss_fn(params, extra, batch, rng):
        chex.assert_rank(batch["motion"], 3)
        loss, metrics = forward(params, batch["motion"], rng)
        return loss, (extra, metrics)

    loss_fn.forward = forward
    return loss_fn


def make_matching_loss_fn(cfg: EvaluatorConfig, margin: float, freeze_movement: bool = True):
    """loss_fn(params {"text_encoder", "motion_encoder", "movement_encoder"}, extra, batch, rng) for
    `make_update_fn`: `contrastive_loss` of the batch's pairs and shifted negatives. A frozen movement encoder
    runs without dropout behind a stop_gradient (the reference's eval mode and detach)."""

    def loss_fn(params, extra, batch, rng):
        movement = params["movement_encoder"]
        if freeze_movement:
            movement = jax.lax.stop_gradient(movement)
        encoders = dict(params, movement_encoder=movement)
        motion_emb = embed_motions(cfg, encoders, batch["motion"], batch["length"],
                                   deterministic=freeze_movement, dropout_rng=None if freeze_movement else rng)
        text_emb = embed_texts(cfg, encoders, batch["word_embs"], batch["pos_onehot"], batch["sent_len"])
        loss, metrics = contrastive_loss(text_emb, motion_emb, batch["negative_index"], batch["negative_weight"],
                                         margin)
        return loss, (extra, metrics)

    return loss_fn


def _group_optimizer(optim) -> optax.GradientTransformation:
    return optimizer_from_config(optim)[0]


def matching_optimizer(optim, freeze_movement: bool = True) -> optax.GradientTransformation:
    """One AdamW (+ global-norm clipping at `optim.grad_clip`) per encoder, as the reference's one Adam and one
    `clip_grad_norm_(0.5)` per network; the frozen movement encoder gets no update at all."""
    transforms = {"text_encoder": _group_optimizer(optim), "motion_encoder": _group_optimizer(optim),
                  "movement_encoder": optax.set_to_zero() if freeze_movement else _group_optimizer(optim)}
    return optax.multi_transform(transforms, {name: name for name in transforms})


# ----------------------------------------------------------------------------------------------------------
# validation


def make_matching_eval_fn(cfg: EvaluatorConfig, items: Mapping[str, Any], pool_size: int, chunk: int,
                          margin: float, on_eval: Optional[Callable[[Any, dict], None]] = None):
    """eval_fn(state) -> {"r_precision_top1/2/3", "matching_score", "loss", "loss_pos", "loss_neg"} over the
    validation rows `items` (pools of `pool_size` consecutive rows; the negative of row i is row i+1).
    `on_eval(state, metrics)` runs after each evaluation (here: writing the evaluator folder)."""
    arrays = {key: np.asarray(items[key]) for key in ("motion", "length", "word_embs", "pos_onehot", "sent_len")}
    total = len(arrays["length"])

    @jax.jit
    def forward(params, batch):
        text = embed_texts(cfg, params, batch["word_embs"], batch["pos_onehot"], batch["sent_len"])
        motion = embed_motions(cfg, params, batch["motion"], batch["length"])
        return text, motion

    def eval_fn(state) -> dict:
        texts, motions = [], []
        for start in range(0, total, chunk):
            part = {key: value[start:start + chunk] for key, value in arrays.items()}
            count = len(part["length"])
            if count < chunk:  # one compilation: pad by repeating the last row
                part = {key: np.concatenate([value, np.repeat(value[-1:], chunk - count, axis=0)])
                        for key, value in part.items()}
            text, motion = jax.device_get(forward(state.params, part))
            texts.append(text[:count])
            motions.append(motion[:count])
        text_emb, motion_emb = np.concatenate(texts), np.concatenate(motions)
        result = r_precision(text_emb, motion_emb, top_k=3, pool_size=pool_size)
        accuracy = np.asarray(result.accuracy)
        loss, parts = contrastive_loss(jnp.asarray(text_emb), jnp.asarray(motion_emb),
                                       jnp.asarray((np.arange(total) + 1) % total), None, margin)
        metrics = {f"r_precision_top{k + 1}": float(accuracy[k]) for k in range(3)}
        metrics["matching_score"] = float(result.matching_distance)
        metrics["loss"] = float(loss)
        metrics.update({key: float(value) for key, value in parts.items()})
        if on_eval is not None:
            on_eval(state, metrics)
        return metrics

    return eval_fn


# ----------------------------------------------------------------------------------------------------------
# the stage


def _schedule(optim):
    return optimizer_from_config(optim)[1]


def _split_sha256(dataset: HumanML3DDataset) -> str:
    return hashlib.sha256((Path(dataset.root) / f"{dataset.split}.txt").read_bytes()).hexdigest()


def _word_source(config) -> dict:
    source = config.words.source
    if source != MINILM_SOURCE:
        source = str(Path(source).absolute())
    return {"source": source, "data_root": str(Path(config.data.root).absolute()),
            "split": config.data.train_split}


def cached_word_vectors(workdir: Path, config, train_set: HumanML3DDataset) -> tuple[WordVectorizer, dict]:
    """The run's word vectors and what they were made from: WORKDIR/word_vectors/ when it was made from the
    same source (`config.words.source`, data root, train split), else built by `word_vectorizer_for` and
    stored there, so a resumed run encodes captions exactly as before. The record (source.json) also holds
    the SHA-256 of the MiniLM weights for the "minilm" source. A stored folder that cannot be read (a damaged
    source.json, words.json or vectors.npy, vectors of another shape than recorded) is one warning line naming
    the file, and is built and stored anew."""

    from t2lm_jax.evaluator.static_vectors import VECTORS_FILE, WORDS_FILE
    from t2lm_jax.files import MANIFEST, written_entries

    def damaged(message: str) -> None:  # one line: the message names the file
        warn_line(f"{message}; rebuilding the word vectors", __name__)

    folder = workdir / WORDS_SUBDIR
    wanted = _word_source(config)
    source_path = folder / WORDS_SOURCE_FILE
    if source_path.is_file():
        try:
            stored = json.loads(source_path.read_text(encoding="utf-8"))
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as error:
            damaged(f"word-vector record {source_path} cannot be read: {error}")
            stored = None
        else:
            if not isinstance(stored, dict):
                damaged(f"word-vector record {source_path} is not a JSON object")
                stored = None
        if stored is not None and {key: stored.get(key) for key in wanted} == wanted:
            try:
                vectorizer = load_word_vectors(folder)
            except T2LMError as error:
                damaged(str(error))
            else:
                recorded = (stored.get("vocabulary_size"), stored.get("dim"))
                if recorded != (len(vectorizer), vectorizer.dim):
                    damaged(f"word vectors {folder / VECTORS_FILE}: {len(vectorizer)} words of {vectorizer.dim}-d "
                            f"vectors, {source_path} records {recorded[0]} of {recorded[1]}-d")
                elif not np.all(np.isfinite(vectorizer.vectors)):
                    damaged(f"word vectors {folder / VECTORS_FILE} hold non-finite values")
                else:
                    return vectorizer, stored
        elif stored is not None:
            logger.info("%s was made from other sources; rebuilding the word vectors", folder)
    vectorizer = word_vectorizer_for(config.words.source, train_set)
    record = dict(wanted, vocabulary_size=len(vectorizer), dim=vectorizer.dim)
    if config.words.source == MINILM_SOURCE:
        record["text_weights_sha256"] = default_minilm_encoder().weights_hash
    if folder.is_dir() and written_entries(folder) is None:  # a damaged manifest: the folder's own files go
        for name in (WORDS_FILE, VECTORS_FILE, WORDS_SOURCE_FILE, MANIFEST):  # (anything else stays, and is
            (folder / name).unlink(missing_ok=True)  # refused below as not written by t2lm)
    with staged_folder(folder, overwrite=True, what="word-vector folder") as staging:
        save_word_vectors(staging, vectorizer)
        (staging / WORDS_SOURCE_FILE).write_text(json.dumps(record, indent=2, sort_keys=True) + "\n")
    return vectorizer, record


def _check_batch(batch_size: int, mesh, flag: str) -> None:
    if batch_size % mesh.size:
        raise T2LMError(f"{flag}={batch_size} is not divisible by {mesh.size} devices")


def _run_decomp(config, workdir: Path, cfg: EvaluatorConfig, train_set, val_set, mesh, seed: int):
    """Phase 1 (in WORKDIR/decomp); returns the trained movement encoder parameters (None when
    `config.decomp.steps` is 0: the matching phase then starts from freshly initialised ones)."""
    decomp = config.decomp
    init_rng = jax.random.PRNGKey(seed)
    if decomp.steps <= 0:
        logger.info("evaluator: no movement-autoencoder phase (--config.decomp.steps=%d)", decomp.steps)
        return None
    window = int(decomp.window)
    if window < 2 * DOWNSAMPLING or window % DOWNSAMPLING:
        raise T2LMError(f"--config.decomp.window={window} must be a multiple of {DOWNSAMPLING} frames, at least "
                        f"{2 * DOWNSAMPLING}")
    _check_batch(decomp.batch_size, mesh, "--config.decomp.batch_size")
    train_windows = MotionWindows.from_dataset(train_set, window=window)
    val_windows = MotionWindows(list(val_set.motions.values()), train_set.mean, train_set.std,
                                list(val_set.motions), window)
    val_batch = eval_windows(val_windows, window=window, max_items=decomp.val_items)
    decoder = MovementConvDecoder(config.model.dim_movement_dec_hidden, cfg.dim_pose)

    def init_fn(rng):
        encoder_rng, decoder_rng = jax.random.split(rng)
        encoder = init_evaluator(cfg, encoder_rng)["movement_encoder"]
        latents = jnp.zeros((1, 2, cfg.dim_movement_latent))
        return {"movement_encoder": encoder, "movement_decoder": decoder.init(decoder_rng, latents)["params"]}, {}

    optimizer = _group_optimizer(decomp)
    state, state_sharding = create_train_state(init_fn, optimizer, init_rng, mesh)
    loss_fn = make_decomp_loss_fn(cfg, config.model.dim_movement_dec_hidden, decomp.lambda_sparsity,
                                  decomp.lambda_smooth)
    update = make_update_fn(loss_fn, optimizer, mesh, state_sharding, batch_sharding(mesh),
                            learning_rate_fn=_schedule(decomp))
    forward = jax.jit(lambda params, motion: loss_fn.forward(params, motion, None))

    def eval_fn(state):
        totals, count = {}, 0
        motions = val_batch["motion"]
        for start in range(0, len(motions), decomp.batch_size):
            part = motions[start:start + decomp.batch_size]
            loss, metrics = jax.device_get(forward(state.params, part))
            for key, value in dict(metrics, loss=loss).items():
                totals[key] = totals.get(key, 0.0) + float(value) * len(part)
            count += len(part)
        return {key: value / count for key, value in totals.items()}

    rows = local_rows(batch_sharding(mesh), decomp.batch_size)

    def batch_fn(step):
        batch = vqvae_batch(train_windows, seed, step, decomp.batch_size, window=window, speed_range=None,
                            mirror_prob=0.0, weighting="length", rows=rows)
        return {"motion": batch["motion"]}

    logger.info("evaluator phase 1 (movement autoencoder): %d train motions, %d validation windows of %d frames",
                len(train_windows), len(val_batch["motion"]), window)
    loop = LoopConfig(workdir=str(workdir / DECOMP_SUBDIR), total_steps=int(decomp.steps),
                      log_every=decomp.log_every, eval_every=decomp.eval_every,
                      checkpoint_every=decomp.checkpoint_every, keep=config.train.keep,
                      progress=config.train.progress)
    state = run_training(loop, state, update, batch_fn, eval_fn, config=config,
                         shard_fn=lambda batch: shard_batch(batch, mesh))
    return jax.device_get(state.params["movement_encoder"])


def _info(config, train_set, val_set, vectorizer, words: dict, step: int, metrics: Optional[dict]) -> dict:
    info = {
        "format": INFO_FORMAT,
        "step": int(step),
        "data_root": str(Path(train_set.root).absolute()),
        "train_split": train_set.split,
        "train_split_sha256": _split_sha256(train_set),
        "train_entries": len(train_set),
        "val_split": val_set.split,
        "joints_num": train_set.joints_num,
        "feat_bias": float(config.data.feat_bias),
        "words_source": words["source"],
        "vocabulary_size": len(vectorizer),
        "word_dim": vectorizer.dim,
        "decomp_steps": int(max(config.decomp.steps, 0)),
        "movement_encoder": "frozen after the movement-autoencoder phase" if config.match.freeze_movement
        else "trained jointly with the matching loss",
        "margin": float(config.loss.margin),
        "seed": int(config.seed),
    }
    if "text_weights_sha256" in words:
        info["text_weights_sha256"] = words["text_weights_sha256"]
    if metrics:
        info["val"] = {key: float(value) for key, value in metrics.items()}
    return info


def write_evaluator_folder(out: Path, cfg: EvaluatorConfig, params, train_set, vectorizer, info: dict) -> Path:
    """Writes the evaluator folder `out` atomically (a staged sibling folder renamed into place)."""
    with staged_folder(out, overwrite=True, what="evaluator folder") as staging:
        save_evaluator(staging, cfg, params, train_set.mean, train_set.std, vectorizer, info)
    return out


def train_and_evaluate(config, workdir: str | os.PathLike) -> Any:
    """Trains the evaluator of `config` in `workdir` (both phases, resuming from the newest checkpoints) and
    writes WORKDIR/evaluator/; returns the final matching train state."""
    workdir = Path(workdir)
    data = config.data
    dataset = functools.partial(HumanML3DDataset, data.root, joints_num=data.joints_num, normalize="evaluator",
                                feat_bias=data.feat_bias, max_motion_length=data.max_motion_length,
                                unit_length=config.model.unit_length)
    train_set = dataset(split=data.train_split)
    val_set = dataset(split=data.val_split)
    if not 0.0 <= data.shorten_prob <= 1.0:
        raise T2LMError(f"--config.data.shorten_prob={data.shorten_prob} must lie in [0, 1]")
    pool_size = int(config.eval.pool_size)
    if pool_size < 3:  # validation reports R-precision top-1..3
        raise T2LMError(f"--config.eval.pool_size={pool_size} must be at least 3 (R-precision top-1..3)")
    if min(len(val_set), config.eval.max_items) < pool_size:
        raise T2LMError(f"--config.data.val_split={data.val_split}: {len(val_set)} usable entries in "
                        f"{data.root} (at most --config.eval.max_items={config.eval.max_items} used), fewer than "
                        f"one R-precision pool of --config.eval.pool_size={pool_size}")
    mesh = make_mesh()
    _check_batch(data.batch_size, mesh, "--config.data.batch_size")
    vectorizer, words = cached_word_vectors(workdir, config, train_set)
    cfg = evaluator_config_from(config, train_set.feature_dim, vectorizer.dim)
    seed = int(config.seed)

    movement_params = _run_decomp(config, workdir, cfg, train_set, val_set, mesh, seed)

    freeze = bool(config.match.freeze_movement)

    def init_fn(rng):
        params = init_evaluator(cfg, rng)
        if movement_params is not None:
            params = dict(params, movement_encoder=jax.tree.map(jnp.asarray, movement_params))
        return params, {}

    optimizer = matching_optimizer(config.optim, freeze)
    state, state_sharding = create_train_state(init_fn, optimizer, jax.random.PRNGKey(seed + 1), mesh)
    update = make_update_fn(make_matching_loss_fn(cfg, config.loss.margin, freeze), optimizer, mesh,
                            state_sharding, batch_sharding(mesh), learning_rate_fn=_schedule(config.optim))
    rows = local_rows(batch_sharding(mesh), data.batch_size)

    def batch_fn(step: int) -> dict:
        # This process's rows of the whole batch (negative_index counts in the whole batch); the batch is built
        # whole since its negatives pair rows across it.
        batch = matching_batch(train_set, vectorizer, seed, step, data.batch_size,
                               max_motion_length=data.max_motion_length, shorten_prob=data.shorten_prob,
                               unit_length=cfg.unit_length, max_text_len=cfg.max_text_len,
                               exclude_same_text=bool(config.loss.exclude_same_text))
        return {key: value[rows] for key, value in batch.items()}

    items = validation_items(val_set, vectorizer, seed, int(config.eval.max_items),
                             max_motion_length=data.max_motion_length, shorten_prob=data.shorten_prob,
                             unit_length=cfg.unit_length, max_text_len=cfg.max_text_len)
    out = workdir / EVALUATOR_SUBDIR
    last_metrics: dict = {}

    def on_eval(state, metrics):
        last_metrics.clear()
        last_metrics.update(metrics)
        step = int(jax.device_get(state.step))
        write_evaluator_folder(out, cfg, state.params, train_set, vectorizer,
                               _info(config, train_set, val_set, vectorizer, words, step, metrics))

    eval_fn = make_matching_eval_fn(cfg, items, pool_size, chunk=pool_size, margin=config.loss.margin,
                                    on_eval=on_eval)
    logger.info("evaluator phase 2 (matching): %d train entries, %d validation rows, %d-d word vectors (%s), "
                "%d devices", len(train_set), len(items["length"]), vectorizer.dim, config.words.source, mesh.size)
    loop = LoopConfig(workdir=str(workdir), **config.train.to_dict())
    state = run_training(loop, state, update, batch_fn, eval_fn, config=config,
                         shard_fn=lambda batch: shard_batch(batch, mesh))
    step = int(jax.device_get(state.step))
    info_path = out / "info.json"
    written_step = None
    if info_path.is_file():
        try:
            written_step = json.loads(info_path.read_text()).get("step")
        except (OSError, json.JSONDecodeError):
            written_step = None
    if written_step != step:  # e.g. a resumed run that had nothing left to train
        write_evaluator_folder(out, cfg, state.params, train_set, vectorizer,
                               _info(config, train_set, val_set, vectorizer, words, step, last_metrics or None))
    logger.info("evaluator folder: %s", out)
    return state
