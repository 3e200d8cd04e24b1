"""Compositions: an upper-region action (arms or head) performed during a lower-region one, in one track and
one caption ("walks forward while waving his right hand"; `t2lm_jax.families.compositions` lists the pairs).

The body really does both. The lower action's track is kept whole for the legs, the pelvis, the heading, the
foot contacts, the lift and the free velocity, so the feet, the path and the foot skating are exactly the
lower action's (`realize` integrates the root from the feet, and the feet hang off the pelvis and legs only).
The upper action's parts (`parts(params)` of its corpus module: "left_arm", "right_arm", "head") take the
upper track's angles where that part is active — where its angles move away from the pose it starts in, dilated
by RAMP_FRAMES and smoothed — and the lower track's elsewhere (an arm that waves from the second second on swings
with the walk before). The spine and the neck keep the lower action's posture plus SPINE_SHARE of the upper
action's own spine / neck movement, so that a throw still turns the trunk and a walk still counter-rotates it.
The upper action is played within the lower one's duration: placed at a random offset when it is shorter,
played up to MAX_SPEEDUP times faster when it is longer (its counts unchanged), redrawn otherwise.

Captions name both actions in the forms of the field: "walks forward while waving his right hand", "waving,
she walks in a circle", "a person squats and punches with the left fist at the same time", "while jogging
forward, someone claps twice", "walking sideways to the left while raising both arms" (a phrase). Each part's
words come from its own family's phrasings and gerunds, so sides stay right under mirroring.
"""

from __future__ import annotations

from typing import Optional

import numpy as np
from scipy.ndimage import gaussian_filter1d, maximum_filter1d

from t2lm_jax.corpus.body import (
    HEAD,
    L_COLLAR,
    L_ELBOW,
    L_SHOULDER,
    L_WRIST,
    NECK,
    R_COLLAR,
    R_ELBOW,
    R_SHOULDER,
    R_WRIST,
    SPINE1,
    SPINE2,
    SPINE3,
    ActionSample,
    PoseTrack,
)
from t2lm_jax.corpus.phrasing import MAX_CAPTION_WORDS, CaptionError, pick, render, shuffled, tag, words_of
from t2lm_jax.data.humanml3d import Caption
from t2lm_jax.families.compositions import composition_name

PART_JOINTS = {
    "left_arm": (L_COLLAR, L_SHOULDER, L_ELBOW, L_WRIST),
    "right_arm": (R_COLLAR, R_SHOULDER, R_ELBOW, R_WRIST),
    "head": (NECK, HEAD),
}
SPINE_JOINTS = (SPINE1, SPINE2, SPINE3)
ACTIVITY_RAD = 0.12   # a part is active where one of its joints is this far (rad) from the upper clip's first pose
RAMP_FRAMES = 6       # ... dilated by this many frames each side and smoothed (sigma RAMP_FRAMES / 2)
SPINE_SHARE = 0.5     # of the upper action's own spine (and, for arm actions, neck) movement
MAX_SPEEDUP = 1.35    # a longer upper action is played up to this much faster to fit the lower one


def part_weight(track: PoseTrack, part: str) -> np.ndarray:
    """[T] in [0, 1]: 1 where `part` of `track` moves away from its first pose (see the module docstring)."""
    joints = list(PART_JOINTS[part])
    deviation = np.abs(track.angles[:, joints] - track.angles[:1, joints]).max(axis=(1, 2))
    active = (deviation >= ACTIVITY_RAD).astype(np.float64)
    if not active.any():
        return np.zeros(track.num_frames)
    dilated = maximum_filter1d(active, size=2 * RAMP_FRAMES + 1, mode="nearest")
    return np.clip(gaussian_filter1d(dilated, RAMP_FRAMES / 2, mode="nearest"), 0.0, 1.0)


def _resampled(angles: np.ndarray, num_frames: int) -> np.ndarray:
    """[num_frames, ...] linear resampling in time of [T, ...] angles (first and last frames kept)."""
    source = np.linspace(0.0, angles.shape[0] - 1, num_frames)
    low = np.floor(source).astype(int)
    high = np.minimum(low + 1, angles.shape[0] - 1)
    frac = (source - low).reshape((-1,) + (1,) * (angles.ndim - 1))
    return angles[low] * (1 - frac) + angles[high] * frac


def upper_timeline(upper: PoseTrack, num_frames: int, rng: np.random.Generator) -> Optional[np.ndarray]:
    """The upper track's angles [num_frames, 22, 3] on the lower track's timeline: the clip at a random offset,
    its first and last poses held around it; or sped up to fit; None when it is too long to fit."""
    length = upper.num_frames
    if length > num_frames:
        if length > MAX_SPEEDUP * num_frames:
            return None
        return _resampled(upper.angles, num_frames)
    offset = int(rng.integers(0, num_frames - length + 1))
    return np.concatenate([np.repeat(upper.angles[:1], offset, axis=0), upper.angles,
                           np.repeat(upper.angles[-1:], num_frames - length - offset, axis=0)])


