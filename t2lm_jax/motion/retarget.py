"""Mapping imported mocap onto the 22-joint T2M (HumanML3D / SMPL body) layout, Y up, metres.

`retarget_to_t2m` picks source joints by name, resamples to the target frame rate, rotates the
file's up axis onto +Y (a proper rotation, so a right-handed frame stays right-handed and the
subject's left stays +x when it faces +z), and fills T2M joints that the source lacks:

  * spine1, spine2, spine3, neck: placed on the straight line between the nearest mapped joints of
    the chain pelvis-spine1-spine2-spine3-neck-head, at the fractions given by the T2M target bone
    lengths (so with only pelvis, neck and head, the spine joints spread along pelvis->neck);
  * left/right collar: on the line spine3->shoulder, at the fraction of the T2M target lengths
    (spine3->collar : collar->shoulder);
  * left/right foot (toe): ankle + 0.30 * shin length along the body's horizontal forward
    direction (from the hips: forward = (left_hip - right_hip) x up) - 0.10 * shin length up.

The other 14 joints (`ESSENTIAL_T2M_JOINTS`) must come from the source; if any is missing a
T2LMError lists them. Names are matched case-insensitively, ignoring a namespace prefix up to the
last ':' or '|' (e.g. "mixamorig:") and non-alphanumerics; a source name that ends with the wanted
name (e.g. "mixamorigLeftArm") matches when it is the only one that does.

By default joints are mapped by meaning (`t2lm_jax.motion.joint_meaning.map_by_meaning`: sides and body parts
read from the names, limbs walked along the hierarchy), which covers Biovision, Unreal, Blender, DAZ, Rokoko
and other conventions besides the three tables below; the tables stay selectable by name and are the fallback.
Built-in name maps (`NAME_MAPS`): "cmu" (the CMU BVH conversions: Hips, LHipJoint, LeftUpLeg, ...,
LowerBack, Spine, Spine1, Neck, Neck1, Head, LeftShoulder, LeftArm, ...), "mixamo" (Hips, Spine,
Spine1, Spine2, Neck, Head, LeftShoulder, LeftArm, ...), "t2m" (the T2M names themselves, and SMPL's
Pelvis, L_Hip, ...). With `name_map=None` the map is detected: a map that finds every essential
joint beats one that does not; then more names that only its convention uses (CMU: LHipJoint,
RHipJoint, LowerBack, Neck1; Mixamo: Spine2, HeadTop_End, a "mixamorig" prefix); then a larger
fraction of its own source names found; then the order above.

CMU notes: LowerBack, Neck and LeftShoulder sit at zero offset from their parents (Hips, Spine1), so
the map uses Spine -> spine1, Spine1 -> spine3, Neck1 -> neck, interpolates spine2, and interpolates
the collars rather than put them on top of spine3.
"""

from __future__ import annotations

import logging
import re
from typing import Mapping, Optional, Sequence, Union

import numpy as np

from t2lm_jax.errors import T2LMError
from t2lm_jax.motion.mocap import Mocap, check_finite, resample_linear
from t2lm_jax.motion.skeleton import T2M_JOINT_NAMES, T2M_SKELETON

_LOG = logging.getLogger(__name__)

ESSENTIAL_T2M_JOINTS = (
    "pelvis", "left_hip", "right_hip", "left_knee", "right_knee", "left_ankle", "right_ankle",
    "head", "left_shoulder", "right_shoulder", "left_elbow", "right_elbow", "left_wrist", "right_wrist",
)
INTERPOLATED_T2M_JOINTS = tuple(n for n in T2M_JOINT_NAMES if n not in ESSENTIAL_T2M_JOINTS)

