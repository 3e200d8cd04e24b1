"""throw: throwing a ball overarm or underarm with one hand."""

from t2lm_jax.families import SIDES, FamilySpec

SPEC = FamilySpec(
    name="throw",
    region="upper",
    attributes={"hand": SIDES, "style": ("overarm", "underarm"), "count": "count"},
    summary="throwing a ball overarm or underarm with one hand",
    example="a person throws a ball overarm with the right hand.",
    side_attribute="hand",
    short="throw",
)
