"""walk: walking forward or backward, slow to fast, straight, turning or in a circle."""

from t2lm_jax.families import SIDES, FamilySpec

SPEC = FamilySpec(
    name="walk",
    region="lower",
    attributes={"direction": ("forward", "backward"), "speed": ("slow", "normal", "fast"),
                "path": ("straight", "circle", "turn"), "turn_side": SIDES, "turn_deg": "angle"},
    summary="walking forward or backward, slow to fast, straight, turning or in a circle",
    example="a person walks forward quickly.",
    side_attribute="turn_side",
    weight=2,
    short="walk",
)