# Each T2M joint -> candidate source names (first found wins); () means "always interpolate".
CMU_NAME_MAP: dict[str, tuple[str, ...]] = {
    "pelvis": ("Hips",),
    "left_hip": ("LeftUpLeg",), "right_hip": ("RightUpLeg",),
    "spine1": ("Spine",),
    "left_knee": ("LeftLeg",), "right_knee": ("RightLeg",),
    "spine2": (),
    "left_ankle": ("LeftFoot",), "right_ankle": ("RightFoot",),
    "spine3": ("Spine1",),
    "left_foot": ("LeftToeBase",), "right_foot": ("RightToeBase",),
    "neck": ("Neck1",),
    "left_collar": (), "right_collar": (),
    "head": ("Head",),
    "left_shoulder": ("LeftArm",), "right_shoulder": ("RightArm",),
    "left_elbow": ("LeftForeArm",), "right_elbow": ("RightForeArm",),
    "left_wrist": ("LeftHand",), "right_wrist": ("RightHand",),
}

MIXAMO_NAME_MAP: dict[str, tuple[str, ...]] = {
    "pelvis": ("Hips",),
    "left_hip": ("LeftUpLeg",), "right_hip": ("RightUpLeg",),
    "spine1": ("Spine",),
    "left_knee": ("LeftLeg",), "right_knee": ("RightLeg",),
    "spine2": ("Spine1",),
    "left_ankle": ("LeftFoot",), "right_ankle": ("RightFoot",),
    "spine3": ("Spine2",),
    "left_foot": ("LeftToeBase", "LeftToe_End"), "right_foot": ("RightToeBase", "RightToe_End"),
    "neck": ("Neck",),
    "left_collar": ("LeftShoulder",), "right_collar": ("RightShoulder",),
    "head": ("Head",),
    "left_shoulder": ("LeftArm",), "right_shoulder": ("RightArm",),
    "left_elbow": ("LeftForeArm",), "right_elbow": ("RightForeArm",),
    "left_wrist": ("LeftHand",), "right_wrist": ("RightHand",),
}

_SMPL_NAMES = (
    "Pelvis", "L_Hip", "R_Hip", "Spine1", "L_Knee", "R_Knee", "Spine2", "L_Ankle", "R_Ankle", "Spine3",
    "L_Foot", "R_Foot", "Neck", "L_Collar", "R_Collar", "Head", "L_Shoulder", "R_Shoulder", "L_Elbow",
    "R_Elbow", "L_Wrist", "R_Wrist",
)
T2M_NAME_MAP: dict[str, tuple[str, ...]] = {
    t2m: (t2m, smpl) for t2m, smpl in zip(T2M_JOINT_NAMES, _SMPL_NAMES)
}

NAME_MAPS: dict[str, dict[str, tuple[str, ...]]] = {
    "cmu": CMU_NAME_MAP, "mixamo": MIXAMO_NAME_MAP, "t2m": T2M_NAME_MAP,
}

# Names that only one convention uses, to tell them apart when both maps find the essentials.
_SIGNATURES: dict[str, tuple[str, ...]] = {
    "cmu": ("LHipJoint", "RHipJoint", "LowerBack", "Neck1"),
    "mixamo": ("Spine2", "HeadTop_End"),
    "t2m": (),
}

_T2M_INDEX = {name: i for i, name in enumerate(T2M_JOINT_NAMES)}
_BONE = T2M_SKELETON.target_bone_lengths  # joint j to its parent, metres
_SPINE_CHAIN = (0, 3, 6, 9, 12, 15)  # pelvis, spine1, spine2, spine3, neck, head
_FOOT_FORWARD, _FOOT_DOWN = 0.30, 0.10  # toe placement, in shin lengths


def _normalize(name: str) -> str:
    return re.sub(r"[^0-9a-z]", "", re.split(r"[:|]", name)[-1].lower())


def _find(source_names: Sequence[str], wanted: str) -> Optional[int]:
    """Index of the source joint called `wanted` (exact, then normalized, then unique suffix)."""
    if wanted in source_names:
        return source_names.index(wanted)
    key = _normalize(wanted)
    if not key:
        return None
    normalized = [_normalize(n) for n in source_names]
    exact = [i for i, n in enumerate(normalized) if n == key]
    if exact:
        return exact[0]
    suffix = [i for i, n in enumerate(normalized) if n.endswith(key)]
    return suffix[0] if len(suffix) == 1 else None


