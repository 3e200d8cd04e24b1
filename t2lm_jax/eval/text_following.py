"""The text-following protocol: prompt streams whose sentences state a family and attributes, each stream
generated as one continuous motion, every sentence judged on its segment (`t2lm_jax.eval.families.judge`).

Each stream is generated once per seed with `t2lm_jax.generate.Generator`; each sentence is judged on its
segment `[start, end)` with JUNCTION_TRIM frames (one code step) removed on each side of every junction
between two sentences (not at the stream's first or last frame), never more than a quarter of the segment:
the decoder's receptive field blends neighbouring sentences there. Tolerances: `t2lm_jax.eval.families`.
"""

from __future__ import annotations

import dataclasses
import json
import re
from pathlib import Path
from typing import Sequence

import numpy as np

from t2lm_jax.errors import T2LMError
from t2lm_jax.eval.detection import ORDINAL_MARGIN
from t2lm_jax.eval.families import (
    ANGLE_TOLERANCE_DEG,
    COUNT_TOLERANCE,
    JUNCTION_TRIM,
    attributes,
    check_expected,
    judge,
    side_attribute,
    tolerances,
)
from t2lm_jax.families import family_names
from t2lm_jax.families.compositions import is_composition, is_held_out, split_name


# ----------------------------------------------------------------------------------------------------------
# prompt streams with expectations


@dataclasses.dataclass(frozen=True)
class ExpectedPrompt:
    """One sentence of a stream, its length (frames at 20 fps) and what it asks for: the family and only
    the attributes the sentence states."""

    text: str
    frames: int
    family: str
    attributes: dict


@dataclasses.dataclass(frozen=True)
class PromptStream:
    name: str
    items: tuple[ExpectedPrompt, ...]


_ITEM_KEYS = {"text", "frames", "family", "attributes"}


def parse_prompt_streams(value, source: str = "prompts") -> list[PromptStream]:
    """Streams from a decoded JSON value: {"streams": [{"name": ..., "items": [item, ...]}, ...]} or a list
    of such streams (a stream may also be a plain list of items); item = {"text", "frames", "family",
    "attributes"}. T2LMError naming `source` and the stream / item for anything malformed."""
    streams = value.get("streams") if isinstance(value, dict) else value
    if not isinstance(streams, list) or not streams:
        raise T2LMError(f"{source}: expected a non-empty list of streams (an object with \"streams\": [...])")
    out, names = [], set()
    for s_index, stream in enumerate(streams):
        where = f"{source}: stream {s_index + 1}"
        if isinstance(stream, dict):
            if set(stream) - {"name", "items"} or "items" not in stream:
                raise T2LMError(f"{where}: a stream object has 'items' (and optionally 'name'), got keys "
                                f"{sorted(stream)}")
            name, items = stream.get("name", f"stream {s_index + 1}"), stream["items"]
        else:
            name, items = f"stream {s_index + 1}", stream
        if not isinstance(name, str) or not name.strip():
            raise T2LMError(f"{where}: 'name' must be a non-empty string")
        if name in names:
            raise T2LMError(f"{where}: duplicate stream name {name!r}")
        names.add(name)
        if not isinstance(items, list) or not items:
            raise T2LMError(f"{where} ({name}): 'items' must be a non-empty list")
        prompts = []
        for i_index, item in enumerate(items):
            at = f"{where} ({name}), item {i_index + 1}"
            if not isinstance(item, dict):
                raise T2LMError(f"{at}: must be an object with {', '.join(sorted(_ITEM_KEYS))}")
            if set(item) != _ITEM_KEYS:
                missing, extra = sorted(_ITEM_KEYS - set(item)), sorted(set(item) - _ITEM_KEYS)
                problems = ([f"missing {', '.join(missing)}"] if missing else []) + (
                    [f"unknown {', '.join(extra)}"] if extra else [])
                raise T2LMError(f"{at}: " + "; ".join(problems))
            text, frames = item["text"], item["frames"]
            if not isinstance(text, str) or not text.strip():
                raise T2LMError(f"{at}: 'text' must be a non-empty string")
            if isinstance(frames, bool) or not isinstance(frames, int) or frames < 8:
                raise T2LMError(f"{at} ({text!r}): 'frames' must be an integer >= 8, got {frames!r}")
            if not isinstance(item["family"], str):
                raise T2LMError(f"{at} ({text!r}): 'family' must be a string")
            attributes = check_expected(item["family"], item["attributes"], where=f"{at} ({text!r})")
            prompts.append(ExpectedPrompt(text.strip(), frames, item["family"], attributes))
        out.append(PromptStream(name, tuple(prompts)))
    return out


