"""swing: a right-handed golf swing, tennis forehand or baseball bat swing, feet planted."""

from t2lm_jax.families import FamilySpec

SPEC = FamilySpec(
    name="swing",
    region="whole",
    attributes={"sport": ("golf", "tennis", "baseball"), "count": "count"},
    summary="a golf swing, a tennis forehand or a baseball bat swing (right-handed)",
    example="a person swings a golf club.",
    short="swing",
)
