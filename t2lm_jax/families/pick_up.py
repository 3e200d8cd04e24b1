"""pick_up: bending down and picking something up from the floor with one hand or both."""

from t2lm_jax.families import FamilySpec

SPEC = FamilySpec(
    name="pick_up",
    region="whole",
    attributes={"hand": ("left", "right", "both")},
    summary="picking something up from the floor with one hand or both",
    example="someone bends down and picks up a ball with the right hand.",
    side_attribute="hand",
    short="pick_up",
)
