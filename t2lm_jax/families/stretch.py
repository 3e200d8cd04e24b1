"""stretch: stretching: arms up, bending to a side, touching the toes."""

from t2lm_jax.families import SIDES, FamilySpec

SPEC = FamilySpec(
    name="stretch",
    region="whole",
    attributes={"kind": ("arms_up", "side_bend", "toe_touch"), "side": SIDES},
    summary="stretching: arms up, bending to a side, touching the toes",
    example="a woman stretches, bending to the left.",
    side_attribute="side",
    short="stretch",
)
