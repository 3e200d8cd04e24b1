"""What a model knows, stored with it: the text side of its training data as a compact caption index, and the
"understood as" verdict of a sentence against it.

    DIR/captions.safetensors   written by `t2lm export` (optional; a model folder without it generates as
                               before, without verdicts), read on first use only

The index holds the training captions (the code set's own: every caption the text-to-code model was trained on,
mirrored ones included) embedded by the model's text backbone, each with the family and attributes the corpus
records for it (`caption_labels`: the starter corpus's metadata.json; a HumanML3D folder has none, then
captions only). Captions whose embeddings are within `merge_above` cosine of one already kept are dropped
(near-duplicate phrasings); the kept embeddings are stored in a `dims`-dimensional principal subspace as int8
rows with one scale each:

    score(q, c) = q . mean + (q B^T) . (scale_c * code_c)    ~ cos(q, c) for unit q, c

(`mean` the kept embeddings' mean, `B` [dims, D] the top principal directions of the kept embeddings around it).
A sentence's score is its largest over the index; it is *known* when the score is >= the threshold recorded in
the file, *outside what this model learned* otherwise. The threshold is calibrated (`calibrate_threshold`) by
experiments/understanding.py on held-out sentences of the trained families and on sentences of actions the
corpus does not have, and written into the file (`with_calibration`); an index without one gives neighbours and
no verdict (`known` None).

The index is not part of the model's fingerprint (model.json and the two weight files): adding or recalibrating
it does not change what an edited motion is checked against.
"""

from __future__ import annotations

import dataclasses
import json
import os
import zlib
from pathlib import Path
from typing import Mapping, Sequence

import numpy as np

from t2lm_jax.errors import T2LMError, first_line, warn_line

INDEX_FILE = "captions.safetensors"
INDEX_FORMAT = "t2lm_jax.captions/1"
NEAREST = 3
SIDE_SWAP = {"left": "right", "right": "left"}


@dataclasses.dataclass(frozen=True)
class Neighbour:
    """A training caption near a sentence: its text, the index score, its family (None where the corpus
    records none) and attributes (what every motion it describes shares)."""

    caption: str
    similarity: float
    family: str | None
    attributes: dict

    def describe(self) -> str:
        return f"'{self.caption}' {self.similarity:.2f}"


@dataclasses.dataclass(frozen=True)
class Understanding:
    """How the model understood a sentence: its `NEAREST` nearest training captions (best first) and the
    verdict: known True / False (outside what this model learned), None when the index has no threshold."""

    nearest: tuple[Neighbour, ...]
    known: bool | None

    @property
    def score(self) -> float:
        return self.nearest[0].similarity if self.nearest else float("nan")

    @property
    def family(self) -> str | None:
        return self.nearest[0].family if self.nearest else None

    def note(self) -> str | None:
        """The viewer's note for a flagged sentence (None for a known one or without a verdict)."""
        if self.known is not False:
            return None
        return f"outside what this model learned; nearest: {self.nearest[0].describe()}"

    def flag_line(self, where: str, text: str) -> str | None:
        """The console line for a flagged sentence: "sentence 3 'TEXT' is outside what this model learned;
        nearest: 'CAPTION' 0.61" (None for a known one)."""
        if self.known is not False:
            return None
        return f"{where} '{text}' is {self.note()}"

    def to_json(self) -> dict:
        return {"understood_as": [{"caption": n.caption, "similarity": round(float(n.similarity), 4),
                                   "family": n.family, "attributes": n.attributes} for n in self.nearest],
                "known": self.known}

    @classmethod
    def from_json(cls, entry: Mapping, where: str) -> "Understanding | None":
        """The understanding stored in a segments.json sentence (None when it has none); T2LMError naming
        `where` for a malformed one."""
        if "understood_as" not in entry and "known" not in entry:
            return None
        try:
            nearest = tuple(Neighbour(str(n["caption"]), float(n["similarity"]),
                                      None if n.get("family") is None else str(n["family"]),
                                      dict(n.get("attributes") or {})) for n in entry["understood_as"])
            known = entry.get("known")
            if known is not None and not isinstance(known, bool):
                raise TypeError(f"known must be true, false or null, got {known!r}")
        except (KeyError, TypeError, ValueError, AttributeError) as error:
            raise T2LMError(f"{where}: not an understood_as entry ({type(error).__name__}: {error})") from None
        return cls(nearest, known)


