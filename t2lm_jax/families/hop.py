"""hop: hopping on one foot."""

from t2lm_jax.families import SIDES, FamilySpec

SPEC = FamilySpec(
    name="hop",
    region="whole",
    attributes={"foot": SIDES, "count": "count", "direction": ("in_place", "forward")},
    summary="hopping on one foot",
    example="someone hops on the left foot three times.",
    side_attribute="foot",
    short="hop",
)
