"""side_step: discrete steps to one side, pausing after each."""

from t2lm_jax.families import SIDES, FamilySpec

SPEC = FamilySpec(
    name="side_step",
    region="lower",
    attributes={"side": SIDES, "steps": "count"},
    summary="discrete steps to one side, pausing after each",
    example="a woman takes two steps to the right.",
    side_attribute="side",
    short="s_step",
)