def _apply_map(source_names: Sequence[str], table: Mapping[str, Sequence[str]]
               ) -> tuple[dict[str, Optional[int]], int, int]:
    """(t2m name -> source index or None, number of entries found, number of entries)."""
    found: dict[str, Optional[int]] = {}
    hits = total = 0
    for t2m_name in T2M_JOINT_NAMES:
        candidates = tuple(table.get(t2m_name, ()))
        index = None
        for candidate in candidates:
            index = _find(source_names, candidate)
            if index is not None:
                break
        found[t2m_name] = index
        if candidates:
            total += 1
            hits += index is not None
    return found, hits, total


def _missing_essentials(found: Mapping[str, Optional[int]]) -> list[str]:
    return [n for n in ESSENTIAL_T2M_JOINTS if found.get(n) is None]


def map_joints_to_t2m(
    names: Sequence[str],
    name_map: Union[None, str, Mapping[str, Optional[str]]] = None,
    source: str = "mocap",
    parents: Optional[Sequence[int]] = None,
    joints: Optional[np.ndarray] = None,
) -> tuple[str, dict[str, Optional[int]]]:
    """Matches source joints to the T2M joints.

    Args:
      names: the source joint names.
      name_map: None (by meaning when `parents` and `joints` are given, `t2m_jax.motion.joint_meaning`;
        else, or when that fails, detect among `NAME_MAPS`), "meaning", the name of a built-in map, or a
        user map {t2m_joint_name: source_joint_name or None}; T2M joints left out are treated as missing.
      source: used in error messages.
      parents, joints: the hierarchy and the positions [T, J, 3] the meaning-based mapping reads.

    Returns:
      (the map used: "meaning", "cmu", "mixamo", "t2m" or "user", {t2m name: source index or None}).

    Raises:
      T2LMError: unknown map / T2M names / source names, or essential joints missing.
    """
    names = tuple(names)
    if name_map in (None, "meaning") and parents is not None and joints is not None:
        from t2lm_jax.motion.joint_meaning import map_by_meaning

        try:
            found = map_by_meaning(names, parents, joints, source)
        except T2LMError:
            if name_map == "meaning":
                raise
        else:
            if not _missing_essentials(found):
                return "meaning", found
    if name_map == "meaning":
        raise T2LMError(f"{source}: the meaning-based mapping needs the hierarchy and positions")
    if isinstance(name_map, str):
        if name_map not in NAME_MAPS:
            raise T2LMError(f"{source}: unknown name map {name_map!r}; built-in maps: "
                            f"{', '.join(NAME_MAPS)}")
        found, _, _ = _apply_map(names, NAME_MAPS[name_map])
        chosen = name_map
    elif name_map is not None:
        unknown_keys = [k for k in name_map if k not in _T2M_INDEX]
        if unknown_keys:
            raise T2LMError(f"{source}: name_map has keys that are not T2M joints: {unknown_keys}; "
                            f"T2M joints are {', '.join(T2M_JOINT_NAMES)}")
        found = {n: None for n in T2M_JOINT_NAMES}
        unknown_values = []
        for t2m_name, source_name in name_map.items():
            if source_name is None:
                continue
            index = _find(names, str(source_name))
            if index is None:
                unknown_values.append(source_name)
            found[t2m_name] = index
        if unknown_values:
            raise T2LMError(f"{source}: name_map names source joints that are not in the file: "
                            f"{unknown_values}; available: {_preview(names)}")
        chosen = "user"
    else:
        scored = []
        for order, (map_name, table) in enumerate(NAME_MAPS.items()):
            found_here, hits, total = _apply_map(names, table)
            complete = not _missing_essentials(found_here)
            signature = sum(_find(names, n) is not None for n in _SIGNATURES.get(map_name, ()))
            if map_name == "mixamo":
                signature += any("mixamorig" in n.lower() for n in names)
            scored.append(((complete, signature, hits / max(total, 1), -order), map_name, found_here))
        _, chosen, found = max(scored, key=lambda item: item[0])
    missing = _missing_essentials(found)
    if missing:
        raise T2LMError(
            f"{source}: cannot map onto the T2M skeleton (name map {chosen!r}): missing essential "
            f"joints {', '.join(missing)}; source joints: {_preview(names)}; pass "
            "name_map={t2m_joint_name: source_joint_name}"
        )
    return chosen, found


