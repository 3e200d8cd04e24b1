"""Editing a long motion one sentence at a time: replace, insert, delete or move a sentence and keep the rest.

    from t2lm_jax.edit import MotionSession
    session = MotionSession(generator, motion)            # a GeneratedMotion of the concat method
    report = session.replace(1, "a person jumps twice", 80)  # indices from 0 here: the second sentence
    report.operation                                      # "replace sentence 2, seed ...": from 1, as printed
    session.motion                                        # the edited GeneratedMotion
    report.spans, report.seconds                          # frames re-decoded

What an edit computes: the edited sentence's codes only (sampled on their own by the model's sampler), then
the frames whose decoder receptive field reaches a changed code, and nothing else. The concat decode is one
decoder run over all sentences' codes; output frame f depends on the code steps
`models.vqvae.decoder_code_dependency` gives (at most r = `decoder_receptive_field` steps each side, 22 at the
paper size). After an edit every code of the new sequence either comes from the old one (`origin`) or is new.
A new frame is *kept* when the codes it depends on are all old, consecutive in the old sequence with the same
offset, and meet the sequence's ends (the decoder's zero padding) exactly where they did before: then its
features are, as numbers, the old frame's (copied bit for bit from the old output, shifted by the offset).
Every other frame is *re-decoded*: each maximal run of them is decoded from the codes it can see
(`MotionDecoder.decode_span`), which equals a full decode of the edited sequence up to float rounding. The
re-decoded runs are the minimal ones the receptive field implies.

Joints are recomputed from the features of the whole motion (the root trajectory is integrated from the
root's velocities, so everything after an edit that changes the root's path moves with it rigidly).

Only the concat method is editable: the other methods' frames are not one decode of the codes (a `t2lm
generate --method=independent|blend|transition` folder is refused, naming its method).
"""

from __future__ import annotations

import dataclasses
import os
import time
from pathlib import Path
from typing import Sequence

import jax
import numpy as np

from t2lm_jax.errors import T2LMError
from t2lm_jax.generate import (GeneratedMotion, Generator, Prompt, Segment, check_seed, read_outputs,
                               sentence_boundaries, write_outputs)
from t2lm_jax.models.vqvae import decoder_code_dependency
from t2lm_jax.motion.representation import features_to_joints

_EDIT_SEED_STEP = 1_000_003  # an edit's default seed: (motion seed + this x edit number) mod 2**63


@dataclasses.dataclass(frozen=True)
class EditReport:
    """What an edit did. operation: "replace sentence 2", "insert sentence 3", "delete sentence 1", "move
    sentence 4 to position 2" — sentences numbered from 1, as `t2lm` prints them (the session's methods take
    indices from 0) — with the sampling seed of a new sentence ("replace sentence 2, seed 5"). spans: [(start, end)] frame ranges of the new
    motion that were re-decoded (every other frame was copied); kept_frames / decoded_frames: their counts.
    seconds: sampling + decoding time."""

    operation: str
    spans: tuple[tuple[int, int], ...]
    kept_frames: int
    decoded_frames: int
    seconds: float

    def describe(self, fps: float = 20.0) -> str:
        spans = ", ".join(f"{a}-{b} ({a / fps:.2f}-{b / fps:.2f} s)" for a, b in self.spans) or "none"
        return (f"{self.operation}: re-decoded {self.decoded_frames} frames [{spans}], kept "
                f"{self.kept_frames} frames as they were ({self.seconds:.2f} s)")


