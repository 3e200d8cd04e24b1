"""Which source joint is which T2M joint, read from the names' meaning and the hierarchy — not from one table
per vendor.

A name is split into words (namespace prefixes such as "mixamorig:" dropped, camelCase, "_", ".", " " and
digits as separators) and read for a side (Left / Right / L / R / l_ / _l / .L ...) and a body part (hips,
spine / chest / abdomen, neck, head, collar / clavicle, upper arm, forearm / elbow, hand / wrist, thigh /
hip, shin / knee / leg, foot / ankle, toe / ball; twist and roll helpers ignored). The words alone do not
decide everything — "Shoulder" is the collar in Mixamo and CMU files and the upper arm in Biovision and SMPL
ones, "Leg" is the shin in Mixamo and the whole leg elsewhere — so the limbs are found by their one
unambiguous joint and walked along the hierarchy:

  * elbow: the sided joint named forearm / lower arm / elbow; shoulder: its nearest ancestor that is not a
    twist helper; collar: the shoulder's parent when it is on the same side (otherwise interpolated); wrist:
    the elbow's nearest descendant named hand / wrist (else its first child joint);
  * knee: the sided joint named knee / shin / calf / lower leg, or "leg" without "up" / "upper" / "thigh";
    hip: its nearest ancestor that is not a helper and does not sit on its parent (CMU's LHipJoint does:
    LeftUpLeg is the hip); ankle: the knee's descendant named foot / ankle (else its first child); toe: the
    ankle's child joint (else interpolated);
  * pelvis: the lowest common ancestor of the two hips; spine3: that of the two shoulder chains (where the
    arms attach); head: the centre joint named head (not "head top" / "end"); neck: the head's nearest
    ancestor named neck that is not at zero distance from its child; spine1 / spine2: the first and the
    middle of the joints strictly between pelvis and spine3 that do not sit on their parents (missing ones
    are interpolated by `retarget_to_t2m`).

"Sits on its parent": the joint's distance to its parent is below 1 % of the skeleton's height over the
motion's frames.
"""

from __future__ import annotations

import os
import re
from typing import Optional, Sequence

import numpy as np

from t2lm_jax.errors import T2LMError
from t2lm_jax.motion.skeleton import T2M_JOINT_NAMES

_PARTS = {
    "pelvis": {"hips", "pelvis", "root"},
    "spine": {"spine", "chest", "ab", "abdomen", "torso", "back", "lowerback", "upperchest", "waist", "belly"},
    "neck": {"neck"},
    "head": {"head"},
    "collar": {"collar", "clavicle", "clav", "collarbone"},
    "upper_arm": {"upperarm", "shldr", "bicep", "humerus", "shoulder", "arm"},
    "forearm": {"forearm", "lowerarm", "elbow", "lowarm", "radius"},
    "hand": {"hand", "wrist", "palm"},
    "thigh": {"thigh", "upleg", "upperleg", "femur", "hip"},
    "shin": {"knee", "shin", "calf", "lowerleg", "lowleg", "leg", "tibia"},
    "foot": {"foot", "ankle"},
    "toe": {"toe", "toes", "ball", "toebase"},
}
_HELPER_WORDS = {"twist", "roll", "nub", "end", "site", "top", "tip", "ik", "pole", "target", "helper"}
_LEFT, _RIGHT = {"left", "l", "lft"}, {"right", "r", "rt", "rgt"}
_FINGER_WORDS = {"thumb", "index", "middle", "ring", "pinky", "finger", "fingers", "pinkie", "mid"}


def name_words(name: str) -> list[str]:
    """Lowercase words of a joint name: the part after the last ':' or '|', split at camelCase, digits and
    separators; joined compounds are split too ("UpLeg" → up, leg; "LHipJoint" → l, hip, joint)."""
    base = re.split(r"[:|]", name)[-1]
    words = []
    for chunk in re.split(r"[^A-Za-z]+", base):
        found = re.findall(r"[A-Z]+(?=[A-Z][a-z])|[A-Z]?[a-z]+|[A-Z]+", chunk)
        # "LUArm", "RFArm" (OptiTrack Motive): a side letter glued to an abbreviation.
        if found and len(found[0]) == 2 and found[0][0] in "LR" and found[0].isupper() and len(found) > 1:
            found = [found[0][0], found[0][1]] + found[1:]
        words.extend(found)
    return [word.lower() for word in words if word]