def load_prompt_streams(path) -> list[PromptStream]:
    """`parse_prompt_streams` of a JSON file; T2LMError when it is missing or not JSON."""
    from t2lm_jax.files import check_input_file, read_json

    path = check_input_file(path, "--prompts")
    return parse_prompt_streams(read_json(path, "--prompts file", kind=None), source=str(path))


def normalize_text(text: str) -> str:
    """Lower case, punctuation removed, whitespace collapsed (how prompts are compared with captions)."""
    return " ".join(re.sub(r"[^\w\s]", " ", text.lower()).split())


def corpus_text_clashes(texts: Sequence[str], data_root) -> list[tuple[str, str]]:
    """(text, motion ID) for every text identical (`normalize_text`) to a caption of the corpus folder's texts/
    (all its files, every split); T2LMError naming --corpus when the folder has no texts/."""
    from t2lm_jax.data import humanml3d as hml

    folder = Path(data_root) / "texts"
    if not folder.is_dir():
        raise T2LMError(f"--corpus: {folder} is not a folder")
    wanted = {normalize_text(text): text for text in texts}
    clashes = []
    for path in sorted(folder.glob("*.txt")):
        for caption in hml.read_texts(path):
            key = normalize_text(caption.caption)
            if key in wanted:
                clashes.append((wanted[key], path.stem))
    return clashes


def corpus_caption_clashes(streams: Sequence[PromptStream], data_root) -> list[tuple[str, str]]:
    """(prompt text, motion ID) for every prompt of the streams that is a caption of the corpus
    (`corpus_text_clashes`)."""
    return corpus_text_clashes([p.text for s in streams for p in s.items], data_root)


# ----------------------------------------------------------------------------------------------------------
# the text-following protocol


