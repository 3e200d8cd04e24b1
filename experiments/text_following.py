"""Text following by action family: does each generated sentence's motion do what the sentence says?

    python3 experiments/text_following.py [--model=DIR] [--prompts=experiments/text_following/heldout.json]
        [--seeds=0,1] [--out=experiments/results/text_following.md] [--corpus=data/starter] [--method=concat]

Every stream of the prompt file is generated once per seed as one continuous motion
(`t2lm_jax.generate.Generator.generate`, default model: the bundled demo model) and each sentence's segment is
judged by the family detectors (`t2lm_jax.eval.text_following`; tolerances in the docstring of
`t2lm_jax.eval.families`). Before anything is generated the prompts are checked against the captions of
`--corpus`/texts/: a prompt identical to a corpus caption (case and punctuation ignored) is an error, since the
set is meant to be held out. Writes the markdown report to --out and the full per-sentence
results (measurements included) to the .json beside it, and prints the report.
"""

from __future__ import annotations

import argparse
import shlex
import sys
import time
from pathlib import Path
from typing import Optional, Sequence

from t2lm_jax.errors import T2LMError
from t2lm_jax.eval.text_following import (corpus_caption_clashes, load_prompt_streams, text_following,
                                           text_following_markdown, to_json_text)
from t2lm_jax.files import write_text_atomic

DEFAULT_PROMPTS = Path("experiments/text_following/heldout.json")
DEFAULT_OUT = Path("experiments/results/text_following.md")


def parse_seeds(text: str) -> list[int]:
    try:
        seeds = [int(part) for part in text.split(",") if part.strip()]
    except ValueError:
        raise T2LMError(f"--seeds must be comma-separated integers, got {text!r}") from None
    if not seeds:
        raise T2LMError("--seeds: give at least one seed")
    return seeds


def main(argv: Optional[Sequence[str]] = None) -> str:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--model", default=None, help="model folder (default: the bundled demo model)")
    parser.add_argument("--prompts", type=Path, default=DEFAULT_PROMPTS, help="prompt streams (JSON)")
    parser.add_argument("--seeds", default="0,1", help="comma-separated sampling seeds")
    parser.add_argument("--out", type=Path, default=DEFAULT_OUT, help="markdown report (a .json is written beside)")
    parser.add_argument("--corpus", type=Path, default=Path("data/starter"),
                        help="corpus folder whose texts/ the prompts must not repeat")
    parser.add_argument("--no-corpus-check", dest="corpus_check", action="store_false",
                        help="skip the check against --corpus")
    parser.add_argument("--method", default="concat", help="long-term decoding (concat, independent, blend)")
    args = parser.parse_args(argv)
    seeds = parse_seeds(args.seeds)
    if args.out.suffix != ".md":
        raise T2LMError(f"--out must be a .md file, got {args.out}")
    streams = load_prompt_streams(args.prompts)
    if args.corpus_check:
        clashes = corpus_caption_clashes(streams, args.corpus)
        if clashes:
            listed = "; ".join(f"{text!r} = a caption of {motion_id}" for text, motion_id in clashes[:5])
            raise T2LMError(f"{args.prompts}: {len(clashes)} prompt(s) identical to a caption of {args.corpus}: "
                            f"{listed}")

    from t2lm_jax.generate import Generator

    started = time.perf_counter()
    generator = Generator.load(args.model, method=args.method)
    results = text_following(generator, streams, seeds=seeds, progress=True)
    seconds = time.perf_counter() - started
    command = "python3 experiments/text_following.py " + " ".join(
        shlex.quote(a) for a in (argv if argv is not None else sys.argv[1:]))
    results.update(model=args.model or "bundled demo model (t2lm_jax/assets/demo_model)", prompts=str(args.prompts),
                   command=command.strip(), seconds=round(seconds, 1),
                   corpus_check=str(args.corpus) if args.corpus_check else None)
    header = (f"Command: `{command.strip()}`\n\nModel: {results['model']}; prompts: {args.prompts} "
              f"({sum(len(s.items) for s in streams)} sentences in {len(streams)} streams); "
              + (f"checked against the captions of {args.corpus}: no prompt repeats one; " if args.corpus_check else "")
              + f"{seconds:.0f} s.\n\n")
    report = text_following_markdown(results, title="Text following by family")
    title, _, rest = report.partition("\n\n")
    text = f"{title}\n\n{header}{rest}"
    write_text_atomic(args.out.with_suffix(".json"), to_json_text(results))
    write_text_atomic(args.out, text)
    print(text)
    return text


if __name__ == "__main__":
    try:
        main()
    except T2LMError as error:
        print(f"error: {error}", file=sys.stderr)
        sys.exit(2)
