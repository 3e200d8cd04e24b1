"""raise_arms: raising one or both arms up, forward or sideways."""

from t2lm_jax.families import FamilySpec

SPEC = FamilySpec(
    name="raise_arms",
    region="upper",
    attributes={"arms": ("left", "right", "both"), "direction": ("up", "forward", "sideways"),
                "count": "count"},
    summary="raising one or both arms up, forward or sideways",
    example="someone raises both arms above the head.",
    side_attribute="arms",
    short="raise",
)
