"""The family contract (t2lm_jax/corpus/FAMILIES.md) checked on every family of the corpus registry, on a few
seeded motions each (`family_samples.generated`): the generator is deterministic for a seed, its lengths and
params follow the spec, planted feet stay put (a foot planted the whole clip never moves) and nothing goes
under the floor, the clip starts and ends calm;
the captions tag, name a KEYWORDS lemma and mirror with the sides of the params, every template tags in every
form, the gerunds render and tag; the family's detector finds it with the params' attributes (also after the
HumanML3D feature round trip; upper-region families: their action detector too) and no detector fires on
another family's motions except the physical overlaps listed. What a family does beyond that (its counts,
heights, sides, speeds, its look-alike families) is in its own tests/test_family_<name>.py."""

import functools
import json

import numpy as np
import pytest
from family_samples import FEET, FPS, action_found, generated, round_trip

from t2lm_jax.corpus.actions import registry
from t2lm_jax.corpus.body import ActionSample, Body, realize
from t2lm_jax.corpus.captions import captions_for
from t2lm_jax.corpus.phrasing import render, tag
from t2lm_jax.eval import families as F
from t2lm_jax.eval.detectors import detector
from t2lm_jax.eval.kinematics import Kinematics
from t2lm_jax.families import spec

FAMILIES = list(registry())
SAMPLES = 6                     # seeded motions per family
ROUND_TRIPS = 3                 # ... of which this many also go through the HumanML3D features
MIN_FRAMES, MAX_FRAMES = 41, 196
PLANTED_SLIDE_M = 1e-3          # a foot planted on two frames moves at most this much between them (m)
PLANTED_HEIGHT_M = 0.01         # a planted foot's lowest point is at most this high (m)
STILL_FOOT_M = 1e-6             # a foot planted the whole clip never moves (m) ...
# ... but in these families (m, why):
FOOT_TURNS = {"kick": (1e-3, "the standing foot turns a little about its middle as the hip swings the kick: its "
                             "ankle and toe joints move up to 0.8 mm sideways, their middle stays pinned")}
CALM_SPEED = 0.3                # no joint moves faster than this over the first and last two frames (m/s)
MIRROR = {"left": "right", "right": "left"}
FORMS = ("subject", "pronoun", "imperative")
UPPER = [name for name in FAMILIES if spec(name).region == "upper"]
GERUNDS = [name for name in FAMILIES if hasattr(registry()[name], "gerunds")]
PARTS = {"left_arm", "right_arm", "head"}
# Params without the leading underscore that are no spec attributes, and why they are there: they predate the
# rule and the corpus's metadata.json records them under these names (a rename would change the corpus).
UNJUDGED_PARAMS = {
    "jump": {"distance_m": "how far the feet travel (m), 0.0 in place; a measurement, not a judged attribute"},
    "squat": {"arms": "where the arms go, stated by the captions (ARM_PARAMS: dropped when an upper action moves "
                      "the arms)"},
    "walk": {"steps": "the number of foot steps, stated by some captions ('takes nine slow steps forward')"},
    "walk_sideways": {"steps": "the number of foot steps, stated by some captions ('takes six sideways steps to "
                               "the left')"},
}
# Samples whose captions are not the mirror of the mirrored sample's, and why.
NOT_MIRRORED = {
    "punch": (lambda params: params["hand"] == "alternate",
              "alternating punches have no side to swap: 'alternating left and right' mirrors to 'alternating right "
              "and left', also true (the mirrored motion leads with the other fist) but not the same text"),
}
# (detector, family) -> why that detector may fire on that family's motions (its single-family detector or, for
# an upper-region detector, the action alone): the movements are the same.
OVERLAPS = {
    ("jump", "jumping_jacks"): "each jumping jack is two small two-footed jumps in place",
    ("raise_arms", "balance"): "balancing with the arms out holds both arms raised sideways (the action alone)",
    ("raise_arms", "dance"): "a spin is danced with both arms held out to the sides: raised sideways",
    ("raise_arms", "jump"): "a high jump swings both arms up overhead (the action alone)",
    ("raise_arms", "jumping_jacks"): "each jumping jack raises both arms overhead (the action alone)",
    ("raise_arms", "stretch"): "stretching the arms up is raising both arms up (t2lm_jax/eval/families.py)",
    ("squat", "kneel"): "going down to kneel bends both knees deep with the feet planted, as a squat does",
    ("squat", "pick_up"): "a squatting lift is a squat, the hands going to the floor",
    ("turn", "dance"): "a dance spin is a full turn on the spot",
    ("walk", "limp"): "a limp is a walk (tests/test_family_limp.py)",
    ("walk", "tiptoe"): "a walk on tiptoe is a walk: the walk detector reads travel and steps, not heels",
    ("look_around", "swing"): "a sports swing turns the trunk away under a head that stays on the ball, so the head "
                              "turns against the shoulders (the action alone)",
    ("tiptoe", "hop"): "a forward hop travels on the ball of one foot with no foot flat for half the clip (1 of 6; "
                       "the tiptoe family's own test tolerated one motion per family)",
}