def _mirrored(value):
    """Attributes of the left-right mirrored motion: every "left" / "right" value swapped."""
    if isinstance(value, dict):
        return {key: _mirrored(item) for key, item in value.items()}
    return SIDE_SWAP.get(value, value) if isinstance(value, str) else value


def _judged(family: str, params: Mapping) -> dict:
    """The judged attributes (the family spec's) of a motion's params; a composition's per part family."""
    from t2lm_jax.families import family_names, spec
    from t2lm_jax.families.compositions import is_composition, split_name

    if is_composition(family):
        return {part: _judged(part, params.get(part) or {}) for part in split_name(family)}
    if family not in family_names():
        return {}
    return {name: params[name] for name in spec(family).attributes if params.get(name) is not None}


def _shared(first: dict, second: dict) -> dict:
    """What two attribute dicts agree on (per part for a composition)."""
    out = {}
    for key, value in first.items():
        if key in second:
            if isinstance(value, dict) and isinstance(second[key], dict):
                out[key] = _shared(value, second[key])
            elif value == second[key]:
                out[key] = value
    return out


def caption_labels(data_root: str | os.PathLike, split: str = "train") -> dict[str, tuple[str | None, dict]]:
    """caption text -> (family, attributes) for every caption of the split's motions (and its mirrored
    caption, with the sides of the attributes swapped), from DATA/metadata.json where the corpus wrote one
    (`t2lm prepare`); a caption shared by motions of different families gets None, its attributes what all its
    motions share. {} for a folder without metadata (HumanML3D)."""
    from t2lm_jax.data.humanml3d import read_split, read_texts, text_path
    from t2lm_jax.files import read_json

    root = Path(data_root)
    if not (root / "metadata.json").is_file():
        return {}
    motions = read_json(root / "metadata.json", "corpus metadata").get("motions") or {}
    labels: dict[str, tuple[str | None, dict]] = {}

    def add(text: str, family: str | None, attributes: dict) -> None:
        if text not in labels:
            labels[text] = (family, attributes)
            return
        old_family, old_attributes = labels[text]
        labels[text] = (old_family if old_family == family else None,
                        _shared(old_attributes, attributes) if old_family == family else {})

    for motion_id in read_split(root, split):
        record = motions.get(motion_id) or {}
        path = text_path(root, motion_id)
        if not path.is_file():
            continue
        family = record.get("family")
        if family is None and record.get("clip"):
            attributes = {"clip": str(record["clip"])}
        else:
            attributes = _judged(family, record.get("params") or {}) if family else {}
        for caption in read_texts(path):
            add(caption.caption, family, attributes)
            add(caption.mirrored().caption, family, _mirrored(attributes))
    return labels


def merged_rows(embeddings: np.ndarray, merge_above: float, chunk: int = 1024) -> np.ndarray:
    """Indices of the rows kept when every row within `merge_above` cosine of an earlier kept row is dropped
    (greedy, in order); rows are unit vectors."""
    kept_rows: list[int] = []
    kept = np.zeros((0, embeddings.shape[1]), np.float32)
    for start in range(0, len(embeddings), chunk):
        block = embeddings[start:start + chunk]
        close = (block @ kept.T).max(axis=1) >= merge_above if len(kept) else np.zeros(len(block), bool)
        new: list[int] = []
        for row in np.flatnonzero(~close):
            if new and float((block[new] @ block[row]).max()) >= merge_above:
                continue
            new.append(int(row))
        kept = np.concatenate([kept, block[new]])
        kept_rows.extend(start + row for row in new)
    return np.asarray(kept_rows, np.int64)


