"""nod: nodding yes or shaking the head no."""

from t2lm_jax.families import FamilySpec

SPEC = FamilySpec(
    name="nod",
    region="upper",
    attributes={"kind": ("nod", "shake"), "count": "count"},
    summary="nodding yes or shaking the head no",
    example="a person nods twice.",
    short="nod",
)