def joint_side(name: str) -> Optional[str]:
    """"left", "right" or None from the first or last word (Left / L / l_ / _l / .L ...)."""
    words = name_words(name)
    if not words:
        return None
    for word in (words[0], words[-1]):
        if word in _LEFT:
            return "left"
        if word in _RIGHT:
            return "right"
    # "lShldr", "rThigh" (DAZ / Poser) read as one word "l" + rest only when camelCase split it; also
    # "LeftArm" style joined lowercase names: "leftarm".
    joined = "".join(words)
    for prefix, side in (("left", "left"), ("right", "right")):
        if joined.startswith(prefix) or joined.endswith(prefix):
            return side
    return None


def joint_part(name: str) -> Optional[str]:
    """The body part a name says (a key of the module's table), or None; helpers (twist, end, ...) and
    fingers give None."""
    words = name_words(name)
    if set(words) & (_HELPER_WORDS | _FINGER_WORDS):
        return None
    words = [w for w in words if w not in _LEFT | _RIGHT | {"joint", "jnt", "bone", "bn", "def", "mixamorig"}]
    joined = "".join(words)
    # Compounds first: the words that make "upper arm", "fore arm", "up leg" one part.
    for compound, part in (("forearm", "forearm"), ("lowerarm", "forearm"), ("lowarm", "forearm"),
                           ("farm", "forearm"), ("upperarm", "upper_arm"), ("uarm", "upper_arm"), ("upleg", "thigh"), ("upperleg", "thigh"),
                           ("lowerleg", "shin"), ("lowleg", "shin"), ("toebase", "toe"), ("lowerback", "spine"),
                           ("upperchest", "spine"), ("headtop", None)):
        if compound in joined:
            return part
    for word in words:
        for part, keys in _PARTS.items():
            if word in keys:
                return part
    return None


def _without_common_prefix(names: Sequence[str]) -> list[str]:
    """The names without a prefix every one of them starts with up to a separator ("Skeleton_", "Bip01 ",
    "rig."): a rig's own name, which says nothing about the joint."""
    common = os.path.commonprefix([re.split(r"[:|]", name)[-1] for name in names]) if len(names) > 2 else ""
    cut = max(common.rfind(sep) for sep in "_ .-") + 1 if common else 0
    return [re.split(r"[:|]", name)[-1][cut:] for name in names]


def _depth_order(parents: Sequence[int]) -> list[int]:
    depth = []
    for joint in range(len(parents)):
        d, p = 0, parents[joint]
        while p >= 0:
            d, p = d + 1, parents[p]
        depth.append(d)
    return sorted(range(len(parents)), key=lambda j: (depth[j], j))


def _ancestors(parents: Sequence[int], joint: int) -> list[int]:
    out, p = [], parents[joint]
    while p >= 0:
        out.append(p)
        p = parents[p]
    return out


def _lowest_common_ancestor(parents: Sequence[int], a: int, b: int) -> int:
    chain = [a] + _ancestors(parents, a)
    for joint in [b] + _ancestors(parents, b):
        if joint in chain:
            return joint
    raise T2LMError("the two joints have no common ancestor (not one hierarchy)")