def _unit(vectors: np.ndarray) -> np.ndarray:
    vectors = np.asarray(vectors, np.float32)
    return vectors / np.maximum(np.linalg.norm(vectors, axis=-1, keepdims=True), 1e-12)


def _top_columns(row: np.ndarray, count: int) -> np.ndarray:
    """The columns of the `count` largest entries of `row`, largest first, ties by column (what a stable
    argsort of -row gives first), found among the entries at least the count-th largest only."""
    kth = np.partition(row, row.size - count)[row.size - count]
    candidates = np.flatnonzero(row >= kth)
    return candidates[np.argsort(-row[candidates], kind="stable")][:count]


@dataclasses.dataclass(frozen=True, eq=False)
class CaptionIndex:
    """The stored index (see the module doc). texts / families / attributes: the kept captions; mean [D],
    basis [dims, D], rows [N, dims] float32 (scale x int8 code, as stored); captions_total: how many captions
    the training set had before merging; threshold / calibration: the verdict's (None before calibration)."""

    texts: tuple[str, ...]
    families: tuple[str | None, ...]
    attributes: tuple[dict, ...]
    mean: np.ndarray
    basis: np.ndarray
    rows: np.ndarray
    backbone: str
    text_weights_sha256: str
    captions_total: int
    merge_above: float
    threshold: float | None = None
    calibration: dict | None = None

    def scores(self, queries: np.ndarray) -> np.ndarray:
        """float32 [B, N]: the score of each unit query [B, D] against every kept caption."""
        queries = _unit(queries)
        return (queries @ self.basis.T) @ self.rows.T + (queries @ self.mean)[:, None]

    def best_scores(self, queries: np.ndarray) -> np.ndarray:
        """float32 [B]: each query's score (its largest over the index)."""
        return self.scores(queries).max(axis=1)

    def understand(self, queries: np.ndarray, nearest: int = NEAREST) -> list[Understanding]:
        """The `Understanding` of each unit query [B, D] (embedded by the model's backbone)."""
        scores = self.scores(queries)
        count = min(nearest, scores.shape[1])
        out = []
        for row in scores:
            columns = _top_columns(row, count)
            neighbours = tuple(Neighbour(self.texts[c], float(row[c]), self.families[c], self.attributes[c])
                               for c in columns)
            known = None if self.threshold is None else bool(row[columns[0]] >= self.threshold)
            out.append(Understanding(neighbours, known))
        return out

    def families_known(self) -> dict[str, dict]:
        """family -> {"captions": count, "example": a caption, "attributes": {name: values seen}} of the
        index's labelled captions, in name order (DeepMimic clips as "clip NAME")."""
        out: dict[str, dict] = {}
        for text, family, attributes in zip(self.texts, self.families, self.attributes):
            name = family or (f"clip {attributes['clip']}" if "clip" in attributes else None)
            if name is None:
                continue
            entry = out.setdefault(name, {"captions": 0, "example": text, "attributes": {}})
            entry["captions"] += 1
            for key, value in attributes.items():
                if family and not isinstance(value, dict):
                    entry["attributes"].setdefault(key, set()).add(str(value))
        return {name: {**entry, "attributes": {key: sorted(values) for key, values in entry["attributes"].items()}}
                for name, entry in sorted(out.items())}

    def with_calibration(self, threshold: float, calibration: dict) -> "CaptionIndex":
        return dataclasses.replace(self, threshold=float(threshold), calibration=dict(calibration))

    # -- the file -------------------------------------------------------------------------------------------
    def save(self, path: str | os.PathLike) -> Path:
        """Writes the index to `path` atomically (float16 basis, int8 rows with float32 scales, labels as
        compressed JSON)."""
        from safetensors.numpy import save

        from t2lm_jax.files import write_bytes_atomic

        scales = np.maximum(np.abs(self.rows).max(axis=1), 1e-12) / 127.0
        codes = np.clip(np.round(self.rows / scales[:, None]), -127, 127).astype(np.int8)
        labels = json.dumps({"texts": list(self.texts), "families": list(self.families),
                             "attributes": list(self.attributes)}, ensure_ascii=False).encode("utf-8")
        tensors = {"mean": self.mean.astype(np.float32), "basis": self.basis.astype(np.float16),
                   "codes": codes, "scales": scales.astype(np.float32),
                   "labels": np.frombuffer(zlib.compress(labels, 9), np.uint8)}
        meta = {"format": INDEX_FORMAT, "backbone": self.backbone, "text_weights_sha256": self.text_weights_sha256,
                "captions_total": str(self.captions_total), "merge_above": repr(self.merge_above),
                "threshold": "" if self.threshold is None else repr(float(self.threshold)),
                "calibration": json.dumps(self.calibration)}
        path = Path(path)
        write_bytes_atomic(path, save(tensors, metadata=meta))
        return path

    @classmethod
    def load(cls, path: str | os.PathLike) -> "CaptionIndex":
        """The index stored at `path`; T2LMError naming the file for anything that is not one."""
        from safetensors import safe_open

        path = Path(path)
        try:
            with safe_open(str(path), framework="numpy") as stored:
                meta = stored.metadata() or {}
                tensors = {name: stored.get_tensor(name) for name in stored.keys()}
        except Exception as error:
            raise T2LMError(f"{path}: not a caption index ({first_line(error)})") from None
        try:
            if meta.get("format") != INDEX_FORMAT:
                raise ValueError(f"format {meta.get('format')!r}, expected {INDEX_FORMAT!r}")
            mean, basis = tensors["mean"].astype(np.float32), tensors["basis"].astype(np.float32)
            codes, scales = tensors["codes"], tensors["scales"].astype(np.float32)
            labels = json.loads(zlib.decompress(tensors["labels"].tobytes()).decode("utf-8"))
            texts, families, attributes = labels["texts"], labels["families"], labels["attributes"]
            dims, dim = basis.shape
            if mean.shape != (dim,) or codes.dtype != np.int8 or codes.shape[1:] != (dims,) \
                    or scales.shape != (len(codes),) or not len(texts) == len(families) == len(attributes) == len(codes):
                raise ValueError(f"arrays that do not fit together (mean {mean.shape}, basis {basis.shape}, codes "
                                 f"{codes.shape}, scales {scales.shape}, {len(texts)} captions)")
            if not len(codes):
                raise ValueError("no captions")
            arrays = (mean, basis, scales)
            if not all(np.isfinite(array).all() for array in arrays):
                raise ValueError("values that are not finite")
            threshold = float(meta["threshold"]) if meta.get("threshold") else None
            if threshold is not None and not np.isfinite(threshold):
                raise ValueError(f"threshold {threshold!r}")
            calibration = json.loads(meta.get("calibration") or "null")
            index = cls(tuple(str(text) for text in texts), tuple(None if f is None else str(f) for f in families),
                        tuple(dict(a) for a in attributes), mean, basis, codes.astype(np.float32) * scales[:, None],
                        str(meta["backbone"]), str(meta["text_weights_sha256"]), int(meta["captions_total"]),
                        float(meta["merge_above"]), threshold, calibration)
        except T2LMError:
            raise
        except Exception as error:  # KeyError, ValueError, zlib.error, UnicodeDecodeError, TypeError, ...
            raise T2LMError(f"{path}: not a caption index ({type(error).__name__}: {first_line(error)})") from None
        return index


