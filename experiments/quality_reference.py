"""Adds the training data's transition-quality levels (quality_reference.json) to a model folder.

    python3 experiments/quality_reference.py --model t2lm_jax/assets/demo_model --data data/starter [--split train]

`motion.quality.dataset_reference_levels` of the data the model was trained on (up to 2,000 motions, 4 random
60-frame windows each): the median and 99th percentile of peak jerk, foot skating, ground penetration and root
speed jump, which every generated boundary is compared with (`t2lm generate` flags those beyond the 99th
percentile). The model is written again through `save_model` (its tensors and model.json unchanged: their
SHA-256 before and after are printed).
"""

from __future__ import annotations

import argparse
import dataclasses
import hashlib
import json
from pathlib import Path

from t2lm_jax.models.bundle import MODEL_FILE, TEXT2CODE_FILE, VQVAE_FILE, load_model, save_model
from t2lm_jax.motion.quality import dataset_reference_levels


def digests(folder: Path) -> dict[str, str]:
    return {name: hashlib.sha256((folder / name).read_bytes()).hexdigest()[:16]
            for name in (MODEL_FILE, VQVAE_FILE, TEXT2CODE_FILE)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--model", required=True)
    parser.add_argument("--data", required=True)
    parser.add_argument("--split", default="train")
    args = parser.parse_args()
    folder = Path(args.model)
    before = digests(folder)
    model = load_model(folder)
    reference = dataset_reference_levels(args.data, args.split)
    save_model(dataclasses.replace(model, quality_reference=reference), folder, overwrite=True)
    after = digests(folder)
    print(json.dumps(reference, indent=1))
    for name in before:
        print(f"{name}: {before[name]} before, {after[name]} after ({'same' if before[name] == after[name] else 'CHANGED'})")


if __name__ == "__main__":
    main()
