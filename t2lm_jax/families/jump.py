"""jump: two-footed jumps in place or forward, low or high."""

from t2lm_jax.families import FamilySpec

SPEC = FamilySpec(
    name="jump",
    region="whole",
    attributes={"kind": ("in_place", "forward"), "count": "count", "height": ("low", "high")},
    summary="two-footed jumps in place or forward, low or high",
    example="a person jumps forward twice.",
    short="jump",
)
