"""Adding a family leaves every other family's motions and splits as they were.

Builds the starter corpus twice with the same seed — once without FAMILY (and without the compositions it takes
part in), once with every family — and compares the MD5 of every motion file (new_joint_vecs/, new_joints/,
texts/) of the first corpus with the same file of the second, and the train / val / test / heldout_pairs split
of every ID. Writes experiments/results/family_isolation.md.

    python3 experiments/family_isolation.py [--family=nod] [--per_family=40] [--per_pair=4]
"""

from __future__ import annotations

import argparse
import hashlib
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from t2lm_jax.corpus.build import HELD_OUT_SPLIT, build_starter_corpus  # noqa: E402
from t2lm_jax.data import humanml3d as hml  # noqa: E402
from t2lm_jax.families import family_names  # noqa: E402
from t2lm_jax.files import write_text_atomic  # noqa: E402

MOTION_FOLDERS = ("new_joint_vecs", "new_joints", "texts")
SPLITS = ("train", "val", "test", HELD_OUT_SPLIT)


def _md5(path: Path) -> str:
    return hashlib.md5(path.read_bytes()).hexdigest()


def _splits(root: Path) -> dict[str, str]:
    out = {}
    for split in SPLITS:
        if (root / f"{split}.txt").exists():
            out.update({motion_id: split for motion_id in hml.read_split(root, split)})
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--family", default="nod", help="the family that is added")
    parser.add_argument("--per_family", type=int, default=40)
    parser.add_argument("--per_pair", type=int, default=4)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", default=str(REPO / "experiments" / "results" / "family_isolation.md"))
    args = parser.parse_args()
    others = [name for name in family_names() if name != args.family]
    with tempfile.TemporaryDirectory() as tmp:
        before, after = Path(tmp) / "before", Path(tmp) / "after"
        started = time.perf_counter()
        build_starter_corpus(before, seed=args.seed, per_family=args.per_family, per_pair=args.per_pair,
                             transitions=0, deepmimic=False, progress=False, families=others)
        build_starter_corpus(after, seed=args.seed, per_family=args.per_family, per_pair=args.per_pair,
                             transitions=0, deepmimic=False, progress=False)
        seconds = time.perf_counter() - started
        compared = identical = 0
        different = []
        for folder in MOTION_FOLDERS:
            for path in sorted((before / folder).iterdir()):
                compared += 1
                twin = after / folder / path.name
                if twin.exists() and _md5(twin) == _md5(path):
                    identical += 1
                else:
                    different.append(f"{folder}/{path.name}")
        splits_before, splits_after = _splits(before), _splits(after)
        same_split = sum(splits_after.get(motion_id) == split for motion_id, split in splits_before.items())
        added = sorted(set(splits_after) - set(splits_before))
    lines = [
        "# Adding a family leaves the other families' files as they were", "",
        f"Command: `python3 experiments/family_isolation.py --family={args.family} --per_family={args.per_family} "
        f"--per_pair={args.per_pair} --seed={args.seed}` (both corpora built in {seconds:.1f} s).", "",
        f"- corpus without `{args.family}` ({len(others)} families and their composition pairs) against the corpus "
        f"with every family ({len(family_names())}), same seed;",
        f"- motion files compared (new_joint_vecs, new_joints, texts of the first corpus): {compared}; MD5 "
        f"identical in the second: {identical}; different or missing: {len(different)}"
        + (f" ({', '.join(different[:10])})" if different else ""),
        f"- IDs in train / val / test / {HELD_OUT_SPLIT}: {len(splits_before)}; in the same split after: "
        f"{same_split}; IDs the added family brought: {len(added)} "
        f"({sum(a.startswith('sp_') for a in added)} single-family, {sum(a.startswith('cp_') for a in added)} composed)",
        "",
    ]
    text = "\n".join(lines)
    write_text_atomic(Path(args.out), text)
    print(text)
    if different or same_split != len(splits_before):
        sys.exit(1)


if __name__ == "__main__":
    main()