def compose_tracks(lower: PoseTrack, upper_angles: np.ndarray, parts) -> PoseTrack:
    """The lower track with the upper action's `parts` (see the module docstring); `upper_angles` are the upper
    track's angles on the lower track's timeline (`upper_timeline`)."""
    if upper_angles.shape != lower.angles.shape:
        raise ValueError(f"upper angles {upper_angles.shape} do not match the lower track's {lower.angles.shape}")
    unknown = set(parts) - set(PART_JOINTS)
    if not parts or unknown:
        raise ValueError(f"parts must be a non-empty subset of {sorted(PART_JOINTS)}, got {sorted(parts)}")
    timeline = PoseTrack(upper_angles, lower.heading, lower.planted, lower.lift, lower.free_velocity)
    track = lower.copy()
    weights = {part: part_weight(timeline, part) for part in parts}
    overall = np.max(np.stack(list(weights.values())), axis=0)
    for part, weight in weights.items():
        joints = list(PART_JOINTS[part])
        w = weight[:, None, None]
        track.angles[:, joints] = lower.angles[:, joints] * (1 - w) + upper_angles[:, joints] * w
    own_movement = upper_angles - upper_angles[:1]
    shared = list(SPINE_JOINTS) + ([] if "head" in parts else [NECK])
    track.angles[:, shared] += SPINE_SHARE * own_movement[:, shared] * overall[:, None, None]
    return track


def compose(lower: ActionSample, upper: ActionSample, parts, rng: np.random.Generator) -> Optional[ActionSample]:
    """One composed sample (family "lower+upper", params {lower family: its params, upper family: its params}),
    or None when the upper action does not fit the lower one's duration."""
    angles = upper_timeline(upper.track, lower.track.num_frames, rng)
    if angles is None:
        return None
    track = compose_tracks(lower.track, angles, parts)
    params = {lower.family: dict(lower.params), upper.family: dict(upper.params)}
    return ActionSample(composition_name(lower.family, upper.family), params, track)


# ----------------------------------------------------------------------------------------------------------
# Captions

# {L}: the lower action's predicate, {U}: the upper action's predicate (finite verbs, third person singular),
# {Lg} / {Ug}: their participle phrases; {subj} where the subject goes.
SENTENCE_FORMS = (
    "{L} while {Ug}",
    "{L}, {Ug}",
    "{Ug}, {{subj}} {L}",
    "{L} and {U} at the same time",
    "{U} while {Lg}",
    "while {Lg}, {{subj}} {U}",
    "{L} and, at the same time, {U}",
    "{L} and {U} simultaneously",
)
PHRASE_FORMS = ("{Lg} while {Ug}", "{Ug} while {Lg}", "{Lg} and {Ug} at the same time")
# The form of caption k: noun subjects most often, as in HumanML3D, then an imperative, a pronoun and a phrase.
CAPTION_FORMS = ("subject", "subject", "imperative", "pronoun", "subject", "phrase")


# The lower action's words must not speak of the arms (the upper action has them: a squat's "with the arms
# down" would contradict the wave), and neither part may bring its own "while" clause into the sentence.
ARM_WORDS = frozenset({"arm", "arms", "hand", "hands", "fist", "fists"})


def _predicates(module, params: dict, rng: np.random.Generator, lower: bool) -> list[str]:
    """The family's sentence templates without their own subject slot or "while" clause (they are joined into
    one sentence); for the lower part, also without arm words (when that leaves any)."""
    candidates = [t for t in module.phrasings(dict(params), rng).sentences
                  if "{subj}" not in t and "while" not in words_of(t)]
    if lower:
        candidates = [t for t in candidates if not ARM_WORDS & set(words_of(t))] or candidates
    return candidates


def _gerunds(module, params: dict, rng: np.random.Generator, lower: bool) -> list[str]:
    candidates = [g for g in module.gerunds(dict(params), rng) if "while" not in words_of(g)]
    if lower:
        candidates = [g for g in candidates if not ARM_WORDS & set(words_of(g))] or candidates
    return candidates


def composition_captions(lower: ActionSample, upper: ActionSample, lower_module, upper_module,
                         rng: np.random.Generator, count: int = 6) -> list[Caption]:
    """`count` distinct captions naming both actions, each at most MAX_CAPTION_WORDS words; CaptionError when
    the families' phrasings cannot give that many. When the upper action moves an arm, the lower family's
    `ARM_PARAMS` (params that describe the arms, e.g. a squat's "arms") are dropped, so its phrasings leave
    the arms to the upper action."""
    if {"left_arm", "right_arm"} & set(upper_module.parts(dict(upper.params))):
        dropped = set(getattr(lower_module, "ARM_PARAMS", ()))
        lower = ActionSample(lower.family, {k: v for k, v in lower.params.items() if k not in dropped}, lower.track)
    captions, seen = [], set()
    for attempt in range(40 * count):
        form = CAPTION_FORMS[len(captions) % len(CAPTION_FORMS)]
        parts = {"L": pick(rng, _predicates(lower_module, lower.params, rng, lower=True)),
                 "U": pick(rng, _predicates(upper_module, upper.params, rng, lower=False)),
                 "Lg": pick(rng, _gerunds(lower_module, lower.params, rng, lower=True)),
                 "Ug": pick(rng, _gerunds(upper_module, upper.params, rng, lower=False))}
        templates = PHRASE_FORMS if form == "phrase" else SENTENCE_FORMS
        template = shuffled(rng, templates)[0]
        text = render(template.format(**parts), form, rng)
        caption = tag(text)
        if len(caption.tokens) > MAX_CAPTION_WORDS or caption.caption in seen:
            continue
        seen.add(caption.caption)
        captions.append(caption)
        if len(captions) == count:
            return captions
    raise CaptionError(f"fewer than {count} distinct captions of at most {MAX_CAPTION_WORDS} words for "
                       f"{lower.family} + {upper.family}")


__all__ = ["ACTIVITY_RAD", "MAX_SPEEDUP", "PART_JOINTS", "SPINE_SHARE", "compose", "compose_tracks",
           "composition_captions", "part_weight", "upper_timeline"]
