"""sit: sitting down on a chair, standing up, or both."""

from t2lm_jax.families import FamilySpec

SPEC = FamilySpec(
    name="sit",
    region="lower",
    attributes={"kind": ("sit_down", "stand_up", "sit_down_and_stand_up")},
    summary="sitting down on a chair, standing up, or both",
    example="a man sits down on a chair.",
    short="sit",
)
