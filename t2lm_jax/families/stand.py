"""stand: standing still in place, relaxed or shifting the weight from one leg to the other."""

from t2lm_jax.families import FamilySpec

SPEC = FamilySpec(
    name="stand",
    region="lower",
    attributes={"posture": ("relaxed", "weight_shift")},
    summary="standing still in place",
    example="a person stands still for a few seconds.",
    short="stand",
)