def build_caption_index(texts: Sequence[str], embeddings: np.ndarray, labels: Mapping[str, tuple],
                        backbone: str, text_weights_sha256: str, merge_above: float = 0.95,
                        dims: int = 160) -> CaptionIndex:
    """The index of the training captions `texts` with their embeddings [N, D] (by the model's backbone) and
    `labels` (`caption_labels`; captions it lacks get none)."""
    embeddings = _unit(embeddings)
    if embeddings.ndim != 2 or len(embeddings) != len(texts) or not len(texts):
        raise T2LMError(f"caption index: {len(texts)} captions and embeddings of shape {embeddings.shape}")
    kept = merged_rows(embeddings, merge_above)
    vectors = embeddings[kept]
    mean = vectors.mean(axis=0)
    _, _, directions = np.linalg.svd(vectors - mean, full_matrices=False)
    basis = directions[:min(dims, len(directions))].astype(np.float16).astype(np.float32)  # as stored
    rows = (vectors - mean) @ basis.T
    chosen = [texts[row] for row in kept]
    return CaptionIndex(tuple(chosen), tuple(labels.get(text, (None, {}))[0] for text in chosen),
                        tuple(labels.get(text, (None, {}))[1] for text in chosen), mean.astype(np.float32),
                        basis, rows.astype(np.float32), backbone, text_weights_sha256, len(texts), float(merge_above))


