"""look_around: turning the head to look to one side, or around to both sides."""

from t2lm_jax.families import FamilySpec

SPEC = FamilySpec(
    name="look_around",
    region="upper",
    attributes={"direction": ("left", "right", "around"), "count": "count"},
    summary="turning the head to look to one side, or around to both sides",
    example="a person looks to the left.",
    side_attribute="direction",
    short="look",
)
