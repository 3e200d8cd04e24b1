"""A HumanML3D-layout folder built from real mocap: the DeepMimic clips shipped with pybullet.

Each clip is retargeted to the 22-joint skeleton at 20 fps, turned into HumanML3D features, and
written with its left-right mirror ("M" prefix, as HumanML3D does), captions from the action name
(with word/POS tokens), splits and Mean/Std.
"""

from __future__ import annotations

import dataclasses
import time
from pathlib import Path
from typing import Optional, Sequence

import numpy as np
from tqdm import tqdm

from t2lm_jax.data import humanml3d as hml
from t2lm_jax.errors import T2LMError
from t2lm_jax.files import check_output_folder
from t2lm_jax.motion import T2M_SKELETON, deepmimic_to_t2m, features_to_joints, joints_to_features
from t2lm_jax.motion import list_deepmimic_clips, mirror_joints

# Captions per DeepMimic action: (sentence, tokens). Tokens are lemma/coarse-POS as in HumanML3D.
_CAPTIONS = {
    "backflip": [("a person does a backflip.", "a/DET person/NOUN do/VERB a/DET backflip/NOUN"),
                 ("someone jumps and flips backward.", "someone/PRON jump/VERB and/CCONJ flip/VERB backward/ADV")],
    "cartwheel": [("a person does a cartwheel.", "a/DET person/NOUN do/VERB a/DET cartwheel/NOUN"),
                  ("someone turns a cartwheel to the side.", "someone/PRON turn/VERB a/DET cartwheel/NOUN to/ADP the/DET side/NOUN")],
    "crawl": [("a person crawls forward on hands and knees.",
               "a/DET person/NOUN crawl/VERB forward/ADV on/ADP hand/NOUN and/CCONJ knee/NOUN"),
              ("someone crawls on the floor.", "someone/PRON crawl/VERB on/ADP the/DET floor/NOUN")],
    "dance_a": [("a person dances.", "a/DET person/NOUN dance/VERB"),
                ("someone does a dance move.", "someone/PRON do/VERB a/DET dance/NOUN move/NOUN")],
    "dance_b": [("a person dances in place.", "a/DET person/NOUN dance/VERB in/ADP place/NOUN"),
                ("someone dances, moving the arms.", "someone/PRON dance/VERB move/VERB the/DET arm/NOUN")],
    "getup_facedown": [("a person lying face down gets up.",
                        "a/DET person/NOUN lie/VERB face/NOUN down/ADV get/VERB up/ADP"),
                       ("someone stands up from lying on the stomach.",
                        "someone/PRON stand/VERB up/ADP from/ADP lie/VERB on/ADP the/DET stomach/NOUN")],
    "getup_faceup": [("a person lying on the back gets up.",
                      "a/DET person/NOUN lie/VERB on/ADP the/DET back/NOUN get/VERB up/ADP"),
                     ("someone stands up from lying face up.",
                      "someone/PRON stand/VERB up/ADP from/ADP lie/VERB face/NOUN up/ADV")],
    "jump": [("a person jumps forward.", "a/DET person/NOUN jump/VERB forward/ADV"),
             ("someone jumps with both feet.", "someone/PRON jump/VERB with/ADP both/DET foot/NOUN")],
    "kick": [("a person kicks with the right leg.", "a/DET person/NOUN kick/VERB with/ADP the/DET right/ADJ leg/NOUN"),
             ("someone kicks forward.", "someone/PRON kick/VERB forward/ADV")],
    "punch": [("a person punches forward.", "a/DET person/NOUN punch/VERB forward/ADV"),
              ("someone throws a punch.", "someone/PRON throw/VERB a/DET punch/NOUN")],
    "roll": [("a person rolls forward on the ground.", "a/DET person/NOUN roll/VERB forward/ADV on/ADP the/DET ground/NOUN"),
             ("someone does a forward roll.", "someone/PRON do/VERB a/DET forward/ADJ roll/NOUN")],
    "run": [("a person runs forward.", "a/DET person/NOUN run/VERB forward/ADV"),
            ("someone jogs ahead.", "someone/PRON jog/VERB ahead/ADV")],
    "spin": [("a person spins around.", "a/DET person/NOUN spin/VERB around/ADV"),
             ("someone turns around on the spot.", "someone/PRON turn/VERB around/ADV on/ADP the/DET spot/NOUN")],
    "spinkick": [("a person does a spinning kick.", "a/DET person/NOUN do/VERB a/DET spinning/ADJ kick/NOUN"),
                 ("someone spins and kicks.", "someone/PRON spin/VERB and/CCONJ kick/VERB")],
    "walk": [("a person walks forward.", "a/DET person/NOUN walk/VERB forward/ADV"),
             ("someone takes a few steps ahead.", "someone/PRON take/VERB a/DET few/ADJ step/NOUN ahead/ADV")],
    "walker_walk_forward": [("a person walks forward.", "a/DET person/NOUN walk/VERB forward/ADV")],
    "walker_turn_left0": [("a person walks and turns left.", "a/DET person/NOUN walk/VERB and/CCONJ turn/VERB left/ADV")],
    "walker_turn_left1": [("someone walks, turning to the left.",
                           "someone/PRON walk/VERB turn/VERB to/ADP the/DET left/NOUN")],
    "walker_turn_right0": [("a person walks and turns right.", "a/DET person/NOUN walk/VERB and/CCONJ turn/VERB right/ADV")],
    "walker_turn_right1": [("someone walks, turning to the right.",
                            "someone/PRON walk/VERB turn/VERB to/ADP the/DET right/NOUN")],
}