def _preview(names: Sequence[str], limit: int = 40) -> str:
    shown = ", ".join(names[:limit])
    return shown + (f", ... ({len(names)} in all)" if len(names) > limit else "")


# Proper rotations taking the named up axis onto +y.
_UP_ROTATIONS = {
    "y": np.eye(3),
    "-y": np.diag([1.0, -1.0, -1.0]),                                    # 180 deg about x
    "z": np.array([[1.0, 0, 0], [0, 0, 1.0], [0, -1.0, 0]]),             # -90 deg about x
    "-z": np.array([[1.0, 0, 0], [0, 0, -1.0], [0, 1.0, 0]]),            # +90 deg about x
    "x": np.array([[0, -1.0, 0], [1.0, 0, 0], [0, 0, 1.0]]),             # +90 deg about z
    "-x": np.array([[0, 1.0, 0], [-1.0, 0, 0], [0, 0, 1.0]]),            # -90 deg about z
}


def detect_up_axis(head: np.ndarray, feet: np.ndarray) -> str:
    """The signed axis ("y", "-z", ...) along which `head` [3] minus mean(`feet` [N, 3]) points most."""
    direction = np.asarray(head, np.float64) - np.mean(np.asarray(feet, np.float64), axis=0)
    axis = int(np.argmax(np.abs(direction)))
    return ("-" if direction[axis] < 0 else "") + "xyz"[axis]


def up_axis_rotation(up_axis: str) -> np.ndarray:
    """[3, 3] rotation (det +1) that takes `up_axis` ("x", "y", "z", optionally "-") onto +y."""
    key = up_axis.strip().lower().lstrip("+")
    if key not in _UP_ROTATIONS:
        raise T2LMError(f"unknown up_axis {up_axis!r}; expected 'auto', 'y', 'z' (or x, -y, -z, -x)")
    return _UP_ROTATIONS[key].copy()


def _lerp(a: np.ndarray, b: np.ndarray, fraction: float) -> np.ndarray:
    return a + (b - a) * fraction


def _fill_missing(joints: np.ndarray, present: Sequence[bool]) -> np.ndarray:
    """Fills the T2M joints not `present` in Y-up joints [T, 22, 3] (see the module doc)."""
    joints = joints.copy()
    present = list(present)
    # Spine chain: lerp between the nearest present neighbours by cumulative target length.
    cumulative = np.cumsum([0.0] + [_BONE[j] for j in _SPINE_CHAIN[1:]])
    for k, joint in enumerate(_SPINE_CHAIN):
        if present[joint]:
            continue
        lo = max(i for i in range(k) if present[_SPINE_CHAIN[i]])
        hi = min(i for i in range(k + 1, len(_SPINE_CHAIN)) if present[_SPINE_CHAIN[i]])
        fraction = (cumulative[k] - cumulative[lo]) / (cumulative[hi] - cumulative[lo])
        joints[:, joint] = _lerp(joints[:, _SPINE_CHAIN[lo]], joints[:, _SPINE_CHAIN[hi]], fraction)
    for chain_present in _SPINE_CHAIN:
        present[chain_present] = True
    # Collars on spine3 -> shoulder.
    for collar, shoulder in ((13, 16), (14, 17)):
        if not present[collar]:
            fraction = _BONE[collar] / (_BONE[collar] + _BONE[shoulder])
            joints[:, collar] = _lerp(joints[:, 9], joints[:, shoulder], fraction)
    # Toes from the ankles and the body's forward direction.
    if not (present[10] and present[11]):
        left = joints[:, 1] - joints[:, 2]
        forward = np.stack([-left[:, 2], np.zeros(len(left)), left[:, 0]], axis=-1)  # left x up
        norm = np.linalg.norm(forward, axis=-1, keepdims=True)
        forward = np.where(norm > 1e-9, forward / np.maximum(norm, 1e-9), np.array([0.0, 0.0, 1.0]))
        up = np.array([0.0, 1.0, 0.0])
        for toe, ankle, knee in ((10, 7, 4), (11, 8, 5)):
            if present[toe]:
                continue
            shin = np.linalg.norm(joints[:, ankle] - joints[:, knee], axis=-1, keepdims=True)
            joints[:, toe] = joints[:, ankle] + shin * (_FOOT_FORWARD * forward - _FOOT_DOWN * up)
    return joints


