"""The older family detectors (punch, raise_arms, stretch, clap, bow) against the movements of the newer families
that look like theirs for a moment: an overarm throw's straight arm ahead of the shoulder just after the release
(punch; the throw is wound up from behind the shoulder, a punch comes from a guard), a push's or a pull's arms
held out at chest height (raise_arms; the elbow opens or closes on the way, a raised arm stays straight), a
sports swing's trunk tipped forward and turned against the hips (stretch's side bend, bow), its hands joined on
the grip (clap) and its arms passing through straight (punch, raise_arms). Seeded motions made directly by the
corpus generators (raw joints, beyond any default-size corpus), 8 of each family; the detectors must not fire
on them and must still find their own families' motions with the params' attributes."""

from functools import lru_cache

import pytest

from t2lm_jax.corpus.build import generate_procedural
from t2lm_jax.eval import families as F
from t2lm_jax.eval.detectors import detector
from t2lm_jax.eval.kinematics import Kinematics

SEED = 11
PER_FAMILY = 8
OFFSET = 9000                    # motions k >= OFFSET: beyond any default-size corpus (k < weight x 150)
LOOKALIKES = ("throw", "push", "swing")
# detector -> the look-alike families it must never fire on (single-family detector and, for the upper-region
# families, the action alone of compositions)
NEVER = {"punch": LOOKALIKES, "raise_arms": LOOKALIKES, "stretch": LOOKALIKES, "bow": ("swing",),
         "clap": ("swing",)}


@lru_cache(maxsize=None)
def kinematics(family: str, k: int) -> tuple[Kinematics, dict]:
    motion = generate_procedural(SEED, family, OFFSET + k)
    return Kinematics.of(motion.joints), dict(motion.params)


def fired(name: str, family: str) -> list[str]:
    """The motions of `family` (of PER_FAMILY) on which detector `name` fires, with what it saw."""
    module = detector(name)
    out = []
    for k in range(PER_FAMILY):
        kin, params = kinematics(family, k)
        for fn in (module.detect, getattr(module, "detect_action", None)):
            detection = fn(kin) if fn is not None else None
            if detection is not None and detection.present:
                out.append(f"{family} #{k} {params}: {fn.__name__}: {detection.summary}")
    return out


@pytest.mark.parametrize("name", sorted(NEVER))
def test_detectors_do_not_fire_on_lookalike_families(name):
    problems = [line for family in NEVER[name] for line in fired(name, family)]
    assert not problems, "\n".join(problems)


@pytest.mark.parametrize("family", ["punch", "raise_arms", "stretch", "clap", "bow"])
def test_detectors_still_find_their_own_family(family):
    module = detector(family)
    problems = []
    for k in range(PER_FAMILY):
        kin, params = kinematics(family, k)
        expected = F.expected_from_params(family, params)
        for fn in (module.detect, getattr(module, "detect_action", None)):
            if fn is None:
                continue
            detection = fn(kin)
            if not detection.present:
                problems.append(f"#{k} {params}: {fn.__name__}: {detection.summary}")
                continue
            wrong = [p for p in (F._compare(family, a, want, detection) for a, want in expected.items()) if p]
            if wrong:
                problems.append(f"#{k} {params}: {fn.__name__}: {'; '.join(wrong)}")
    assert not problems, "\n".join(problems)


def test_absent_summaries_say_why():
    """A throw's strikes are named as wound up from behind the shoulder, a push's held arms as bent on the way."""
    throws = [kinematics("throw", k)[0] for k in range(PER_FAMILY) if kinematics("throw", k)[1]["style"] == "overarm"]
    assert throws
    assert any("wound up from behind the shoulder" in detector("punch").detect(kin).summary for kin in throws)
    pushes = [kinematics("push", k)[0] for k in range(PER_FAMILY)]
    assert any("bent on the way up or down" in detector("raise_arms").detect(kin).summary for kin in pushes)


# Swing motions (corpus seed 20240611, motion k) on which the detectors fired before the conditions of
# their modules' docstrings were added: tennis ready stances read as slight bows, golf grips as claps, golf
# addresses as side bends, baseball swings as punches and raised arms.
FIRED_BEFORE = {"bow": (17, 35, 39, 45), "clap": (1, 20, 50, 56), "stretch": (3, 12, 24), "punch": (4, 38),
                "raise_arms": (4, 23, 55)}


@lru_cache(maxsize=None)
def swing(k: int) -> Kinematics:
    return Kinematics.of(generate_procedural(20240611, "swing", k).joints)


@pytest.mark.parametrize("name", sorted(FIRED_BEFORE))
def test_swings_the_detectors_fired_on_before(name):
    module = detector(name)
    functions = [fn for fn in (module.detect, getattr(module, "detect_action", None)) if fn is not None]
    problems = [f"swing #{k}: {fn.__name__}: {fn(swing(k)).summary}" for k in FIRED_BEFORE[name] for fn in functions
                if fn(swing(k)).present]
    assert not problems, "\n".join(problems)
