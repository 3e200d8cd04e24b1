"""march: marching in place, or high knees (running in place)."""

from t2lm_jax.families import FamilySpec

SPEC = FamilySpec(
    name="march",
    region="lower",
    attributes={"style": ("march", "high_knees")},
    summary="marching in place or doing high knees",
    example="a person marches in place, lifting the knees high.",
    short="march",
)
