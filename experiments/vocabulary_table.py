"""Prints the vocabulary of the starter corpus as markdown: every motion family (region, judged attributes, one
example sentence) from its spec (t2lm_jax/families/<name>.py), and the composition pairs
(t2lm_jax/families/compositions.py) with the held-out ones marked.

    python3 experiments/vocabulary_table.py > /tmp/vocabulary.md
"""

from __future__ import annotations

import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from t2lm_jax.families import specs  # noqa: E402
from t2lm_jax.families.compositions import EXCLUDED_PAIRS, HELD_OUT_PAIRS, LOWER, UPPER, pairs  # noqa: E402


def _kind(kind) -> str:
    if kind == "count":
        return "count"
    if kind == "angle":
        return "degrees"
    return " / ".join(kind)


def families_markdown() -> str:
    lines = ["| family | body | attributes | example |", "|---|---|---|---|"]
    for name, spec in specs().items():
        attributes = "; ".join(f"{attribute}: {_kind(kind)}" for attribute, kind in spec.attributes.items()) or "–"
        lines.append(f"| {name} | {spec.region} | {attributes} | \"{spec.example}\" |")
    return "\n".join(lines)


def pairs_markdown() -> str:
    composed = set(pairs())
    held_out = set(HELD_OUT_PAIRS)
    uppers = [u for u in UPPER if u in specs()]
    lines = ["| lower \\ upper | " + " | ".join(uppers) + " |", "|---|" + "---|" * len(uppers)]
    for lower in LOWER:
        if lower not in specs():
            continue
        cells = []
        for upper in uppers:
            pair = (lower, upper)
            cells.append("held out" if pair in held_out else "✓" if pair in composed
                         else "–" if pair in EXCLUDED_PAIRS else "")
        lines.append(f"| {lower} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main() -> None:
    print(f"{len(specs())} families:\n")
    print(families_markdown())
    print(f"\n{len(pairs())} composition pairs (✓ trained, held out: in the corpus's heldout_pairs split only, "
          "–: not physically sensible):\n")
    print(pairs_markdown())


if __name__ == "__main__":
    main()
