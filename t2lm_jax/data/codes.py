"""Code sets: the code sequences of a dataset's motion windows and the captions that describe them, computed once
for the text-to-code stage and stored beside its run (`t2lm_jax.train.text2code`).

Windows: every entry of the split in augmented variants, in this order: entries, then (plain, mirrored) with
`mirror`, then the start offsets `offsets` (frames; a shift by less than l frames gives another code sequence).
A window is the longest positive multiple of l frames that fits, at most `max_frames`. A mirrored window is the
left-right mirrored motion (`mirror_features`) described by its mirrored captions. Each (window, caption) pair
is one training item.

What encodes and what embeds is passed in, so that this data step knows no model:
  encoder: has `frames_per_code` (l), `num_books` (K), `mean` / `std` [D] (the normalisation it was trained
           with) and `encode(normalized float32 [B, T, D]) -> codes int [B, T / l, K]`;
  embed:   `embed(texts) -> (embedding float32 [N, text_dim], token_states [N, L, token_dim] | None,
           token_mask bool [N, L] | None)`;
  sources: what the encoder and the embedding were made from (JSON values), recorded in the set's meta.

A stored set (`cached_code_set`) is reused only when its meta equals the meta of a fresh one: the sources, the
split file and every caption's text included. A stored set that cannot be read (random bytes, a truncated
file, arrays that do not fit together) is one warning line naming the file, and is computed and stored anew.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import logging
from pathlib import Path
from typing import Callable, Mapping, Optional, Protocol, Sequence

import numpy as np
from tqdm.auto import tqdm

from t2lm_jax.data.batching import mirror_permutation
from t2lm_jax.data.humanml3d import HumanML3DDataset
from t2lm_jax.errors import T2LMError, first_line, warn_line
from t2lm_jax.files import atomic_write

logger = logging.getLogger("t2lm_jax.data")

CODES_FORMAT = "t2lm_jax.codes/1"
ENCODE_BATCH = 32  # windows per encoder call (padded by repetition: one compilation per window length)

Embed = Callable[[Sequence[str]], "tuple[np.ndarray, Optional[np.ndarray], Optional[np.ndarray]]"]


class WindowEncoder(Protocol):
    """What `encode_windows` needs of a motion encoder (a trained VQ-VAE: `train.text2code.VQVAERun`)."""

    frames_per_code: int
    num_books: int
    mean: np.ndarray
    std: np.ndarray

    def encode(self, normalized: np.ndarray) -> np.ndarray: ...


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
        """{"codes" int32 [B, S, K], "lengths" int32 [B], "text_emb" float32 [B, text_dim]; "token_states"
        float32 [B, L, token_dim] and "token_mask" bool [B, L] when the set has token states} of item indices."""
        variants = self.item_variant[items]
        rows = self.item_text[items]
        batch = {"codes": self.codes[variants].astype(np.int32), "lengths": self.lengths[variants],
                 "text_emb": self.text_emb[rows]}
        if self.token_states is not None:
            batch.update(token_states=self.token_states[rows].astype(np.float32), token_mask=self.token_mask[rows])
        return batch

    def save(self, path: Path) -> None:
        tokens = {} if self.token_states is None else {"token_states": self.token_states,
                                                         "token_mask": self.token_mask}
        with atomic_write(path) as handle:
            np.savez(handle, codes=self.codes, lengths=self.lengths, item_variant=self.item_variant,
                     item_text=self.item_text, texts=np.array(self.texts, dtype=str), text_emb=self.text_emb,
                     meta=np.array(json.dumps(self.meta, sort_keys=True)), **tokens)

    @classmethod
    def load(cls, path: Path) -> "CodeSet":
        """The set `save` wrote to `path`; T2LMError "code set PATH cannot be read: ..." when the file is not such
        a set (not an .npz of these arrays, cut short, arrays whose shapes or types do not fit together)."""
        try:
            with np.load(path, allow_pickle=False) as data:
                tokens = (data["token_states"], data["token_mask"]) if "token_states" in data.files else (None, None)
                texts = data["texts"]
                if texts.ndim != 1 or texts.dtype.kind != "U":
                    raise ValueError(f"texts of shape {texts.shape} and dtype {texts.dtype}, expected text [T]")
                code_set = cls(data["codes"], data["lengths"], data["item_variant"], data["item_text"],
                               [str(text) for text in texts], data["text_emb"], json.loads(str(data["meta"])),
                               *tokens)
            problem = code_set._problem()
        except Exception as error:  # noqa: BLE001 - zip, npy, key and JSON errors of a damaged file alike
            problem = first_line(error, limit=None)
        if problem is not None:
            raise T2LMError(f"code set {path} cannot be read: {problem}")
        return code_set

    def _problem(self) -> str | None:
        """What makes these arrays no code set (None when they are one): the shapes and types of the class doc."""
        def integers(array, ndim):
            return array.ndim == ndim and array.dtype.kind in "iu"

        if not integers(self.codes, 3) or (self.codes.size and self.codes.min() < 0):
            return f"codes of shape {self.codes.shape} and dtype {self.codes.dtype}, expected codes >= 0 [V, S, K]"
        variants, steps = self.codes.shape[:2]
        if not integers(self.lengths, 1) or len(self.lengths) != variants or not variants:
            return f"lengths of shape {self.lengths.shape}, expected [{variants}] integers (V >= 1)"
        if self.lengths.min() < 1 or self.lengths.max() > steps:
            return f"lengths outside 1..{steps}"
        if not integers(self.item_variant, 1) or not integers(self.item_text, 1) \
                or self.item_variant.shape != self.item_text.shape or not len(self.item_variant):
            return (f"items of shapes {self.item_variant.shape} and {self.item_text.shape}, expected two equal [N] "
                    f"integer arrays (N >= 1)")
        if self.item_variant.min() < 0 or self.item_variant.max() >= variants:
            return f"item_variant outside 0..{variants - 1}"
        if self.item_text.min() < 0 or self.item_text.max() >= len(self.texts):
            return f"item_text outside 0..{len(self.texts) - 1}"
        if self.text_emb.ndim != 2 or self.text_emb.dtype.kind != "f" or len(self.text_emb) != len(self.texts):
            return f"text_emb of shape {self.text_emb.shape} and dtype {self.text_emb.dtype}, expected floats " \
                   f"[{len(self.texts)}, text_dim]"
        if not np.all(np.isfinite(self.text_emb)):
            return "non-finite text_emb"
        if not isinstance(self.meta, dict) or "frames_per_code" not in self.meta:
            return "meta is not a code set's record"
        if self.token_states is not None:
            states, mask = self.token_states, self.token_mask
            if states.ndim != 3 or states.dtype.kind != "f" or len(states) != len(self.texts) \
                    or mask.dtype != bool or mask.shape != states.shape[:2]:
                return f"token states of shape {states.shape} ({states.dtype}) and mask of shape {mask.shape} " \
                       f"({mask.dtype}), expected floats [{len(self.texts)}, L, D] and bools [{len(self.texts)}, L]"
        return None


def _windows(length: int, offsets: Sequence[int], frames_per_code: int, max_frames: int):
    """(offset, frames) windows of a motion of `length` frames: frames a positive multiple of
    frames_per_code, at most max_frames."""
    for offset in offsets:
        frames = min((length - offset) // frames_per_code * frames_per_code, max_frames)
        if frames >= frames_per_code:
            yield offset, frames


def encode_windows(dataset: HumanML3DDataset, encoder: WindowEncoder, offsets: Sequence[int] = (0,),
                   mirror: bool = False, max_frames: int = 196,
                   progress: bool = True) -> tuple[np.ndarray, np.ndarray, list]:
    """Codes of every window of `dataset` (raw features, normalised here with the encoder's Mean/Std). Returns
    (codes int16 [V, max_frames / l, K], lengths int32 [V], captions): captions[v] are the caption strings of
    window v (mirrored for mirrored windows)."""
    frames_per_code = encoder.frames_per_code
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
    codes = np.zeros((len(windows), max_frames // frames_per_code, encoder.num_books), np.int16)
    lengths = np.array([frames // frames_per_code for *_, frames in windows], np.int32)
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
                motions.append((np.asarray(raw, np.float32) - encoder.mean) / encoder.std)
            motions += [motions[-1]] * (ENCODE_BATCH - len(motions))  # fixed batch: one compile per length
            batch_codes = np.asarray(encoder.encode(np.stack(motions)))
            codes[part, :frames // frames_per_code] = batch_codes[:len(part)]
            bar.update(len(part))
    bar.close()
    return codes, lengths, captions


def code_set_meta(dataset: HumanML3DDataset, frames_per_code: int, offsets: Sequence[int], mirror: bool,
                  max_frames: int, sources: Mapping) -> dict:
    """What a code set depends on: `sources`, the split file, every caption's text and the window options."""
    split_file = Path(dataset.root) / f"{dataset.split}.txt"
    captions = hashlib.sha256()
    for entry in dataset.entries:
        for caption in entry.captions:
            captions.update(caption.caption.encode("utf-8") + b"\n")
    return {
        **sources,
        "format": CODES_FORMAT,
        "data_root": str(Path(dataset.root).absolute()),
        "split": dataset.split,
        "split_sha256": hashlib.sha256(split_file.read_bytes()).hexdigest(),
        "offsets": [int(o) for o in offsets],
        "mirror": bool(mirror),
        "max_frames": int(max_frames),
        "frames_per_code": int(frames_per_code),
        "captions_sha256": captions.hexdigest(),
    }


def build_code_set(dataset: HumanML3DDataset, encoder: WindowEncoder, embed: Embed, sources: Mapping,
                   offsets: Sequence[int], mirror: bool, max_frames: int, progress: bool = True,
                   meta: Optional[dict] = None) -> CodeSet:
    """Encodes the windows of `dataset` (`encode_windows`) and embeds their captions, each once (`embed`);
    `meta`: its `code_set_meta` when the caller has it already."""
    codes, lengths, captions = encode_windows(dataset, encoder, offsets, mirror, max_frames, progress)
    texts = list(dict.fromkeys(text for texts in captions for text in texts))
    position = {text: row for row, text in enumerate(texts)}
    item_variant = np.array([v for v, texts_v in enumerate(captions) for _ in texts_v], np.int32)
    item_text = np.array([position[text] for texts_v in captions for text in texts_v], np.int32)
    logger.info("embedding %d captions", len(texts))
    embedding, token_states, token_mask = embed(texts)
    if token_states is not None:
        token_states = np.asarray(token_states).astype(np.float16)
    if meta is None:
        meta = code_set_meta(dataset, encoder.frames_per_code, offsets, mirror, max_frames, sources)
    return CodeSet(codes, lengths, item_variant, item_text, texts, np.asarray(embedding, np.float32), meta,
                   token_states, token_mask)


def cached_code_set(path: Path, dataset: HumanML3DDataset, encoder: WindowEncoder, embed: Embed,
                    sources: Mapping, offsets: Sequence[int], mirror: bool, max_frames: int,
                    progress: bool = True) -> CodeSet:
    """The code set stored at `path` when it was made from the same sources; otherwise builds and stores it."""
    meta = code_set_meta(dataset, encoder.frames_per_code, offsets, mirror, max_frames, sources)
    if path.is_file():
        try:
            stored = CodeSet.load(path)
        except T2LMError as error:  # derived data: computed again, and the file replaced
            warn_line(f"{error}; computing it again", __name__)
            stored = None
        if stored is not None and stored.meta == meta:
            logger.info("reusing %s (%d windows, %d items)", path, len(stored.lengths), len(stored))
            return stored
        if stored is not None:
            logger.info("%s was made from other sources; recomputing it", path)
    code_set = build_code_set(dataset, encoder, embed, sources, offsets, mirror, max_frames, progress, meta)
    path.parent.mkdir(parents=True, exist_ok=True)
    code_set.save(path)
    return code_set


__all__ = ["CODES_FORMAT", "CodeSet", "WindowEncoder", "build_code_set", "cached_code_set", "code_set_meta",
           "encode_windows"]
