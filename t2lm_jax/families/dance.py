"""dance: a simple dance, step touches from side to side or a spin with the arms out."""

from t2lm_jax.families import FamilySpec

SPEC = FamilySpec(
    name="dance",
    region="whole",
    attributes={"style": ("step_touch", "spin")},
    summary="a simple dance: step touches from side to side, or a spin with the arms out",
    example="a person does a little dance, stepping from side to side.",
    short="dance",
)
