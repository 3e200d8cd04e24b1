"""The starter corpus: a text-labelled motion dataset built offline, in the HumanML3D layout.

`build_starter_corpus(out)` writes one folder (`humanml3d.write_folder` layout) with four sources:

* procedural single-action motions: `weight x per_family` motions `sp_<family>_<k>` of every family
  (`t2lm_jax.corpus.actions.registry()`, the family specs' weights). Motion k of family f comes from
  `np.random.default_rng([seed, crc32(f), k])` (a fresh `Body.sample(rng)`, then the family's generator
  with the same rng; `caps.CAPTIONS_PER_MOTION` (6) captions from `default_rng([seed, crc32(f), k, 1])`) and
  its split train / val / test (8 / 1 / 1 of every 10 consecutive k) is a function of (f, k) alone: adding
  a family, or changing another, leaves every existing motion file and split as it was.
* compositions (`t2lm_jax.corpus.compose`): `per_pair` motions `cp_<lower>-<upper>_<k>` of every pair of
  `t2lm_jax.families.compositions.pairs()`, seeded and split in the same way by the pair's name; the
  held-out pairs (`HELD_OUT_PAIRS`) get HELD_OUT_PER_PAIR motions in their own split `heldout_pairs` and none
  in train / val / test, so a model trained on the corpus never sees them.
* the DeepMimic clips of pybullet (optional extra: skipped with a printed note if pybullet is
  missing), each with its left-right mirror ("M_" prefix) and random crops of the longer clips, in
  their own split `deepmimic`.
* `transitions` procedural sequences `tr_000` ... chaining 2 or 3 different actions of one body, drawn
  from all the families (so these, unlike the motions above, change when a family is added)
  (`chain` + `realize`; a "sit" that starts seated only first, one that ends seated only last), in
  their own split `transitions`; each text file holds `caps.CAPTIONS_PER_MOTION` (6) whole-sequence
  captions and one line per segment with its time range; `transitions.json` lists per ID the
  segments' family, params, captions and frame ranges [start, end) in the stored (feature) frames.

`all` lists every motion. Mean/Std are over train, val, test and deepmimic.
`metadata.json` records the source, family and params of every motion. new_joints holds the joints
recovered from the features (`features_to_joints`), as HumanML3D's script saves them.
"""

from __future__ import annotations

import concurrent.futures
import dataclasses
import importlib.util
import json
import multiprocessing
import os
import time
import zlib
from pathlib import Path
from types import ModuleType
from typing import Mapping, Optional, Sequence

import numpy as np
from tqdm import tqdm

from t2lm_jax.data import humanml3d as hml
from t2lm_jax.corpus import captions as caps
from t2lm_jax.errors import T2LMError
from t2lm_jax.families.compositions import HELD_OUT_PAIRS, composition_name, is_composition, is_held_out, split_name
from t2lm_jax.families.compositions import pairs as composition_pairs
from t2lm_jax.files import check_output_folder

DEFAULT_PER_FAMILY = 150
DEFAULT_PER_PAIR = 16
DEFAULT_TRANSITIONS = 32
# Motions of each held-out composition pair (split HELD_OUT_SPLIT only, never train / val / test).
HELD_OUT_PER_PAIR = 10
HELD_OUT_SPLIT = "heldout_pairs"
# Clips are padded to a multiple of this many frames before `joints_to_features` (one compilation
# per bucket, ~3 s each on a 2-core CPU; the padded compute is ~1.5 ms per clip either way, measured:
# 300 clips of 40..196 frames took 11.1 s with 64-frame buckets, 3.3 s with 256).
LENGTH_BUCKET = 256
BLEND_FRAMES = 10
SPLIT_PATTERN = ("train",) * 8 + ("val", "test")
# Motions `HumanML3DDataset` keeps by default: 40 <= T < 200 (feature frames; it then takes windows of
# at most 196 frames).
READER_MIN_FRAMES, READER_MAX_FRAMES = 40, 200
# DeepMimic crops: clips with enough frames for a crop of at least this many joint frames.
CROP_MIN_FRAMES = READER_MIN_FRAMES + 1
MAX_CROPS_PER_CLIP = 3
# Draws of a composition's two actions until the upper one fits the lower one's duration.
COMPOSITION_ATTEMPTS = 30
TRANSITIONS_FILE = "transitions.json"
METADATA_FILE = "metadata.json"
_CAPTION_STREAM, _TRANSITION_STREAM, _CROP_STREAM = 1, 2, 3
# Below this many motions the build generates in this process; above, in one worker process per core.
PARALLEL_MIN_MOTIONS = 200

