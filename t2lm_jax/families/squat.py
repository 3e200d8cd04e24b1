"""squat: squats, shallow or deep."""

from t2lm_jax.families import FamilySpec

SPEC = FamilySpec(
    name="squat",
    region="lower",
    attributes={"count": "count", "depth": ("shallow", "deep")},
    summary="squats, shallow or deep",
    example="a person does two deep squats.",
    short="squat",
)
