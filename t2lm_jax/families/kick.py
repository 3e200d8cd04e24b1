"""kick: kicking forward or to the side, low or high."""

from t2lm_jax.families import SIDES, FamilySpec

SPEC = FamilySpec(
    name="kick",
    region="whole",
    attributes={"leg": SIDES, "count": "count", "height": ("low", "high"), "direction": ("forward", "side")},
    summary="kicking forward or to the side, low or high",
    example="a person kicks high with the right leg.",
    side_attribute="leg",
    short="kick",
)