def retarget_to_t2m(
    mocap: Mocap,
    fps: Optional[float] = 20,
    name_map: Union[None, str, Mapping[str, Optional[str]]] = None,
    up_axis: str = "auto",
) -> np.ndarray:
    """Maps a Mocap onto the 22 T2M joints, Y up, metres, resampled to `fps`.

    Args:
      mocap: joint positions in metres (e.g. from `read_bvh`).
      fps: output frame rate (linear resampling with `resample_linear`); None keeps mocap.fps.
      name_map: None (by the joints' meaning and hierarchy; the built-in tables if that fails), "meaning",
        a built-in map name, or {t2m_joint_name: source_joint_name}; see `map_joints_to_t2m`.
      up_axis: "auto" (from the first frame: the axis along which head minus the mean of the feet
        points, sign included), or "y", "z" (also "x", "-y", "-z", "-x").

    Returns:
      float32 [T', 22, 3] joint positions in T2M order (`T2M_JOINT_NAMES`).
    """
    source = mocap.source or "mocap"
    chosen, found = map_joints_to_t2m(mocap.names, name_map, source, mocap.parents, mocap.joints)
    present = [found[n] is not None for n in T2M_JOINT_NAMES]
    gather = [found[n] if found[n] is not None else 0 for n in T2M_JOINT_NAMES]
    joints = np.asarray(mocap.joints, np.float64)[:, gather]
    joints[:, ~np.array(present)] = 0.0
    check_finite(joints, f"{source}: joint positions")

    if up_axis is None or str(up_axis).strip().lower() == "auto":
        feet = [10, 11] if present[10] and present[11] else [7, 8]
        axis = detect_up_axis(joints[0, 15], joints[0, feet])
    else:
        axis = str(up_axis)
    try:
        rotation = up_axis_rotation(axis)
    except T2LMError as err:
        raise T2LMError(f"{source}: {err}") from None

    if fps is not None and fps != mocap.fps:
        joints = resample_linear(joints, mocap.fps, float(fps))
    joints = joints @ rotation.T
    joints = _fill_missing(joints, present)
    interpolated = [n for n, p in zip(T2M_JOINT_NAMES, present) if not p]
    _LOG.info("%s: name map %r, up axis %s, interpolated joints: %s", source, chosen, axis,
              ", ".join(interpolated) or "none")
    out = joints.astype(np.float32)
    check_finite(out, f"{source}: retargeted joints")
    return out


__all__: Sequence[str] = (
    "CMU_NAME_MAP", "ESSENTIAL_T2M_JOINTS", "INTERPOLATED_T2M_JOINTS", "MIXAMO_NAME_MAP", "NAME_MAPS",
    "T2M_NAME_MAP", "detect_up_axis", "map_joints_to_t2m", "retarget_to_t2m", "up_axis_rotation",
)