def judged_span(start: int, end: int, total: int, trim: int = JUNCTION_TRIM) -> tuple[int, int]:
    """[start, end) less `trim` frames at each side that borders another sentence (not at frame 0 or the
    stream's end), never more than a quarter of the segment per side."""
    cut = min(trim, (end - start) // 4)
    return start + (cut if start > 0 else 0), end - (cut if end < total else 0)


def check_stream_lengths(generator, streams: Sequence[PromptStream]) -> None:
    """T2LMError naming the stream for a sentence the generator's model cannot generate (empty, or a length
    outside its trained range after rounding to a multiple of l: `Generator.frames`)."""
    from t2lm_jax.generate import Prompt

    if not streams:
        raise T2LMError("no prompt streams")
    for stream in streams:
        try:
            generator.frames([Prompt(p.text, p.frames) for p in stream.items])
        except T2LMError as error:
            raise T2LMError(f"stream {stream.name!r}: {error}") from None


def text_following(generator, streams: Sequence[PromptStream], seeds: Sequence[int] = (0, 1),
                   trim: int = JUNCTION_TRIM, progress: bool = False) -> dict:
    """Generates every stream once per seed as one continuous motion (`t2lm_jax.generate.Generator.generate`,
    with the generator's method and sampling) and judges each sentence on its segment (`judged_span`).
    Returns {"seeds", "method", "trim", "sentences": [one record per seed x sentence: seed, stream, position,
    text, family, expected, frames, segment, judged, passed, detected, reason, detection]}. Lengths are
    validated for every stream first."""
    from tqdm.auto import tqdm

    from t2lm_jax.generate import Prompt

    seeds = [int(s) for s in seeds]
    if not seeds:
        raise T2LMError("--seeds: give at least one seed")
    check_stream_lengths(generator, streams)
    sentences = []
    jobs = [(seed, stream) for seed in seeds for stream in streams]
    for seed, stream in tqdm(jobs, desc="text following", disable=not progress):
        motion = generator.generate([Prompt(p.text, p.frames) for p in stream.items], seed=seed)
        total = motion.num_frames
        for position, (prompt, segment) in enumerate(zip(stream.items, motion.segments)):
            a, b = judged_span(segment.start, segment.end, total, trim)
            verdict = judge(motion.joints[a:b], prompt.family, prompt.attributes)
            sentences.append({
                "seed": seed, "stream": stream.name, "position": position, "text": prompt.text,
                "family": prompt.family, "expected": dict(prompt.attributes), "frames": int(segment.frames),
                "segment": [int(segment.start), int(segment.end)], "judged": [int(a), int(b)],
                "passed": bool(verdict.passed), "detected": bool(verdict.detection.present),
                "reason": verdict.reason, "detection": verdict.detection.to_json(),
            })
    return {"seeds": seeds, "method": generator.method, "trim": int(trim), "streams": len(streams),
            "sentences": sentences, "tolerances": tolerances()}


def _rate(records: Sequence[dict], key: str = "passed") -> str:
    if not records:
        return "–"
    passed = sum(bool(r[key]) for r in records)
    return f"{passed}/{len(records)} ({100 * passed / len(records):.0f} %)"


# Precision figures reported on their own (the judge's tolerances are wider: counts +-1, angles +-35 deg).
EXACT_COUNT_MAX = 4           # counts up to this are checked for an exact match
ANGLE_PRECISION_DEG = 20.0    # angles checked within this


def _stated(record: dict):
    """(family, expected attributes, measured attributes) of each part of a judged sentence: one for a
    family, two for a composition (lower, upper)."""
    detected = record["detection"]["attributes"]
    if is_composition(record["family"]):
        return [(part, record["expected"].get(part, {}), detected.get(part, {}))
                for part in split_name(record["family"])]
    return [(record["family"], record["expected"], detected)]


def text_following_summary(results: dict) -> dict:
    """Pass rates, each per seed as [passed, total]: overall; per family, per composition pair and per
    (family, side); compositions as a whole and the held-out pairs on their own; and precision on its own —
    counts up to EXACT_COUNT_MAX measured exactly, angles within ANGLE_PRECISION_DEG."""
    sentences = results["sentences"]
    seeds = results["seeds"]
    summary = {"overall": {}, "detected": {}, "families": {}, "pairs": {}, "sides": {}, "compositions": {},
               "held_out_pairs": {}, "exact_counts": {}, "angles": {}}

    def add(table: dict, key, seed: int, passed: bool) -> None:
        counts = (table.setdefault(key, {}) if key is not None else table).setdefault(str(seed), [0, 0])
        counts[0] += bool(passed)
        counts[1] += 1

    for seed in seeds:
        mine = [r for r in sentences if r["seed"] == seed]
        summary["overall"][str(seed)] = [sum(r["passed"] for r in mine), len(mine)]
        summary["detected"][str(seed)] = [sum(r["detected"] for r in mine), len(mine)]
        for r in mine:
            if is_composition(r["family"]):
                add(summary["pairs"], r["family"], seed, r["passed"])
                add(summary["compositions"], None, seed, r["passed"])
                if is_held_out(*split_name(r["family"])):
                    add(summary["held_out_pairs"], None, seed, r["passed"])
            else:
                add(summary["families"], r["family"], seed, r["passed"])
            for family, expected, measured in _stated(r):
                side_key = side_attribute(family)
                side = expected.get(side_key) if side_key else None
                if side is not None and not is_composition(r["family"]):
                    add(summary["sides"], f"{family} {side_key}={side}", seed, r["passed"])
                for name, want in expected.items():
                    kind = attributes(family).get(name)
                    got = measured.get(name) if r["detected"] else None
                    if kind == "count" and int(want) <= EXACT_COUNT_MAX:
                        add(summary["exact_counts"], None, seed, got is not None and int(got) == int(want))
                    elif kind == "angle":
                        add(summary["angles"], None, seed,
                            got is not None and abs(float(got) - float(want)) <= ANGLE_PRECISION_DEG)
    return summary


def _cell(counts) -> str:
    if not counts:
        return "–"
    passed, total = counts
    return f"{passed}/{total} ({100 * passed / total:.0f} %)"


def text_following_markdown(results: dict, title: str = "Text following by family") -> str:
    """The report: overall / per-family / per-side pass rates per seed, then every failure with its
    measurements."""
    summary = text_following_summary(results)
    seeds = [str(s) for s in results["seeds"]]
    head = "| | " + " | ".join(f"seed {s}" for s in seeds) + " |"
    rule = "|---|" + "---:|" * len(seeds)
    lines = [f"# {title}", "",
             f"{results['streams']} stream(s), {len(results['sentences']) // max(len(seeds), 1)} sentences, seeds "
             f"{', '.join(seeds)}, decoding {results['method']}; each sentence judged on its segment less "
             f"{results['trim']} frames at each junction. Tolerances: counts +-{COUNT_TOLERANCE}, angles "
             f"+-{ANGLE_TOLERANCE_DEG:g} deg, ordinal bands with a {100 * ORDINAL_MARGIN:g} % edge margin.", "",
             "## Overall", "", head, rule,
             "| passed (family and stated attributes) | "
             + " | ".join(_cell(summary["overall"][s]) for s in seeds) + " |",
             "| family detected (attributes not checked) | " + " | ".join(_cell(summary["detected"][s]) for s in seeds)
             + " |",
             "| compositions (both parts) | " + " | ".join(_cell(summary["compositions"].get(s)) for s in seeds) + " |",
             "| held-out composition pairs | " + " | ".join(_cell(summary["held_out_pairs"].get(s)) for s in seeds)
             + " |",
             f"| counts up to {EXACT_COUNT_MAX}, exact | " + " | ".join(_cell(summary["exact_counts"].get(s)) for s in seeds)
             + " |",
             f"| angles within +-{ANGLE_PRECISION_DEG:g} deg | " + " | ".join(_cell(summary["angles"].get(s)) for s in seeds)
             + " |", "", "## Per family", "", "| family | " + " | ".join(f"seed {s}" for s in seeds) + " |", rule]
    for family in family_names():
        if family in summary["families"]:
            lines.append(f"| {family} | " + " | ".join(_cell(summary["families"][family].get(s)) for s in seeds) + " |")
    if summary["pairs"]:
        lines += ["", "## Per composition pair", "", "| pair | held out | " + " | ".join(f"seed {s}" for s in seeds)
                  + " |", "|---|---|" + "---:|" * len(seeds)]
        for pair in sorted(summary["pairs"]):
            held = "yes" if is_held_out(*split_name(pair)) else ""
            lines.append(f"| {pair} | {held} | " + " | ".join(_cell(summary["pairs"][pair].get(s)) for s in seeds) + " |")
    lines += ["", "## Per side (sided families)", "", "| family and side | " + " | ".join(f"seed {s}" for s in seeds)
              + " |", rule]
    for key in sorted(summary["sides"]):
        lines.append(f"| {key} | " + " | ".join(_cell(summary["sides"][key].get(s)) for s in seeds) + " |")
    failures = [r for r in results["sentences"] if not r["passed"]]
    lines += ["", f"## Failures ({len(failures)})", ""]
    for r in failures:
        lines.append(f"- seed {r['seed']}, {r['stream']} #{r['position'] + 1}, frames "
                     f"{r['judged'][0]}-{r['judged'][1]}: "
                     f"\"{r['text']}\" — expected {r['family']} {json.dumps(r['expected'])}: {r['reason']}")
    return "\n".join(lines) + "\n"


def to_json_text(value) -> str:
    def default(item):
        if isinstance(item, np.generic):
            return item.item()
        if isinstance(item, np.ndarray):
            return item.tolist()
        raise TypeError(f"not JSON serialisable: {item!r}")

    return json.dumps(value, indent=1, default=default) + "\n"


__all__ = [
    "ExpectedPrompt", "PromptStream", "check_stream_lengths", "corpus_caption_clashes", "corpus_text_clashes", "judged_span",
    "load_prompt_streams", "normalize_text", "parse_prompt_streams", "text_following", "text_following_markdown",
    "text_following_summary", "to_json_text",
]
