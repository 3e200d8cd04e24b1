"""clap: clapping in front of the chest or overhead."""

from t2lm_jax.families import FamilySpec

SPEC = FamilySpec(
    name="clap",
    region="upper",
    attributes={"count": "count", "position": ("front", "overhead")},
    summary="clapping in front of the chest or overhead",
    example="a person claps four times.",
    short="clap",
)