def affected_frames(config, origin: np.ndarray, old_length: int) -> tuple[np.ndarray, np.ndarray]:
    """(keep mask [l * N], source frame [l * N]) of a new code sequence of N steps whose code i is old code
    `origin[i]` (or new where origin[i] < 0), the old sequence having `old_length` steps. A kept frame's
    features equal those of old frame `source` (see the module docstring); source is -1 where not kept."""
    frames_per_code = config.frames_per_code
    origin = np.asarray(origin, np.int64)
    length = len(origin)
    index = np.arange(length)
    valid = origin >= 0
    shift = np.where(valid, origin - index, 0)
    # Runs of consecutive steps taken from the old sequence with one offset: run[i] numbers them.
    breaks = np.ones(length, bool)
    breaks[1:] = ~valid[1:] | ~valid[:-1] | (shift[1:] != shift[:-1])
    run = np.cumsum(breaks)
    keep = np.zeros(length * frames_per_code, bool)
    source = np.full(length * frames_per_code, -1, np.int64)
    for phase in range(frames_per_code):
        lo_offset, hi_offset = decoder_code_dependency(config, phase)
        lo, hi = index + lo_offset, index + hi_offset
        first, last = np.clip(lo, 0, length - 1), np.clip(hi, 0, length - 1)
        same_run = valid[first] & (run[first] == run[last])
        offset = shift[first]
        # The window meets the sequence's ends where it did: clipped by as much before as after the edit.
        start_ok = np.maximum(0, -lo) == np.maximum(0, -(lo + offset))
        end_ok = np.maximum(0, hi - (length - 1)) == np.maximum(0, hi + offset - (old_length - 1))
        kept = same_run & start_ok & end_ok
        frames = index * frames_per_code + phase
        keep[frames] = kept
        source[frames] = np.where(kept, frames + offset * frames_per_code, -1)
    return keep, source


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """Maximal [start, end) runs of True in a boolean array."""
    edges = np.flatnonzero(np.diff(np.concatenate([[0], mask.astype(np.int8), [0]])))
    return [(int(a), int(b)) for a, b in zip(edges[::2], edges[1::2])]


class MotionSession:
    """A long motion held as per-sentence codes, edited in place: `replace`, `insert`, `delete`, `move`
    (sentence indices from 0). `motion` is the current GeneratedMotion; `history` the EditReports so far.
    A new sentence is sampled with the `seed` given, else with (motion seed + 1,000,003 x edit number) mod
    2**63, the edit number counting `edits_done` earlier edits (those a saved folder records) and this
    session's."""

    def __init__(self, generator: Generator, motion: GeneratedMotion, edits_done: int = 0):
        if motion.method != "concat":
            raise T2LMError(f"only concat motions can be edited (this one was made by {motion.method!r}: its "
                            f"frames are not one decode of its codes)")
        if generator.method != "concat":
            raise T2LMError(f"the generator decodes by {generator.method!r}; editing needs method='concat'")
        if len(motion.codes) != len(motion.segments):
            raise T2LMError(f"the motion has {len(motion.codes)} code sequences for {len(motion.segments)} "
                            f"sentences")
        self.generator = generator
        self.motion = motion
        self.history: list[EditReport] = []
        self.edits_done = int(edits_done)

    # -- the edits

    def replace(self, index: int, text: str | None = None, frames: int | None = None,
                seed: int | None = None) -> EditReport:
        """Sentence `index` re-sampled with `text` / `frames` (default: its own), the rest kept."""
        index = self._index(index, "replace")
        segment = self.motion.segments[index]
        prompt = Prompt(segment.text if text is None else text,
                        segment.requested_frames if frames is None else frames)
        return self._edit(f"replace sentence {index + 1}", index, index + 1, [prompt], seed)

    def insert(self, index: int, text: str, frames: int, seed: int | None = None) -> EditReport:
        """A new sentence placed before sentence `index` (`index` = the count: at the end)."""
        index = self._index(index, "insert", allow_end=True)
        return self._edit(f"insert sentence {index + 1}", index, index, [Prompt(text, frames)], seed)

    def delete(self, index: int) -> EditReport:
        """Sentence `index` removed; the motion must keep at least one sentence."""
        index = self._index(index, "delete")
        if len(self.motion.segments) == 1:
            raise T2LMError("delete: the motion has one sentence; it cannot become empty")
        return self._edit(f"delete sentence {index + 1}", index, index + 1, [], None)

    def move(self, source: int, destination: int) -> EditReport:
        """Sentence `source` moved to position `destination` (its index once moved); nothing re-sampled."""
        source = self._index(source, "move")
        destination = self._index(destination, "move")
        order = list(range(len(self.motion.segments)))
        order.insert(destination, order.pop(source))
        return self._rebuild(f"move sentence {source + 1} to position {destination + 1}", order, {},
                             time.perf_counter())

    # -- the machinery

    def _index(self, index, what: str, allow_end: bool = False) -> int:
        count = len(self.motion.segments)
        top = count if allow_end else count - 1
        if isinstance(index, bool) or not isinstance(index, (int, np.integer)) or not 0 <= index <= top:
            raise T2LMError(f"{what}: sentence index must be an integer in 0..{top} (from 0; the motion has {count} "
                            f"sentences), got {index!r}")
        return int(index)

    def _edit(self, operation: str, start: int, stop: int, prompts: Sequence[Prompt], seed) -> EditReport:
        began = time.perf_counter()
        fresh = {}
        if prompts:
            # lengths checked first, each named by its number (from 1) in the edited motion
            self.generator.frames(list(prompts), [f"sentence {start + 1 + i}" for i in range(len(prompts))])
            if seed is None:
                number = self.edits_done + len(self.history) + 1
                seed = (self.motion.seed + _EDIT_SEED_STEP * number) % 2**63
            seed = check_seed(seed, "seed")
            operation += f", seed {seed}"
            codes = self.generator.sentence_codes(list(prompts), jax.random.PRNGKey(seed))
            understood = self.generator.understand([prompt.text for prompt in prompts]) or [None] * len(prompts)
            fresh = {("new", i): item for i, item in enumerate(zip(prompts, codes, understood))}
        count = len(self.motion.segments)
        order = list(range(start)) + [("new", i) for i in range(len(prompts))] + list(range(stop, count))
        return self._rebuild(operation, order, fresh, began)

    def _rebuild(self, operation: str, order: list, fresh: dict, began: float) -> EditReport:
        """The motion whose sentences are `order` (old indices, or keys of `fresh` = (prompt, codes,
        understanding))."""
        old = self.motion
        decoder = self.generator.model.decoder
        step = decoder.frames_per_code
        old_starts = np.cumsum([0] + [len(c) for c in old.codes])
        codes, origin, segments = [], [], []
        frame = 0
        for item in order:
            if item in fresh:
                prompt, sentence_codes, understanding = fresh[item]
                requested, text = int(prompt.frames), prompt.text.strip()
                origin.append(np.full(len(sentence_codes), -1))
            else:
                sentence_codes = old.codes[item]
                segment = old.segments[item]
                requested, text, understanding = segment.requested_frames, segment.text, segment.understanding
                origin.append(old_starts[item] + np.arange(len(sentence_codes)))
            codes.append(sentence_codes)
            frames = len(sentence_codes) * step
            segments.append(Segment(text, frame, frame + frames, requested, frames, understanding))
            frame += frames
        origin = np.concatenate(origin)
        joined = np.concatenate(codes, axis=0)
        keep, source = affected_frames(decoder.config, origin, int(old_starts[-1]))
        features = np.empty((len(keep), old.features.shape[1]), np.float32)
        features[keep] = old.features[source[keep]]
        spans = _runs(~keep)
        for start, end in spans:
            features[start:end] = decoder.decode_span(joined, start, end)
        joints = np.asarray(features_to_joints(features, joints_num=self.generator.model.joints_num), np.float32)
        model = self.generator.model
        self.motion = GeneratedMotion(features, joints, codes, segments, old.method, old.seed, old.sampling,
                                      model.fingerprint, sentence_boundaries(joints, segments, model))
        decoded = int((~keep).sum())
        report = EditReport(operation, tuple(spans), int(keep.sum()), decoded, time.perf_counter() - began)
        self.history.append(report)
        return report