Registry = Mapping[str, ModuleType]


# ----------------------------------------------------------------------------------------------------
# Procedural motions
# ----------------------------------------------------------------------------------------------------


def stream_of(name: str) -> int:
    """The random stream of a family or a composition: its name's CRC-32 (stable across runs and machines)."""
    return zlib.crc32(name.encode("utf-8"))


def split_of(name: str, k: int) -> str:
    """train / val / test of motion `k` of family (or composition) `name`: 8 / 1 / 1 of every 10 consecutive
    k, the pattern rotated by the name's stream so that families do not share their val and test indices."""
    return SPLIT_PATTERN[(k + stream_of(name)) % len(SPLIT_PATTERN)]


def motion_id(name: str, k: int) -> str:
    """"sp_walk_0003" (motion 3 of the walk family); compositions "cp_walk-wave_0003" (dataset IDs take no "+";
    family names have no "-")."""
    if is_composition(name):
        return "cp_{}-{}_{:04d}".format(*split_name(name), k)
    return f"sp_{name}_{k:04d}"


def _registry(registry: Optional[Registry], families: Optional[Sequence[str]] = None) -> dict:
    """name -> action module (`t2lm_jax.corpus.actions.registry()` by default), restricted to `families`."""
    if registry is None:
        from t2lm_jax.corpus.actions import registry as action_registry

        registry = action_registry()
    registry = dict(registry)
    if families is not None:
        if not list(families):
            raise T2LMError("--families: give at least one family")
        unknown = [name for name in families if name not in registry]
        if unknown:
            raise T2LMError(f"--families: unknown family {unknown[0]!r} (known: {', '.join(registry)})")
        registry = {name: registry[name] for name in registry if name in set(families)}
    if not registry:
        raise T2LMError("no action families to build the starter corpus from")
    return registry


@dataclasses.dataclass
class GeneratedMotion:
    """One generated motion before feature extraction: world joints [T, 22, 3] and its captions. `family`
    is a family's name or a composition's ("walk+wave"; its params keyed by its two families)."""

    motion_id: str
    family: str
    params: dict
    joints: np.ndarray
    captions: list
    split: str


def _public(params: dict) -> dict:
    return {k: v for k, v in params.items() if not str(k).startswith("_")}


def generate_procedural(seed: int, family: str, k: int, registry: Optional[Registry] = None) -> GeneratedMotion:
    """Motion `k` of `family` in the corpus of this seed: a fresh `Body.sample` and the family's generator,
    both from `default_rng([seed, stream_of(family), k])` (independent of every other motion and of which
    other families exist), captions from `default_rng([seed, stream_of(family), k, 1])`."""
    from t2lm_jax.corpus.body import Body, realize

    modules = _registry(registry)
    if family not in modules:
        raise T2LMError(f"unknown motion family {family!r} (known: {', '.join(modules)})")
    module = modules[family]
    rng = np.random.default_rng([seed, stream_of(family), k])
    body = Body.sample(rng)
    sample = module.generate(rng, body)
    if sample.family != family:
        raise T2LMError(f"generator {family!r} returned a sample of family {sample.family!r}")
    joints = realize(sample.track, body)
    captions = caps.captions_for(sample, np.random.default_rng([seed, stream_of(family), k, _CAPTION_STREAM]))
    return GeneratedMotion(motion_id(family, k), family, dict(sample.params), joints, captions, split_of(family, k))


