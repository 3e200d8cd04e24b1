"""The starter corpus: a text-labelled motion dataset built offline, in the HumanML3D layout.

`build_starter_corpus(out)` writes one folder (`humanml3d.write_folder` layout) with three sources:

* `size` procedural single-action motions `sp_000000`, ... (families from `procedural.families()`,
  chosen by a fixed weighted cycle; motion i from `np.random.default_rng([seed, i])`: a fresh
  `Body.sample(rng)`, then the family generator with the same rng; `caps.CAPTIONS_PER_MOTION` (6)
  captions from `default_rng([seed, i, 1])`). Splits `train`/`val`/`test` (80/10/10, stratified per
  family, a pure function of the index).
* the DeepMimic clips of pybullet (optional extra: skipped with a printed note if pybullet is
  missing), each with its left-right mirror ("M_" prefix) and random crops of the longer clips, in
  their own split `deepmimic`.
* `transitions` procedural sequences `tr_000` ... chaining 2 or 3 different actions of one body
  (`chain` + `realize`; a "sit" that starts seated only first, one that ends seated only last), in
  their own split `transitions`; each text file holds `caps.CAPTIONS_PER_MOTION` (6) whole-sequence
  captions and one line per segment with its time range; `transitions.json` lists per ID the
  segments' family, params, captions and frame ranges [start, end) in the stored (feature) frames.

`all` lists every motion. Mean/Std are over the single-action motions (train, val, test, deepmimic).
`metadata.json` records the source, family and params of every motion. new_joints holds the joints
recovered from the features (`features_to_joints`), as HumanML3D's script saves them.
"""

from __future__ import annotations

import dataclasses
import importlib.util
import json
import time
from pathlib import Path
from typing import Callable, Mapping, Optional, Sequence

import numpy as np
from tqdm import tqdm

from t2lm_jax.data import humanml3d as hml
from t2lm_jax.corpus import captions as caps
from t2lm_jax.errors import T2LMError
from t2lm_jax.files import check_output_folder

DEFAULT_SIZE = 3000
DEFAULT_TRANSITIONS = 32
# Clips are padded to a multiple of this many frames before `joints_to_features` (one compilation
# per bucket, ~3 s each on a 2-core CPU; the padded compute is ~1.5 ms per clip either way, measured:
# 300 clips of 40..196 frames took 11.1 s with 64-frame buckets, 3.3 s with 256).
LENGTH_BUCKET = 256
BLEND_FRAMES = 10
# Families drawn more often than once per cycle (more parameter combinations to cover).
FAMILY_WEIGHTS = {"walk": 2}
SPLIT_PATTERN = ("train",) * 8 + ("val", "test")
# Motions `HumanML3DDataset` keeps by default: 40 <= T < 200 (feature frames; it then takes windows of
# at most 196 frames).
READER_MIN_FRAMES, READER_MAX_FRAMES = 40, 200
# DeepMimic crops: clips with enough frames for a crop of at least this many joint frames.
CROP_MIN_FRAMES = READER_MIN_FRAMES + 1
MAX_CROPS_PER_CLIP = 3
TRANSITIONS_FILE = "transitions.json"
METADATA_FILE = "metadata.json"
_CAPTION_STREAM, _TRANSITION_STREAM, _CROP_STREAM = 1, 2, 3

Registry = Mapping[str, Callable]


# ----------------------------------------------------------------------------------------------------
# Procedural motions
# ----------------------------------------------------------------------------------------------------


def family_cycle(names: Sequence[str], weights: Mapping[str, int] = FAMILY_WEIGHTS) -> list[str]:
    """The fixed order families are drawn in: each name `weights.get(name, 1)` times, interleaved."""
    names = list(names)
    rounds = max([int(weights.get(n, 1)) for n in names] + [1])
    return [n for r in range(rounds) for n in names if int(weights.get(n, 1)) > r]


