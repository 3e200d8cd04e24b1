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