def captions_for(action: str) -> list[hml.Caption]:
    """Captions of a DeepMimic action name; a generic sentence for actions not in the table."""
    if action in _CAPTIONS:
        return [hml.Caption(text, tuple(tokens.split())) for text, tokens in _CAPTIONS[action]]
    words = action.replace("_", " ")
    return [hml.Caption(f"a person does {words}.",
                        ("a/DET", "person/NOUN", "do/VERB") + tuple(f"{w}/NOUN" for w in words.split()))]


@dataclasses.dataclass(frozen=True)
class MocapFolderSummary:
    root: Path
    rows: tuple[tuple[str, int, int], ...]  # (clip, frames, captions) per written motion
    seconds: float

    @property
    def frames(self) -> int:
        return sum(frames for _, frames, _ in self.rows)

    def table(self) -> str:
        lines = [f"{'motion':<26} {'frames':>7} {'seconds':>8} {'captions':>8}"]
        lines += [f"{name:<26} {frames:>7d} {frames / hml.FPS:>8.2f} {caps:>8d}" for name, frames, caps in self.rows]
        hours = self.frames / hml.FPS / 3600.0
        lines.append(f"{'total: ' + str(len(self.rows)) + ' motions':<26} {self.frames:>7d} "
                     f"{self.frames / hml.FPS:>8.2f} {sum(c for *_, c in self.rows):>8d}")
        lines.append(f"{hours:.4f} hours at {hml.FPS} fps; written to {self.root} in {self.seconds:.1f} s")
        return "\n".join(lines)