EDIT_OPERATIONS = ("replace", "insert", "delete", "move")


@dataclasses.dataclass(frozen=True)
class FolderEdit:
    """What `edit_folder` did: the edited motion, the EditReport of the edit, the folder written and the
    generator that made the edit (the model, with the sampling the motion records)."""

    motion: GeneratedMotion
    report: EditReport
    folder: Path
    generator: Generator


def check_editable(source: Path, name: str) -> None:
    """T2LMError starting with `name` (how a message names the input: "--input=DIR") unless the segments.json
    of `source` (when there is one: `read_outputs` names what is missing) records the concat method, the one
    whose frames are one decode of the codes."""
    from t2lm_jax.files import read_json

    summary_path = source / "segments.json"
    if not summary_path.is_file():
        return
    method = read_json(summary_path, "segments file").get("method", "concat")
    if method != "concat":
        shown = method if isinstance(method, str) and method.isprintable() else repr(method)
        raise T2LMError(f"{name}: only concat motions can be edited, and {summary_path} records "
                        f"--method={shown} (its frames are not one decode of its codes); generate the motion with "
                        f"--method=concat, the default, to edit it")


def previous_edits(folder: Path) -> list[str]:
    """The edits the segments.json of `folder` records (what `t2lm edit` appends to), oldest first."""
    from t2lm_jax.files import read_json

    edits = read_json(folder / "segments.json", "segments file").get("edits", [])
    return [str(edit) for edit in edits] if isinstance(edits, list) else []


