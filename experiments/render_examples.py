"""Stick-figure pictures of motions of a HumanML3D-layout folder.

    python3 experiments/render_examples.py [--data data/starter] [--ids ID,ID,...] [--split all]
        [--out experiments/results/] [--frames 8] [--gif first|all|none]

For each ID: OUT/example_ID.png, a strip of evenly spaced frames of new_joints/ID.npy titled with the
captions of texts/ID.txt; OUT/example_ID.gif too for the first ID (`--gif first`, the default), all
of them (`all`) or none. Without `--ids`: the first motion (in split order) of each of the first
three action families met, a motion's family being the first verb of its first caption's POS tags
(e.g. "walk" for "a person walk/VERB ..."), or, without tags, its ID with trailing digits and
separators removed. Split "all" without an all.txt means every file in new_joints/.
"""

from __future__ import annotations

import argparse
import re
import sys
from pathlib import Path
from typing import Optional, Sequence

from t2lm_jax.data import humanml3d as hml
from t2lm_jax.errors import T2LMError
from t2lm_jax.render import render_gif, render_strip

DEFAULT_OUT = Path("experiments/results")


def family_of(motion_id: str, captions: Sequence[hml.Caption]) -> str:
    """First verb lemma of the first caption's tokens, else the ID without trailing digits."""
    if captions:
        for word, pos in (hml.split_token(t) for t in captions[0].tokens):
            if pos == "VERB":
                return word.lower()
    stem = re.sub(r"[\d_\-.]+$", "", motion_id)
    return (stem or motion_id).lower()


def _captions(root: Path, motion_id: str) -> list[hml.Caption]:
    path = hml.text_path(root, motion_id)
    return hml.read_texts(path) if path.is_file() else []


def default_ids(root: Path, split: str, count: int = 3) -> list[str]:
    """The first motion of each of the first `count` families in split order."""
    chosen, families = [], set()
    for motion_id in hml.split_or_all_ids(root, split):
        family = family_of(motion_id, _captions(root, motion_id))
        if family not in families:
            families.add(family)
            chosen.append(motion_id)
            if len(chosen) == count:
                break
    return chosen


def caption_title(motion_id: str, captions: Sequence[hml.Caption], max_captions: int = 3) -> str:
    lines = []
    for caption in captions[:max_captions]:
        span = "" if caption.is_whole_clip else f" [{caption.start_s:g}–{caption.end_s:g} s]"
        lines.append(caption.caption + span)
    if len(captions) > max_captions:
        lines.append(f"(+{len(captions) - max_captions} more captions)")
    return f"{motion_id}: " + ("\n".join(lines) if lines else "(no captions)")


def main(argv: Optional[Sequence[str]] = None) -> list[Path]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", type=Path, default=Path("data/starter"), help="HumanML3D-layout folder")
    parser.add_argument("--ids", default="", help="comma-separated motion IDs (default: one per family, 3)")
    parser.add_argument("--split", default="all", help="split the default IDs come from")
    parser.add_argument("--out", type=Path, default=DEFAULT_OUT, help="output folder")
    parser.add_argument("--frames", type=int, default=8, help="panels per strip")
    parser.add_argument("--gif", choices=("first", "all", "none"), default="first", help="which IDs get a GIF")
    args = parser.parse_args(argv)
    root = args.data
    if not root.is_dir():
        raise T2LMError(f"{root}: no such dataset folder (--data)")
    ids = [i.strip() for i in args.ids.split(",") if i.strip()] or default_ids(root, args.split)
    if not ids:
        raise T2LMError(f"{root}: no motions to render")
    written = []
    for index, motion_id in enumerate(ids):
        if not hml.joints_path(root, motion_id).is_file():
            raise T2LMError(f"{hml.joints_path(root, motion_id)}: no joints for motion {motion_id!r} (--ids)")
        joints = hml.read_joints(root, motion_id)
        title = caption_title(motion_id, _captions(root, motion_id))
        written.append(render_strip(joints, args.out / f"example_{motion_id}.png", frames=args.frames, title=title))
        if args.gif == "all" or (args.gif == "first" and index == 0):
            written.append(render_gif(joints, args.out / f"example_{motion_id}.gif", title=title))
    for path in written:
        print(path)
    return written


if __name__ == "__main__":
    try:
        main()
    except T2LMError as error:
        print(f"error: {error}", file=sys.stderr)
        sys.exit(2)
