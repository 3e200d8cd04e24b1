"""walk_sideways: walking sideways without pausing."""

from t2lm_jax.families import SIDES, FamilySpec

SPEC = FamilySpec(
    name="walk_sideways",
    region="lower",
    attributes={"side": SIDES, "speed": ("slow", "normal", "fast")},
    summary="walking sideways without pausing",
    example="someone walks sideways to the left.",
    side_attribute="side",
    short="w_side",
)