def calibrate_threshold(known_scores: Sequence[float], outside_scores: Sequence[float],
                        min_known: float = 0.95, min_outside: float = 0.90) -> dict:
    """The verdict's threshold from the scores of sentences that should be known and of sentences outside the
    training data: among the cut points (midways between consecutive distinct scores) the one with the most
    sentences right (known >= it, outside < it), preferring those meeting both rates and, among equals, the
    middle one. Returns {"threshold", "known_rate", "outside_rate", "known", "outside", "met"}."""
    known, outside = np.asarray(known_scores, np.float64), np.asarray(outside_scores, np.float64)
    if not len(known) or not len(outside):
        raise T2LMError("calibration needs sentences of both kinds")
    values = np.unique(np.concatenate([known, outside]))
    cuts = np.concatenate([[values[0] - 1e-3], (values[1:] + values[:-1]) / 2, [values[-1] + 1e-3]])
    known_rate = (known[None, :] >= cuts[:, None]).mean(axis=1)
    outside_rate = (outside[None, :] < cuts[:, None]).mean(axis=1)
    met = (known_rate >= min_known) & (outside_rate >= min_outside)
    right = known_rate * len(known) + outside_rate * len(outside)
    pool = np.flatnonzero(met) if met.any() else np.arange(len(cuts))
    best = pool[right[pool] == right[pool].max()]
    choice = int(best[len(best) // 2])
    return {"threshold": float(cuts[choice]), "known_rate": float(known_rate[choice]),
            "outside_rate": float(outside_rate[choice]), "known": int(len(known)), "outside": int(len(outside)),
            "met": bool(met[choice])}


def read_caption_index(folder: str | os.PathLike, backbone: str | None = None,
                       text_weights_sha256: str | None = None) -> CaptionIndex | None:
    """The index of a model folder; None without one. A damaged one, or one of another text backbone, is one
    warning line naming the file and None (generation goes on without verdicts)."""
    path = Path(folder) / INDEX_FILE
    if not path.is_file():
        return None

    def unusable(problem: str) -> None:
        warn_line(f"{problem}; sentences get no 'understood as' verdict (rebuild it: t2lm export, then "
                  f"python3 experiments/understanding.py --model={folder})", __name__)

    try:
        index = CaptionIndex.load(path)
    except T2LMError as error:
        unusable(str(error))
        return None
    if (backbone is not None and index.backbone != backbone) or (
            text_weights_sha256 and index.text_weights_sha256 and index.text_weights_sha256 != text_weights_sha256):
        unusable(f"{path}: made with the text backbone {index.backbone!r} ({index.text_weights_sha256[:12]}), not "
                 f"the model's {backbone!r}")
        return None
    return index


__all__ = ["INDEX_FILE", "CaptionIndex", "Neighbour", "Understanding", "build_caption_index", "calibrate_threshold",
           "caption_labels", "merged_rows", "read_caption_index"]