def generate_composition(seed: int, lower: str, upper: str, k: int,
                         registry: Optional[Registry] = None) -> GeneratedMotion:
    """Composed motion `k` of the pair (lower, upper) (`t2lm_jax.corpus.compose`): one body, the two actions
    drawn from `default_rng([seed, stream_of("lower+upper"), k])` until the upper fits the lower's duration;
    held-out pairs go to HELD_OUT_SPLIT."""
    from t2lm_jax.corpus.body import Body, realize
    from t2lm_jax.corpus.compose import compose, composition_captions

    modules = _registry(registry)
    for family in (lower, upper):
        if family not in modules:
            raise T2LMError(f"unknown motion family {family!r} (known: {', '.join(modules)})")
    name = composition_name(lower, upper)
    rng = np.random.default_rng([seed, stream_of(name), k])
    body = Body.sample(rng)
    for _ in range(COMPOSITION_ATTEMPTS):
        lower_sample = modules[lower].generate(rng, body)
        upper_sample = modules[upper].generate(rng, body)
        composed = compose(lower_sample, upper_sample, modules[upper].parts(upper_sample.params), rng)
        if composed is not None:
            break
    else:
        raise T2LMError(f"composition {name}: no {upper} fitted within a {lower} in {COMPOSITION_ATTEMPTS} draws")
    joints = realize(composed.track, body)
    captions = composition_captions(lower_sample, upper_sample, modules[lower], modules[upper],
                                    np.random.default_rng([seed, stream_of(name), k, _CAPTION_STREAM]))
    params = {family: _public(values) for family, values in composed.params.items()}
    split = HELD_OUT_SPLIT if is_held_out(lower, upper) else split_of(name, k)
    return GeneratedMotion(motion_id(name, k), name, params, joints, captions, split)


def procedural_jobs(registry: Registry, per_family: int, per_pair: int) -> list[tuple]:
    """What the corpus generates: ("family", name, k) for k < weight x per_family of every family, then
    ("composition", lower, upper, k) for k < per_pair (HELD_OUT_PER_PAIR for held-out pairs, when per_pair > 0)
    of every composition pair whose two families are in the registry."""
    from t2lm_jax.families import specs

    table = specs()
    jobs = [("family", name, k) for name in registry for k in range(int(table[name].weight) * per_family)]
    if per_pair > 0:
        for lower, upper in composition_pairs():
            if lower in registry and upper in registry:
                count = HELD_OUT_PER_PAIR if is_held_out(lower, upper) else per_pair
                jobs += [("composition", lower, upper, k) for k in range(count)]
    return jobs


def _run_job(seed: int, job: tuple, registry: Optional[Registry] = None) -> GeneratedMotion:
    if job[0] == "family":
        return generate_procedural(seed, job[1], job[2], registry)
    return generate_composition(seed, job[1], job[2], job[3], registry)


def _run_jobs_in_worker(seed: int, jobs: Sequence[tuple]) -> list:
    return [_run_job(seed, job) for job in jobs]


def _leave_stop_signals_to_the_parent() -> None:
    """Worker initializer: a Ctrl-C in the terminal reaches the whole process group; the parent stops the
    workers (`generate_all`), so they ignore it instead of printing a KeyboardInterrupt traceback each."""
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)


def generate_all(seed: int, jobs: Sequence[tuple], registry: Optional[Registry] = None,
                 progress: bool = False, workers: Optional[int] = None) -> list[GeneratedMotion]:
    """Every job's motion, in the jobs' order. With the default registry and more than PARALLEL_MIN_MOTIONS
    jobs, in `workers` (default: the CPU count) processes; each motion depends only on (seed, job), so the
    result is the same either way."""
    workers = (os.cpu_count() or 1) if workers is None else int(workers)
    bar = tqdm(total=len(jobs), desc="procedural motions", unit="motion", disable=not progress)
    if registry is not None or workers <= 1 or len(jobs) < PARALLEL_MIN_MOTIONS:
        out = []
        for job in jobs:
            out.append(_run_job(seed, job, registry))
            bar.update()
        bar.close()
        return out
    chunk = 32
    chunks = [list(jobs[i:i + chunk]) for i in range(0, len(jobs), chunk)]
    results = [None] * len(chunks)
    context = multiprocessing.get_context("spawn")  # no fork of a process that may hold JAX's threads
    pool = concurrent.futures.ProcessPoolExecutor(max_workers=workers, mp_context=context,
                                                  initializer=_leave_stop_signals_to_the_parent)
    try:
        futures = {pool.submit(_run_jobs_in_worker, seed, part): i for i, part in enumerate(chunks)}
        for future in concurrent.futures.as_completed(futures):
            results[futures[future]] = future.result()
            bar.update(len(chunks[futures[future]]))
    except BaseException:  # an error or a stop signal: end the workers now instead of waiting for their chunks
        for process in list((getattr(pool, "_processes", None) or {}).values()):
            process.terminate()
        pool.shutdown(wait=False, cancel_futures=True)
        raise
    pool.shutdown()
    bar.close()
    return [motion for part in results for motion in part]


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
            sample = registry[name].generate(rng, body)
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


