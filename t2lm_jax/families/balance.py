"""balance: standing on one leg, the other foot held up, then put down again."""

from t2lm_jax.families import SIDES, FamilySpec

SPEC = FamilySpec(
    name="balance",
    region="lower",
    attributes={"foot": SIDES, "arms": ("out", "down")},
    summary="standing on one leg",
    example="a person balances on the left leg with the arms out to the sides.",
    side_attribute="foot",
    short="balance",
)