def build_deepmimic_folder(out: Path, clips: Optional[Sequence[str]] = None, mirror: bool = True,
                           overwrite: bool = False, progress: bool = True) -> MocapFolderSummary:
    """Writes the DeepMimic clips (all, or the named ones) as a HumanML3D folder at `out`.

    Splits: `deepmimic` and `train` hold every motion (originals and mirrors), `all` too.
    """
    start = time.perf_counter()
    available = list_deepmimic_clips()
    names = list(clips) if clips else list(available)
    unknown = [name for name in names if name not in available]
    if unknown:
        raise T2LMError(f"--clips: unknown DeepMimic clip(s) {unknown}; available: {sorted(available)}")
    out = check_output_folder(out, overwrite, "--out")

    motions: dict[str, tuple[np.ndarray, np.ndarray, list[hml.Caption]]] = {}
    rows = []
    for name in tqdm(names, desc="deepmimic clips", disable=not progress):
        joints = deepmimic_to_t2m(name)
        captions = captions_for(name)
        variants = [(f"dm_{name}", joints, captions)]
        if mirror:
            variants.append((f"M_dm_{name}", np.asarray(mirror_joints(joints)), [c.mirrored() for c in captions]))
        for motion_id, variant_joints, variant_captions in variants:
            features = np.asarray(joints_to_features(variant_joints, T2M_SKELETON), np.float32)
            # new_joints holds the joints recovered from the features, as HumanML3D's script saves them.
            recovered = np.asarray(features_to_joints(features), np.float32)
            motions[motion_id] = (features, recovered, variant_captions)
            rows.append((motion_id, features.shape[0], len(variant_captions)))
    ids = list(motions)
    root = hml.write_folder(out, motions, {"deepmimic": ids, "train": ids, "all": ids}, overwrite=overwrite)
    return MocapFolderSummary(Path(root), tuple(rows), time.perf_counter() - start)


def caption_tokens(text: str) -> tuple[str, ...]:
    """HumanML3D-style 'word/POS' tokens of a caption: words the starter corpus' lexicon knows get its lemma
    and part of speech, others their lower-case form and OTHER (what the evaluator's word vectorizer reads
    for an unknown part of speech)."""
    from t2lm_jax.corpus.phrasing import lexicon

    table = lexicon()
    tokens = []
    for piece in text.split():
        word = piece.strip(",.;:!?\"'()").lower()
        if not word:
            continue
        lemma, tags = table.get(word, (word, ("OTHER",)))
        tokens.append(f"{lemma}/{tags[0]}")
    return tuple(tokens)


def read_caption_source(path: Path) -> dict[str, list[hml.Caption]]:
    """Captions per motion ID: a file of `ID#caption` lines (several per ID allowed; blank lines and lines
    starting with '#' skipped), or a HumanML3D `texts/` folder of ID.txt files."""
    path = Path(path)
    if path.is_dir():
        return {text.stem: hml.read_texts(text) for text in sorted(path.glob("*.txt"))}
    try:
        content = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise T2LMError(f"--captions: {path} does not exist") from None
    except (OSError, UnicodeDecodeError) as error:
        raise T2LMError(f"--captions: {path} cannot be read ({error})") from None
    captions: dict[str, list[hml.Caption]] = {}
    for lineno, line in enumerate(content.splitlines(), start=1):
        stripped = line.strip()
        if not stripped or stripped.startswith("#"):
            continue
        motion_id, sep, text = stripped.partition("#")
        if not sep or not motion_id.strip() or not text.strip():
            raise T2LMError(f"{path}:{lineno}: expected 'ID#caption', got {stripped[:60]!r}")
        captions.setdefault(motion_id.strip(), []).append(hml.Caption(text.strip(), caption_tokens(text)))
    if not captions:
        raise T2LMError(f"{path}: no captions")
    return captions


def _bvh_splits(ids: Sequence[str]) -> dict[str, list[str]]:
    """train / val / test of the originals (8 : 1 : 1 by sorted order, every motion in each when there are
    fewer than 10), each with its mirror, and all."""
    originals = sorted(i for i in ids if not i.startswith("M_") or i[2:] not in ids)
    if len(originals) < 10:
        parts = {"train": originals, "val": originals, "test": originals}
    else:
        parts = {"train": [i for k, i in enumerate(originals) if k % 10 not in (8, 9)],
                 "val": [i for k, i in enumerate(originals) if k % 10 == 8],
                 "test": [i for k, i in enumerate(originals) if k % 10 == 9]}
    with_mirrors = {name: [m for i in part for m in (i, "M_" + i) if m in ids] for name, part in parts.items()}
    return dict(with_mirrors, all=sorted(ids))


