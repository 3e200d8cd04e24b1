"""limp: walking forward with a limp, favoring the hurt leg."""

from t2lm_jax.families import SIDES, FamilySpec

SPEC = FamilySpec(
    name="limp",
    region="lower",
    attributes={"leg": SIDES},
    summary="walking forward with a limp, favoring the hurt leg",
    example="a person limps forward, favoring the left leg.",
    side_attribute="leg",
    short="limp",
)
