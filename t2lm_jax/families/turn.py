"""turn: turning in place by an angle."""

from t2lm_jax.families import SIDES, FamilySpec

SPEC = FamilySpec(
    name="turn",
    region="lower",
    attributes={"side": SIDES, "angle_deg": "angle"},
    summary="turning in place by an angle",
    example="the person turns around to the left.",
    side_attribute="side",
    short="turn",
)