@dataclasses.dataclass(frozen=True)
class BvhFolderSummary(MocapFolderSummary):
    failed: tuple[tuple[str, str], ...] = ()  # (file, why) of the files not written
    warnings: tuple[str, ...] = ()

    def table(self) -> str:
        lines = [super().table()]
        lines += [f"warning: {message}" for message in self.warnings]
        lines += [f"not written: {name}: {why}" for name, why in self.failed]
        return "\n".join(lines)


def build_bvh_folder(source: Path, captions: Path, out: Path, mirror: bool = True, overwrite: bool = False,
                     progress: bool = True) -> BvhFolderSummary:
    """Writes the BVH files of folder `source` (any humanoid convention: `motion.retarget`) with their
    captions as a HumanML3D folder at `out`: features, joints, texts, splits (`_bvh_splits`), Mean/Std. A
    file that cannot be read or mapped, is shorter than HumanML3D's 40 frames at 20 fps, or has no caption,
    is listed with the reason in the summary; the others are written. T2LMError when none can be."""
    import warnings

    from t2lm_jax.motion.bvh import read_bvh
    from t2lm_jax.motion.retarget import retarget_to_t2m

    start = time.perf_counter()
    source = Path(source)
    if not source.is_dir():
        raise T2LMError(f"--input={source}: not a folder of BVH files")
    files = sorted(p for p in source.iterdir() if p.suffix.lower() == ".bvh")
    if not files:
        raise T2LMError(f"--input={source}: no .bvh files in it")
    caption_table = read_caption_source(captions)
    out = check_output_folder(out, overwrite, "--out")
    shortest = hml.default_min_motion_len(22)
    motions, rows, failed, notes = {}, [], [], []
    # The bar is drawn on a terminal only and cleared when done, so a failure's one line stands alone.
    for path in tqdm(files, desc="bvh files", disable=None if progress else True, leave=False):
        motion_id = path.stem
        if motion_id not in caption_table:
            failed.append((path.name, f"no caption for ID {motion_id!r} in {captions}"))
            continue
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            try:
                joints = retarget_to_t2m(read_bvh(path), fps=hml.FPS)
            except T2LMError as error:
                failed.append((path.name, str(error).removeprefix(f"{path}: ")))
                continue
        notes.extend(str(w.message) for w in caught)
        if len(joints) < shortest:
            failed.append((path.name, f"{len(joints)} frames at {hml.FPS} fps, fewer than HumanML3D's {shortest}"))
            continue
        joints = joints - np.array([0.0, joints[..., 1].min(), 0.0], np.float32)  # feet on the floor
        variants = [(motion_id, joints, caption_table[motion_id])]
        if mirror:
            variants.append((f"M_{motion_id}", np.asarray(mirror_joints(joints)),
                             [c.mirrored() for c in caption_table[motion_id]]))
        for variant_id, variant_joints, variant_captions in variants:
            features = np.asarray(joints_to_features(variant_joints, T2M_SKELETON), np.float32)
            recovered = np.asarray(features_to_joints(features), np.float32)
            motions[variant_id] = (features, recovered, variant_captions)
            rows.append((variant_id, features.shape[0], len(variant_captions)))
    if not motions:
        reasons = "; ".join(f"{name}: {why}" for name, why in failed[:5])
        raise T2LMError(f"--input={source}: none of the {len(files)} BVH files could be written ({reasons})")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", hml.ConstantFeatureWarning)
        root = hml.write_folder(out, motions, _bvh_splits(list(motions)), overwrite=overwrite)
    for caught_warning in caught:
        if issubclass(caught_warning.category, hml.ConstantFeatureWarning):
            notes.append(str(caught_warning.message))
        else:  # not ours to summarise: shown as it would have been
            warnings.showwarning(caught_warning.message, caught_warning.category, caught_warning.filename,
                                 caught_warning.lineno)
    return BvhFolderSummary(Path(root), tuple(rows), time.perf_counter() - start, tuple(failed), tuple(notes))
