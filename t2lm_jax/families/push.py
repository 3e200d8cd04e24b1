"""push: pushing something heavy away with both hands, or pulling it in."""

from t2lm_jax.families import FamilySpec

SPEC = FamilySpec(
    name="push",
    region="upper",
    attributes={"kind": ("push", "pull"), "count": "count"},
    summary="pushing something heavy with both hands or pulling it in",
    example="a man pushes something heavy with both hands twice.",
    short="push",
)