@functools.lru_cache(maxsize=None)
def samples(family: str) -> tuple:
    """SAMPLES (sample, joints) of the family."""
    return tuple(generated(family, seed) for seed in range(SAMPLES))


@functools.lru_cache(maxsize=None)
def kinematics(family: str) -> tuple:
    return tuple(Kinematics.of(joints) for _, joints in samples(family))


def mirrored(params: dict) -> dict:
    """The params with every side swapped (the side attribute and any other value "left" / "right")."""
    return {key: MIRROR.get(value, value) if isinstance(value, str) else value for key, value in params.items()}


def lemmas(caption) -> set:
    return {token.split("/")[0] for token in caption.tokens}


# ----------------------------------------------------------------------------------------------------------
# the generator


@pytest.mark.parametrize("family", FAMILIES)
def test_the_generator_is_deterministic_for_a_seed(family):
    module = registry()[family]
    body = Body.sample(np.random.default_rng([31, 0]))
    first, joints = generated(family, 0)
    again = module.generate(np.random.default_rng([17, 0]), body)
    assert again.family == family and again.params == first.params
    for field in ("angles", "heading", "planted", "lift", "free_velocity"):
        np.testing.assert_array_equal(getattr(again.track, field), getattr(first.track, field))
    np.testing.assert_array_equal(realize(again.track, body), joints)
    other = module.generate(np.random.default_rng([17, 1]), body)
    assert other.params != first.params or other.track.num_frames != first.track.num_frames \
        or not np.array_equal(other.track.angles, first.track.angles)


@pytest.mark.parametrize("family", FAMILIES)
def test_lengths_and_params_follow_the_spec(family):
    attributes = spec(family).attributes
    side = spec(family).side_attribute
    assert side is None or {"left", "right"} <= set(attributes[side])
    for sample, joints in samples(family):
        params = sample.params
        assert sample.family == family
        assert MIN_FRAMES <= len(joints) <= MAX_FRAMES and np.isfinite(joints).all()
        assert sample.track.angles.shape == (len(joints), 22, 3) and sample.track.planted.shape == (len(joints), 2)
        assert set(attributes) <= set(params), params
        extra = UNJUDGED_PARAMS.get(family, {})
        assert all(key in attributes or key in extra or key.startswith("_") for key in params), params
        json.dumps(params)  # JSON values only (metadata.json)
        for name, kind in attributes.items():
            value = params[name]
            if value is None:  # does not apply (the turn side of a straight walk)
                continue
            if kind == "count":
                assert isinstance(value, int) and not isinstance(value, bool) and value >= 1, (name, params)
            elif kind == "angle":
                assert isinstance(value, (int, float)) and not isinstance(value, bool), (name, params)
            else:
                assert value in kind, (name, params)


@pytest.mark.parametrize("family", FAMILIES)
def test_planted_feet_stay_put_and_nothing_goes_under_the_floor(family):
    """The realiser pins a foot planted on two consecutive frames; the lowest foot point is on the floor."""
    for sample, joints in samples(family):
        assert joints[..., 1].min() >= -1e-6, sample.params
        for index, side in enumerate(("left", "right")):
            planted = sample.track.planted[:, index] > 0.5
            both = planted[1:] & planted[:-1]
            points = joints[:, list(FEET[side])]
            moved = np.linalg.norm(np.diff(points, axis=0), axis=-1).max(axis=1)
            assert moved[both].max(initial=0.0) < PLANTED_SLIDE_M, (side, sample.params)
            assert points[planted, :, 1].min(axis=1).max(initial=0.0) < PLANTED_HEIGHT_M, (side, sample.params)


@pytest.mark.parametrize("family", FAMILIES)
def test_a_foot_planted_the_whole_clip_never_moves(family):
    still, _ = FOOT_TURNS.get(family, (STILL_FOOT_M, ""))
    for sample, joints in samples(family):
        for index, side in enumerate(("left", "right")):
            if sample.track.planted[:, index].min() > 0.5:
                points = joints[:, list(FEET[side])]
                assert np.abs(points - points[:1]).max() < still, (side, sample.params)  # no sliding, no lifting


@pytest.mark.parametrize("family", FAMILIES)
def test_clips_start_and_end_calm(family):
    for sample, joints in samples(family):
        speed = np.linalg.norm(np.diff(joints, axis=0), axis=-1) * FPS
        assert speed[:2].max() < CALM_SPEED and speed[-2:].max() < CALM_SPEED, sample.params


# ----------------------------------------------------------------------------------------------------------
# captions