def edit_folder(source: str | os.PathLike, out: str | os.PathLike, operation: str, positions: Sequence[int],
                text: str | None = None, frames: int | None = None, seed: int | None = None, *,
                generator: Generator | None = None, model_dir: str | os.PathLike | None = None,
                formats: Sequence[str] | None = None, overwrite: bool = False, strict: bool = False,
                where: str | None = None, frames_where: str | None = None, input_name: str | None = None,
                what: str = "--out") -> FolderEdit:
    """One edit of a `t2lm generate` / `t2lm edit` folder, written as a new folder: what `t2lm edit` does.

    `source` is read (`read_outputs`) with `generator`'s model (default: `Generator.load(model_dir)`, loaded
    after the folder is found editable), its fingerprint checked against segments.json's; `operation` (one of
    EDIT_OPERATIONS) applied by a `MotionSession` with the motion's own sampling, `positions` numbering
    sentences from 1 (one number; two for move: K, J); `text` / `frames` for replace (default: the sentence's
    own) and insert; `seed` of a new sentence (default derived, see `MotionSession`). The edited motion goes to
    `out` by `write_outputs` in `formats`, segments.json's `edits` listing the edits before and this one
    (`EditReport.describe`). `strict`: refuse a new sentence outside what the model learned.

    How messages name things: `where` the operation and its value (default "--OPERATION=K[:J]"),
    `frames_where` the new sentence's length (default "--OPERATION=K"), `input_name` the input folder
    (default "--input=SOURCE"), `what` the output folder."""
    source, out = Path(source), Path(out)
    if operation not in EDIT_OPERATIONS:
        raise T2LMError(f"the edit must be one of {', '.join(EDIT_OPERATIONS)}, got {operation!r}")
    where = where or f"--{operation}={':'.join(str(position) for position in positions)}"
    check_editable(source, input_name or f"--input={source}")
    loaded = Generator.load(model_dir) if generator is None else generator
    motion = read_outputs(source, loaded)
    if motion.model_fingerprint and loaded.model.fingerprint and \
            motion.model_fingerprint != loaded.model.fingerprint:
        raise T2LMError(f"{source / 'segments.json'} was made by another model (fingerprint "
                        f"{motion.model_fingerprint[:12]}…, --model's {loaded.model.fingerprint[:12]}…): edit it "
                        f"with --model=the folder that generated it")
    generator = Generator(loaded.model, sampling=motion.sampling, method="concat")
    previous = previous_edits(source)
    session = MotionSession(generator, motion, edits_done=len(previous))
    count = len(motion.segments)

    def sentence(value: int, allow_end: bool = False) -> int:
        top = count + 1 if allow_end else count
        if not 1 <= value <= top:
            noun = "sentence" if not allow_end else "position"
            raise T2LMError(f"{where}: {noun} {value} is not in 1..{top} (the motion has {count} "
                            f"sentence{'s' if count != 1 else ''}{'; one past the last appends' if allow_end else ''})")
        return value - 1

    if operation in ("replace", "insert"):
        index = sentence(positions[0], operation == "insert")
        old = motion.segments[index] if operation == "replace" else None
        prompt = Prompt(old.text if text is None else text, old.requested_frames if frames is None else frames)
        generator.frames([prompt], [frames_where or f"--{operation}={index + 1}"])  # before any sampling
        if strict:
            generator.check_known([prompt], [f"sentence {index + 1}"], "--strict")
        if operation == "replace":
            report = session.replace(index, prompt.text, prompt.frames, seed=seed)
        else:
            report = session.insert(index, prompt.text, prompt.frames, seed=seed)
    elif operation == "delete":
        report = session.delete(sentence(positions[0]))
    else:
        report = session.move(sentence(positions[0]), sentence(positions[1]))
    edited = session.motion
    folder = write_outputs(edited, out, overwrite=overwrite, formats=formats,
                           extra={"edits": [*previous, report.describe()]}, what=what)
    return FolderEdit(edited, report, folder, generator)


__all__: Sequence[str] = ("MotionSession", "EditReport", "affected_frames", "FolderEdit", "edit_folder",
                          "check_editable", "previous_edits", "EDIT_OPERATIONS")
