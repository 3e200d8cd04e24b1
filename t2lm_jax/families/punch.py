"""punch: punching forward with one fist or alternating."""

from t2lm_jax.families import FamilySpec

SPEC = FamilySpec(
    name="punch",
    region="upper",
    attributes={"hand": ("left", "right", "alternate"), "count": "count"},
    summary="punching forward with one fist or alternating",
    example="a man punches twice with the left fist.",
    side_attribute="hand",
    short="punch",
)
