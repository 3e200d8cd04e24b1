"""Writes the caption index (captions.safetensors) of a model folder exported before `t2lm export` wrote one,
from the corpus folder it was trained on.

    python3 experiments/caption_index.py --model=DIR --data=CORPUS [--split=train] [--no-mirror] [--offsets=2]
    python3 experiments/understanding.py --model=DIR --corpus=CORPUS ...      # then calibrate its threshold

The index holds what the text-to-code stage trained on: every caption of the split's entries and, with mirroring
(the default, as t2lm_jax/configs/t2m.py trains), each one's mirrored caption, embedded by the model's text
backbone, labelled by `caption_labels`. The (window, caption) items this implies — captions x 2 (mirrored) x
offsets — are compared with model.json's `train_items`: a different count means another corpus than the one
the model learned from, and the script stops unless --force. Model tensors and model.json are not touched.

The bundled demo model's index was written this way from its corpus, rebuilt at the commit that trained it
(a774033: `git worktree add OLD a774033 && PYTHONPATH=OLD python3 -m t2lm_jax.cli prepare --out=OLD16`).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from t2lm_jax.data.humanml3d import HumanML3DDataset
from t2lm_jax.errors import T2LMError
from t2lm_jax.models.bundle import load_model
from t2lm_jax.models.caption_index import INDEX_FILE, build_caption_index, caption_labels
from t2lm_jax.text.select import load_text_backbone


def main(argv=None) -> Path:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--model", type=Path, required=True, help="model folder")
    parser.add_argument("--data", type=Path, required=True, help="the corpus folder it was trained on")
    parser.add_argument("--split", default="train")
    parser.add_argument("--no-mirror", dest="mirror", action="store_false", help="the run did not mirror")
    parser.add_argument("--offsets", type=int, default=2, help="window start offsets the run encoded")
    parser.add_argument("--force", action="store_true", help="write it although the item count differs")
    args = parser.parse_args(argv)
    model = load_model(args.model)
    dataset = HumanML3DDataset(args.data, split=args.split, normalize=False)
    texts = []
    for entry in dataset.entries:
        for caption in entry.captions:
            texts.append(caption.caption)
            if args.mirror:
                texts.append(caption.mirrored().caption)
    captions = sum(len(entry.captions) for entry in dataset.entries)
    items = captions * (2 if args.mirror else 1) * args.offsets
    trained = model.info.get("train_items")
    print(f"{args.data} ({args.split}): {len(dataset.entries)} entries, {captions} captions, {items} items; "
          f"model.json's train_items: {trained}")
    if trained is not None and int(trained) != items and not args.force:
        raise T2LMError(f"{args.data}: {items} training items, the model was trained on {trained} (another "
                        f"corpus?); --force writes the index anyway")
    texts = list(dict.fromkeys(texts))
    backbone = load_text_backbone(model.text_backbone)
    weights = model.info.get("text_weights_sha256", "")
    if weights and getattr(backbone, "weights_hash", weights) != weights:
        raise T2LMError(f"{args.model}: trained with text weights {weights[:12]}, this backbone has "
                        f"{backbone.weights_hash[:12]}")
    embeddings = np.asarray(backbone.embed(texts), np.float32)
    index = build_caption_index(texts, embeddings, caption_labels(args.data, args.split), model.text_backbone,
                                weights)
    path = index.save(args.model / INDEX_FILE)
    print(f"wrote {path}: {len(index.texts)} of {index.captions_total} captions kept, {path.stat().st_size} bytes "
          f"(uncalibrated: run experiments/understanding.py --model={args.model} --corpus={args.data})")
    return path


if __name__ == "__main__":
    try:
        main()
    except T2LMError as error:
        print(f"caption_index: error: {error}", file=sys.stderr)
        sys.exit(2)