@pytest.mark.parametrize("family", FAMILIES)
def test_captions_tag_and_name_a_keyword(family):
    module = registry()[family]
    for seed, (sample, _) in enumerate(samples(family)):
        captions = captions_for(sample, np.random.default_rng(seed))
        assert len(captions) == 6 and len({c.caption for c in captions}) == 6, sample.params
        for caption in captions:
            assert len(caption.tokens) == len(caption.caption.split()), caption
            assert lemmas(caption) & module.KEYWORDS, caption.caption


@pytest.mark.parametrize("family", FAMILIES)
def test_every_template_tags_in_every_form(family):
    module = registry()[family]
    for seed, (sample, _) in enumerate(samples(family)):
        rng = np.random.default_rng(seed)
        templates = module.phrasings(dict(sample.params), rng)
        assert len(templates.sentences) >= 6 and templates.phrases, sample.params
        for template in templates.sentences:
            for form in FORMS:
                tag(render(template, form, rng))
        for template in templates.phrases:
            tag(render(template, "phrase", rng))


def _mirrorable(family: str, params: dict) -> bool:
    skip, _ = NOT_MIRRORED.get(family, (lambda params: False, ""))
    return not skip(params)


@pytest.mark.parametrize("family", FAMILIES)
def test_the_mirrored_sample_has_the_mirrored_captions(family):
    """Side words come in only through the side values, with the same draws for either side (a family without
    a side: its captions mirror to themselves)."""
    for seed, (sample, _) in enumerate(samples(family)):
        if not _mirrorable(family, sample.params):
            continue
        captions = captions_for(sample, np.random.default_rng(seed))
        twin = captions_for(ActionSample(family, mirrored(sample.params), None), np.random.default_rng(seed))
        assert twin == [caption.mirrored() for caption in captions], sample.params


@pytest.mark.parametrize("family", GERUNDS)
def test_gerunds_render_tag_name_a_keyword_and_mirror(family):
    module = registry()[family]
    for seed, (sample, _) in enumerate(samples(family)):
        gerunds = module.gerunds(dict(sample.params), np.random.default_rng(seed))
        assert gerunds and all(isinstance(gerund, str) and "{subj}" not in gerund for gerund in gerunds), gerunds
        for gerund in gerunds:
            assert lemmas(tag(render(gerund, "phrase", np.random.default_rng(seed)))) & module.KEYWORDS, gerund
            tag(render(f"walks forward while {gerund}", "subject", np.random.default_rng(seed)))
        if _mirrorable(family, sample.params):
            twins = module.gerunds(mirrored(sample.params), np.random.default_rng(seed))
            assert len(twins) == len(gerunds), sample.params
            for gerund, twin in zip(gerunds, twins):
                for form in ("phrase", "subject"):
                    caption = tag(render(gerund, form, np.random.default_rng(seed)))
                    assert caption.mirrored() == tag(render(twin, form, np.random.default_rng(seed))), (gerund, twin)


# ----------------------------------------------------------------------------------------------------------
# detectors


@pytest.mark.parametrize("family", FAMILIES)
def test_the_detector_finds_the_family_with_the_params_attributes(family):
    for sample, joints in samples(family):
        verdict = F.judge(joints, family, F.expected_from_params(family, sample.params))
        assert verdict.passed, (sample.params, verdict.reason)


@pytest.mark.parametrize("family", FAMILIES)
def test_the_detector_finds_the_family_after_the_feature_round_trip(family):
    for sample, joints in samples(family)[:ROUND_TRIPS]:
        verdict = F.judge(round_trip(joints), family, F.expected_from_params(family, sample.params))
        assert verdict.passed, (sample.params, verdict.reason)


@pytest.mark.parametrize("family", UPPER)
def test_upper_families_name_their_parts_and_their_action_detector_finds_them(family):
    module = detector(family)
    for (sample, _), kin in zip(samples(family), kinematics(family)):
        parts = registry()[family].parts(dict(sample.params))
        assert parts and set(parts) <= PARTS, parts
        detection = module.detect_action(kin)
        assert action_found(family, detection, sample.params), (sample.params, detection.summary)


@pytest.mark.parametrize("name", FAMILIES)
def test_the_detector_fires_on_no_other_family(name):
    """Detector `name` on every other family's motions (its single-family detector and, for an upper-region
    family, the action alone): never, but for the OVERLAPS."""
    module = detector(name)
    functions = [module.detect] + ([module.detect_action] if name in UPPER else [])
    fired = []
    for family in FAMILIES:
        if family == name or (name, family) in OVERLAPS:
            continue
        for (sample, _), kin in zip(samples(family), kinematics(family)):
            for function in functions:
                detection = function(kin)
                if detection.present:
                    fired.append(f"{family} {sample.params}: {function.__name__}: {detection.summary}")
    assert not fired, "\n".join(fired)


def test_every_overlap_is_still_there():
    """An overlap that no longer happens is taken off the list."""
    for (name, family), why in OVERLAPS.items():
        module = detector(name)
        functions = [module.detect] + ([module.detect_action] if name in UPPER else [])
        assert any(function(kin).present for kin in kinematics(family) for function in functions), (name, family, why)
