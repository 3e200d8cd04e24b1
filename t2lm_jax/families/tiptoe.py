"""tiptoe: walking forward on tiptoe, or rising onto the toes in place."""

from t2lm_jax.families import FamilySpec

SPEC = FamilySpec(
    name="tiptoe",
    region="lower",
    attributes={"kind": ("walk", "rise"), "count": "count"},
    summary="walking on tiptoe or rising onto the toes",
    example="someone sneaks forward on tiptoe.",
    short="tiptoe",
)
