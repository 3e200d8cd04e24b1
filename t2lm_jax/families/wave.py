"""wave: waving a raised hand or both."""

from t2lm_jax.families import FamilySpec

SPEC = FamilySpec(
    name="wave",
    region="upper",
    attributes={"hand": ("left", "right", "both"), "count": "count"},
    summary="waving a raised hand or both",
    example="a person waves with the right hand.",
    side_attribute="hand",
    short="wave",
)
