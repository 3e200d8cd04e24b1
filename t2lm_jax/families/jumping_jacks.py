"""jumping_jacks: jumping jacks (star jumps), feet apart with the arms overhead and back together."""

from t2lm_jax.families import FamilySpec

SPEC = FamilySpec(
    name="jumping_jacks",
    region="whole",
    attributes={"count": "count"},
    summary="jumping jacks: feet apart and arms overhead, then back together",
    example="a person does five jumping jacks.",
    short="jacks",
)
