"""kneel: kneeling down on one knee or both and getting back up."""

from t2lm_jax.families import FamilySpec

SPEC = FamilySpec(
    name="kneel",
    region="whole",
    attributes={"knees": ("one", "both"), "leg": ("left", "right")},
    summary="kneeling down on one knee or both and standing back up",
    example="a man kneels down on his left knee and stands back up.",
    side_attribute="leg",
    short="kneel",
)
