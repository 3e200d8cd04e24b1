"""skip: skipping forward, a step-hop on each foot in turn, slow or fast."""

from t2lm_jax.families import FamilySpec

SPEC = FamilySpec(
    name="skip",
    region="lower",
    attributes={"speed": ("slow", "fast")},
    summary="skipping forward, a step-hop on each foot in turn",
    example="a person skips forward happily.",
    short="skip",
)