def _check_args(out, seed, per_family, per_pair, transitions, overwrite) -> Path:
    for name, value, low in (("seed", seed, 0), ("per_family", per_family, 1), ("per_pair", per_pair, 0),
                             ("transitions", transitions, 0)):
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


def build_starter_corpus(out, seed: int = 0, per_family: int = DEFAULT_PER_FAMILY, per_pair: int = DEFAULT_PER_PAIR,
                         overwrite: bool = False, progress: bool = True, transitions: int = DEFAULT_TRANSITIONS,
                         deepmimic: bool = True, registry: Optional[Registry] = None,
                         families: Optional[Sequence[str]] = None, workers: Optional[int] = None) -> CorpusSummary:
    """Builds the starter corpus folder at `out` (see the module docstring) and returns its summary.

    Everything is generated and validated first, then written to a temporary sibling folder that
    replaces `out` in one rename; a non-empty `out` is an error unless `overwrite`. `registry` (family ->
    action module) defaults to `t2lm_jax.corpus.actions.registry()`; `families` restricts it (and the
    compositions to pairs of those families).
    """
    started = time.perf_counter()
    out = _check_args(out, seed, per_family, per_pair, transitions, overwrite)
    default_registry = registry is None
    registry = _registry(registry, families)
    stage_seconds, notes = {}, []

    tick = time.perf_counter()
    jobs = procedural_jobs(registry, per_family, per_pair)
    # Jobs name their families, so a build restricted by `families` still runs on the default registry (and in
    # worker processes); a registry passed in is used as it is, in this process.
    procedural = generate_all(seed, jobs, None if default_registry else registry, progress, workers)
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
    splits = {"train": [], "val": [], "test": [], HELD_OUT_SPLIT: [], "deepmimic": [], "transitions": []}
    rows: dict[str, list[int]] = {name: [0] * 6 for name in registry}
    rows.update({"compositions": [0] * 6, "held-out pairs": [0] * 6})
    results = iter(computed)
    for motion in procedural:
        features, recovered = next(results)
        motions[motion.motion_id] = (features, recovered, motion.captions)
        splits[motion.split].append(motion.motion_id)
        if is_composition(motion.family):
            held_out = motion.split == HELD_OUT_SPLIT
            metadata[motion.motion_id] = {"source": "composition", "family": motion.family, "params": motion.params,
                                          "held_out": held_out}
            _count_row(rows["held-out pairs" if held_out else "compositions"], features.shape[0],
                       None if held_out else motion.split)
        else:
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
        METADATA_FILE: json.dumps({"seed": seed, "per_family": per_family, "per_pair": per_pair,
                                   "held_out_pairs": [composition_name(*pair) for pair in HELD_OUT_PAIRS],
                                   "motions": metadata}, indent=1, default=_json_default),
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
    "DEFAULT_PER_FAMILY", "DEFAULT_PER_PAIR", "DEFAULT_TRANSITIONS", "HELD_OUT_SPLIT", "CorpusSummary",
    "GeneratedMotion", "GeneratedSequence", "build_starter_corpus", "deepmimic_motions", "features_and_joints",
    "generate_all", "generate_composition", "generate_procedural", "generate_transition", "motion_id",
    "procedural_jobs", "split_of", "stream_of",
]