def split_of(index: int, cycle_length: int) -> str:
    """train/val/test of procedural motion `index`: 8/1/1 per 10 draws of each cycle position."""
    position, round_ = index % cycle_length, index // cycle_length
    return SPLIT_PATTERN[(round_ + position) % len(SPLIT_PATTERN)]


def _registry(registry: Optional[Registry]) -> dict:
    if registry is None:
        from t2lm_jax.corpus import families

        registry = families()
    registry = dict(registry)
    if not registry:
        raise T2LMError("no action families to build the starter corpus from")
    return registry


@dataclasses.dataclass
class GeneratedMotion:
    """One generated motion before feature extraction: world joints [T, 22, 3] and its captions."""

    motion_id: str
    family: str
    params: dict
    joints: np.ndarray
    captions: list
    split: str


def _public(params: dict) -> dict:
    return {k: v for k, v in params.items() if not str(k).startswith("_")}


def generate_procedural(seed: int, index: int, registry: Optional[Registry] = None) -> GeneratedMotion:
    """Procedural motion `index` of the corpus with this seed (independent of every other index)."""
    from t2lm_jax.corpus.body import Body, realize

    registry = _registry(registry)
    cycle = family_cycle(list(registry))
    family = cycle[index % len(cycle)]
    rng = np.random.default_rng([seed, index])
    body = Body.sample(rng)
    sample = registry[family](rng, body)
    if sample.family != family:
        raise T2LMError(f"generator {family!r} returned a sample of family {sample.family!r}")
    joints = realize(sample.track, body)
    captions = caps.captions_for(sample, np.random.default_rng([seed, index, _CAPTION_STREAM]))
    return GeneratedMotion(f"sp_{index:06d}", family, dict(sample.params), joints, captions,
                           split_of(index, len(cycle)))


@dataclasses.dataclass
class GeneratedSequence:
    """A chained multi-action motion: world joints, whole-clip captions and per-segment records."""

    motion_id: str
    joints: np.ndarray
    captions: list
    segments: list  # dicts: family, params, captions (6), start, end (feature frames, end exclusive)
    blends: list  # [start, end) of each blended junction


def generate_transition(seed: int, index: int, registry: Optional[Registry] = None) -> GeneratedSequence:
    """Sequence `index`: 2 or 3 different families, one body, chained with `BLEND_FRAMES` blends."""
    from t2lm_jax.corpus.body import Body, chain, realize

    registry = _registry(registry)
    names = list(registry)
    rng = np.random.default_rng([seed, index, _TRANSITION_STREAM])
    count = min(int(rng.integers(2, 4)), len(names))
    if count < 2:
        raise T2LMError("transitions need at least two action families")
    chosen = [names[i] for i in rng.permutation(len(names))[:count]]
    body = Body.sample(rng)
    samples = []
    for position, name in enumerate(chosen):
        for _ in range(50):
            sample = registry[name](rng, body)
            if _fits_in_chain(sample, position, count):
                break
        else:
            raise T2LMError(f"family {name!r} gave no sample that starts and ends standing")
        samples.append(sample)
    track, starts = chain([s.track for s in samples], blend_frames=BLEND_FRAMES)
    joints = realize(track, body)
    caption_rng = np.random.default_rng([seed, index, _TRANSITION_STREAM, _CAPTION_STREAM])
    whole = caps.chain_caption(samples, caption_rng)
    stored = joints.shape[0] - 1  # feature frames
    ends = list(starts[1:]) + [stored]
    segments, blends, lines, length = [], [], list(whole), samples[0].track.num_frames
    for k, sample in enumerate(samples):
        segment_captions = caps.captions_for(sample, caption_rng)
        # One line per segment in the text file, with its frame range in seconds.
        lines.append(hml.Caption(segment_captions[0].caption, segment_captions[0].tokens,
                                 starts[k] / hml.FPS, ends[k] / hml.FPS))
        segments.append({
            "family": sample.family,
            "params": _public(sample.params),
            "captions": [c.caption for c in segment_captions],
            "start": int(starts[k]),
            "end": int(ends[k]),
        })
        if k:
            overlap = length - starts[k]
            blends.append([int(starts[k]), int(starts[k] + overlap)])
            length = starts[k] + sample.track.num_frames
    return GeneratedSequence(f"tr_{index:03d}", joints, lines, segments, blends)