def map_by_meaning(names: Sequence[str], parents: Sequence[int], joints: np.ndarray,
                   source: str = "mocap") -> dict[str, Optional[int]]:
    """{T2M joint name: source joint index, or None where `retarget_to_t2m` interpolates} for a hierarchy of
    `names` / `parents` whose positions over time are `joints` [T, J, 3] (see the module docstring).
    T2LMError naming what could not be found, with the source names."""
    names, parents = list(names), list(parents)
    joints = np.asarray(joints, np.float64)
    label = _without_common_prefix(names)
    children = [[] for _ in names]
    for joint, parent in enumerate(parents):
        if parent >= 0:
            children[parent].append(joint)
    end_site = [not children[j] and names[j].endswith("_end") for j in range(len(names))]
    height = float(np.ptp(joints[..., :], axis=1).max()) or 1.0
    length = np.array([0.0 if p < 0 else float(np.mean(np.linalg.norm(joints[:, j] - joints[:, p], axis=-1)))
                       for j, p in enumerate(parents)])
    on_parent = length < 0.01 * height
    side = [None if end_site[j] else joint_side(n) for j, n in enumerate(label)]
    part = [None if end_site[j] else joint_part(n) for j, n in enumerate(label)]
    order = _depth_order(parents)

    def fail(what: str) -> T2LMError:
        shown = ", ".join(n for j, n in enumerate(names) if not end_site[j])
        return T2LMError(f"{source}: cannot map onto the T2M skeleton by joint meaning: {what}; source joints: "
                         f"{shown}; pass name_map={{t2m_joint_name: source_joint_name}}")

    def helper(joint: int) -> bool:
        return part[joint] is None and bool(set(name_words(label[joint])) & _HELPER_WORDS)

    def find(wanted: str, which: str) -> int:
        found = [j for j in order if side[j] == which and part[j] == wanted]
        if not found:
            raise fail(f"no {which} {wanted.replace('_', ' ')} joint")
        return found[0]

    def up(joint: int, skip_on_parent: bool = False) -> int:
        for ancestor in _ancestors(parents, joint):
            if helper(ancestor) or (skip_on_parent and on_parent[ancestor]):
                continue
            return ancestor
        raise fail(f"{names[joint]} has no parent joint")

    def down(joint: int, wanted: tuple[str, ...]) -> Optional[int]:
        """The nearest descendant of `joint` of a `wanted` part (breadth first), else its first child joint."""
        frontier = list(children[joint])
        while frontier:
            named = [j for j in frontier if part[j] in wanted]
            if named:
                return named[0]
            frontier = [c for j in frontier for c in children[j]]
        real = [c for c in children[joint] if not end_site[c] and not helper(c)]
        return real[0] if real else None

    found: dict[str, Optional[int]] = {name: None for name in T2M_JOINT_NAMES}
    for which in ("left", "right"):
        elbow = find("forearm", which)
        shoulder = up(elbow)
        collar = parents[shoulder]
        wrist = down(elbow, ("hand",))
        if wrist is None:
            raise fail(f"nothing below the {which} elbow {names[elbow]} for a wrist")
        knee = find("shin", which)
        hip = up(knee, skip_on_parent=True)
        ankle = down(knee, ("foot",))
        if ankle is None:
            raise fail(f"nothing below the {which} knee {names[knee]} for an ankle")
        toe = down(ankle, ("toe",))
        found.update({f"{which}_shoulder": shoulder, f"{which}_elbow": elbow, f"{which}_wrist": wrist,
                      f"{which}_hip": hip, f"{which}_knee": knee, f"{which}_ankle": ankle,
                      f"{which}_foot": toe if toe is not None and not on_parent[toe] else None,
                      f"{which}_collar": collar if collar >= 0 and side[collar] == which and not on_parent[collar]
                      else None})
    pelvis = _lowest_common_ancestor(parents, found["left_hip"], found["right_hip"])
    arm_roots = [found[f"{w}_collar"] if found[f"{w}_collar"] is not None else found[f"{w}_shoulder"]
                 for w in ("left", "right")]
    spine3 = _lowest_common_ancestor(parents, *arm_roots)
    heads = [j for j in order if part[j] == "head" and side[j] is None]
    if not heads:
        raise fail("no head joint")
    head = heads[0]
    necks = [a for a in _ancestors(parents, head) if part[a] == "neck"]  # nearest first
    neck = next((a for a in necks if not on_parent[a]), necks[0] if necks else None)
    if neck is not None and (spine3 == neck or neck in _ancestors(parents, spine3)):
        spine3 = parents[neck]  # arms hung from the neck: the chest is below it
    chain = list(reversed(_ancestors(parents, spine3)))  # root ... parent of spine3
    between = chain[chain.index(pelvis) + 1:] if pelvis in chain else []
    between = [a for a in between if not on_parent[a] and not helper(a)]
    found.update(pelvis=pelvis, spine3=spine3 if spine3 != pelvis else None, head=head, neck=neck)
    if between:
        found["spine1"] = between[0]
        if len(between) > 1:
            found["spine2"] = between[len(between) // 2]
    return found


def mapping_report(names: Sequence[str], found: dict[str, Optional[int]]) -> list[tuple[str, str]]:
    """(T2M joint, the source joint it comes from or "interpolated") in T2M order."""
    return [(t2m, names[found[t2m]] if found.get(t2m) is not None else "interpolated") for t2m in T2M_JOINT_NAMES]


__all__: Sequence[str] = ("joint_part", "joint_side", "map_by_meaning", "mapping_report", "name_words")
