"""run: jogging, running or sprinting, straight or turning."""

from t2lm_jax.families import SIDES, FamilySpec

SPEC = FamilySpec(
    name="run",
    region="lower",
    attributes={"speed": ("jog", "run", "sprint"), "path": ("straight", "turn"), "turn_side": SIDES,
                "turn_deg": "angle"},
    summary="jogging, running or sprinting, straight or turning",
    example="a man jogs forward and turns right.",
    side_attribute="turn_side",
    short="run",
)