def _fits_in_chain(sample, position: int, count: int) -> bool:
    """A seated start only first and a seated end only last: a 10-frame blend is no way to sit or rise."""
    kind = sample.params.get("kind") if sample.family == "sit" else None
    if kind == "stand_up":
        return position == 0
    if kind == "sit_down":
        return position == count - 1
    return True


# ----------------------------------------------------------------------------------------------------
# DeepMimic clips
# ----------------------------------------------------------------------------------------------------


def pybullet_available() -> bool:
    return importlib.util.find_spec("pybullet_data") is not None


def deepmimic_motions(seed: int, progress: bool = False) -> list[tuple[str, np.ndarray, list, dict]]:
    """(ID, joints, captions, metadata) of every DeepMimic clip, its mirror, and random crops of both.

    Clips with at least CROP_MIN_FRAMES + 4 frames get 1..MAX_CROPS_PER_CLIP crops (one more per 15
    frames) of CROP_MIN_FRAMES..T-3 frames, drawn from `default_rng([seed, clip, 3])`.
    """
    from t2lm_jax.data.mocap_folder import captions_for as clip_captions
    from t2lm_jax.motion import deepmimic_to_t2m, list_deepmimic_clips, mirror_joints

    out = []
    names = list(list_deepmimic_clips())
    for clip_index, name in enumerate(tqdm(names, desc="deepmimic clips", disable=not progress)):
        joints = np.asarray(deepmimic_to_t2m(name), np.float64)
        rng = np.random.default_rng([seed, clip_index + 1, _CROP_STREAM])
        captions = clip_captions(name)
        variants = [("", joints, captions, False),
                    ("M_", np.asarray(mirror_joints(joints), np.float64), [c.mirrored() for c in captions], True)]
        frames = joints.shape[0]
        for prefix, variant, variant_captions, mirrored in variants:
            base = f"{prefix}dm_{name}"
            out.append((base, variant, variant_captions,
                        {"source": "deepmimic", "clip": name, "mirrored": mirrored, "crop": None}))
            if frames < CROP_MIN_FRAMES + 4:
                continue
            crops = min(MAX_CROPS_PER_CLIP, 1 + (frames - CROP_MIN_FRAMES) // 15)
            for k in range(crops):
                length = int(rng.integers(CROP_MIN_FRAMES, frames - 2))
                start = int(rng.integers(0, frames - length + 1))
                out.append((f"{base}_c{k}", variant[start:start + length], variant_captions,
                            {"source": "deepmimic", "clip": name, "mirrored": mirrored,
                             "crop": [start, start + length]}))
    return out


# ----------------------------------------------------------------------------------------------------
# Features
# ----------------------------------------------------------------------------------------------------


def features_and_joints(joints_list: Sequence[np.ndarray], progress: bool = False) -> list[tuple[np.ndarray, np.ndarray]]:
    """HumanML3D features [T-1, 263] and recovered joints [T-1, 22, 3] (float32) of each clip.

    Features are HumanML3D's with `fix_heading_wrap=True`: the corpus has circles and turns of up to
    360 degrees, and the reference wrap error would otherwise corrupt the recovered heading of
    every such motion. Lengths are bucketed to LENGTH_BUCKET frames (one compilation per bucket).
    """
    from t2lm_jax.motion import T2M_SKELETON, features_to_joints, joints_to_features

    results = []
    for joints in tqdm(joints_list, desc="features", unit="motion", disable=not progress):
        joints = np.asarray(joints, np.float32)
        frames = joints.shape[0]
        if frames < 2:
            raise T2LMError(f"a motion of {frames} frame(s) has no features")
        features = np.asarray(joints_to_features(joints, T2M_SKELETON, fix_heading_wrap=True,
                                                 length_bucket=LENGTH_BUCKET), np.float32)
        recovered = np.asarray(features_to_joints(features, length_bucket=LENGTH_BUCKET), np.float32)
        results.append((np.ascontiguousarray(features), np.ascontiguousarray(recovered)))
    return results


# ----------------------------------------------------------------------------------------------------
# The folder
# ----------------------------------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class CorpusSummary:
    """What was written: one row per group (family, 'deepmimic', 'transitions') and the timings."""

    root: Path
    rows: tuple  # (group, motions, frames, usable, train, val, test)
    seconds: float
    stage_seconds: dict
    notes: tuple = ()

    @property
    def motions(self) -> int:
        return sum(r[1] for r in self.rows)

    @property
    def frames(self) -> int:
        return sum(r[2] for r in self.rows)

    @property
    def hours(self) -> float:
        return self.frames / hml.FPS / 3600.0

    def table(self) -> str:
        head = f"{'group':<16} {'motions':>7} {'frames':>8} {'hours':>7} {'usable':>7} {'train':>6} {'val':>5} {'test':>5}"
        lines = [head, "-" * len(head)]

        def line(name, motions, frames, usable, train, val, test):
            return (f"{name:<16} {motions:>7d} {frames:>8d} {frames / hml.FPS / 3600:>7.3f} {usable:>7d} "
                    f"{train:>6d} {val:>5d} {test:>5d}")

        lines += [line(*row) for row in self.rows]
        lines.append("-" * len(head))
        totals = [sum(r[i] for r in self.rows) for i in range(1, 7)]
        lines.append(line("total", *totals))
        stages = ", ".join(f"{k} {v:.1f} s" for k, v in self.stage_seconds.items())
        lines.append(f"usable: {READER_MIN_FRAMES} <= frames < {READER_MAX_FRAMES} (the reader's defaults). "
                     f"Written to {self.root} "
                     f"in {self.seconds:.1f} s ({stages}).")
        lines.extend(self.notes)
        return "\n".join(lines)


def _check_args(out, seed, size, transitions, overwrite) -> Path:
    for name, value, low in (("seed", seed, 0), ("size", size, 1), ("transitions", transitions, 0)):
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < low:
            raise T2LMError(f"--{name} must be an integer >= {low}, got {value!r}")
    if out is None or str(out) == "":
        raise T2LMError("--out is required")
    check_output_folder(out, overwrite, "--out")
    return Path(out)


def _json_default(value):
    if isinstance(value, np.generic):
        return value.item()
    raise TypeError(f"not JSON serialisable: {value!r}")


def build_starter_corpus(out, seed: int = 0, size: int = DEFAULT_SIZE, overwrite: bool = False,
                         progress: bool = True, transitions: int = DEFAULT_TRANSITIONS,
                         deepmimic: bool = True, registry: Optional[Registry] = None) -> CorpusSummary:
    """Builds the starter corpus folder at `out` (see the module docstring) and returns its summary.

    Everything is generated and validated first, then written to a temporary sibling folder that
    replaces `out` in one rename; a non-empty `out` is an error unless `overwrite`.
    `registry` (family -> generator) defaults to `procedural.families()`.
    """
    started = time.perf_counter()
    out = _check_args(out, seed, size, transitions, overwrite)
    registry = _registry(registry)
    stage_seconds, notes = {}, []

    tick = time.perf_counter()
    procedural = [generate_procedural(seed, i, registry)
                  for i in tqdm(range(size), desc="procedural motions", unit="motion", disable=not progress)]
    stage_seconds["generate"] = time.perf_counter() - tick

    tick = time.perf_counter()
    clips = []
    if deepmimic and pybullet_available():
        clips = deepmimic_motions(seed, progress)
    elif deepmimic:
        notes.append("note: pybullet is not installed, so the DeepMimic clips were skipped "
                     "(pip install pybullet, or the project's [mocap] extra).")
        print(notes[-1])
    sequences = [generate_transition(seed, i, registry)
                 for i in tqdm(range(transitions), desc="transitions", unit="sequence", disable=not progress)]
    stage_seconds["deepmimic+transitions"] = time.perf_counter() - tick

    tick = time.perf_counter()
    all_joints = [m.joints for m in procedural] + [c[1] for c in clips] + [s.joints for s in sequences]
    computed = features_and_joints(all_joints, progress)
    stage_seconds["features"] = time.perf_counter() - tick

    tick = time.perf_counter()
    motions, metadata = {}, {}
    splits = {"train": [], "val": [], "test": [], "deepmimic": [], "transitions": []}
    rows: dict[str, list[int]] = {name: [0] * 6 for name in registry}
    results = iter(computed)
    for motion in procedural:
        features, recovered = next(results)
        motions[motion.motion_id] = (features, recovered, motion.captions)
        splits[motion.split].append(motion.motion_id)
        metadata[motion.motion_id] = {"source": "procedural", "family": motion.family,
                                      "params": _public(motion.params)}
        _count_row(rows[motion.family], features.shape[0], motion.split)
    if clips:
        rows["deepmimic"] = [0] * 6
    for motion_id, _, clip_captions, meta in clips:
        features, recovered = next(results)
        motions[motion_id] = (features, recovered, clip_captions)
        splits["deepmimic"].append(motion_id)
        metadata[motion_id] = meta
        _count_row(rows["deepmimic"], features.shape[0], None)
    if sequences:
        rows["transitions"] = [0] * 6
    references = {}
    for sequence in sequences:
        features, recovered = next(results)
        motions[sequence.motion_id] = (features, recovered, sequence.captions)
        splits["transitions"].append(sequence.motion_id)
        metadata[sequence.motion_id] = {"source": "transitions",
                                        "families": [s["family"] for s in sequence.segments]}
        references[sequence.motion_id] = {
            "num_frames": int(features.shape[0]),
            "captions": [c.caption for c in sequence.captions if c.is_whole_clip],
            "segments": sequence.segments,
            "blends": sequence.blends,
        }
        _count_row(rows["transitions"], features.shape[0], None)
    splits = {name: ids for name, ids in splits.items() if ids}
    splits["all"] = list(motions)
    single = [m for name in ("train", "val", "test", "deepmimic") for m in splits.get(name, [])]
    mean_std = hml.compute_mean_std(motions[m][0] for m in single)

    extra_files = {
        TRANSITIONS_FILE: json.dumps({"fps": hml.FPS, "blend_frames": BLEND_FRAMES, "sequences": references},
                                     indent=1, default=_json_default),
        METADATA_FILE: json.dumps({"seed": seed, "size": size, "motions": metadata}, indent=1,
                                  default=_json_default),
    }
    out.parent.mkdir(parents=True, exist_ok=True)
    hml.write_folder(out, motions, splits, mean_std=mean_std, overwrite=overwrite, extra_files=extra_files)
    stage_seconds["write"] = time.perf_counter() - tick

    table_rows = tuple((name, *values) for name, values in rows.items() if values[0])
    return CorpusSummary(out, table_rows, time.perf_counter() - started, stage_seconds, tuple(notes))


def _count_row(row: list, frames: int, split: Optional[str]) -> None:
    row[0] += 1
    row[1] += frames
    row[2] += int(READER_MIN_FRAMES <= frames < READER_MAX_FRAMES)
    if split is not None:
        row[3 + ("train", "val", "test").index(split)] += 1


__all__ = [
    "DEFAULT_SIZE", "DEFAULT_TRANSITIONS", "CorpusSummary", "GeneratedMotion", "GeneratedSequence",
    "build_starter_corpus", "deepmimic_motions", "family_cycle", "features_and_joints", "generate_procedural",
    "generate_transition", "split_of",
]
