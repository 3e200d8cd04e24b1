"""Compositions: one sentence, two body parts at once — an upper-region action (arms or head) performed during a
lower-region one (legs, pelvis, path): "walks forward while waving the right hand".

`LOWER` and `UPPER` are the families that take part (each must have region "lower" / "upper" in its spec);
every pair of them is composed except `EXCLUDED_PAIRS` (not physically sensible: pushing a heavy load while
running). `HELD_OUT_PAIRS` are composed too, but never written to the training splits: they measure whether a
model composes pairs it never saw. A family named here that has no spec yet is left out of `pairs()`.
"""

from __future__ import annotations

from t2lm_jax.families import specs

LOWER = ("walk", "run", "walk_sideways", "side_step", "turn", "squat", "sit", "stand")
UPPER = ("wave", "clap", "raise_arms", "punch", "throw", "push", "look_around", "nod")
EXCLUDED_PAIRS = frozenset({
    ("run", "push"), ("walk_sideways", "push"), ("side_step", "push"), ("turn", "push"), ("sit", "push"),
    ("turn", "throw"),
})
HELD_OUT_PAIRS = (
    ("run", "clap"), ("walk_sideways", "punch"), ("squat", "wave"), ("sit", "raise_arms"), ("turn", "wave"),
    ("side_step", "raise_arms"), ("walk", "throw"),
)
# The name of a composition: "<lower>+<upper>" (as in motion IDs, metadata and prompt files).
SEPARATOR = "+"


def composition_name(lower: str, upper: str) -> str:
    return f"{lower}{SEPARATOR}{upper}"


def split_name(name: str) -> tuple[str, str]:
    """("walk", "wave") of "walk+wave"; ValueError for a name that is not a composition."""
    lower, sep, upper = str(name).partition(SEPARATOR)
    if not sep or not lower or not upper:
        raise ValueError(f"{name!r} is not a composition name (lower{SEPARATOR}upper)")
    return lower, upper


def is_composition(name: str) -> bool:
    return SEPARATOR in str(name)


def pairs(include_held_out: bool = True) -> tuple[tuple[str, str], ...]:
    """Every composed (lower, upper) pair whose families have specs, in a fixed order (LOWER x UPPER)."""
    table = specs()
    for name in LOWER + UPPER:
        if name in table:
            want = "lower" if name in LOWER else "upper"
            if table[name].region != want:
                raise ValueError(f"composition family {name!r} has region {table[name].region!r}, not {want!r}")
    held_out = set(HELD_OUT_PAIRS)
    return tuple((lower, upper) for lower in LOWER for upper in UPPER
                 if lower in table and upper in table and (lower, upper) not in EXCLUDED_PAIRS
                 and (include_held_out or (lower, upper) not in held_out))


def is_held_out(lower: str, upper: str) -> bool:
    return (lower, upper) in set(HELD_OUT_PAIRS)


__all__ = ["EXCLUDED_PAIRS", "HELD_OUT_PAIRS", "LOWER", "SEPARATOR", "UPPER", "composition_name", "is_composition",
           "is_held_out", "pairs", "split_name"]
