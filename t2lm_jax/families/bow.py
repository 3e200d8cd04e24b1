"""bow: bowing from the waist."""

from t2lm_jax.families import FamilySpec

SPEC = FamilySpec(
    name="bow",
    region="whole",
    attributes={"depth": ("slight", "deep"), "count": "count"},
    summary="bowing from the waist",
    example="someone bows deeply.",
    short="bow",
)
