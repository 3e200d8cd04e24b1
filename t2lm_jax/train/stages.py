"""One entry to the training stages: `train_and_evaluate(config, workdir)` runs the stage its config names.

    from t2lm_jax.configs import vqvae
    from t2lm_jax.train.stages import train_and_evaluate
    config = vqvae.get_config("tiny")
    config.data.root = "data/starter"
    train_and_evaluate(config, "runs/vq_tiny")

What `t2lm train` calls, and what experiments call instead of building command lines.
"""

from __future__ import annotations

import importlib
import os
from typing import Any

from t2lm_jax.errors import T2LMError
from t2lm_jax.train.loop import check_resumable

STAGE_MODULES = {"vqvae": "t2lm_jax.train.vqvae", "t2m": "t2lm_jax.train.text2code",
                 "evaluator": "t2lm_jax.evaluator.training"}


def train_and_evaluate(config, workdir: str | os.PathLike) -> Any:
    """Trains `config.stage` in `workdir`, resuming from its newest checkpoint; returns what the stage returns
    (its final train state). The workdir is checked first (a file, a locked workdir, another run's config),
    before minutes of data loading."""
    stage = config.get("stage")
    if stage not in STAGE_MODULES:
        raise T2LMError(f"--config.stage={stage!r}: unknown stage (the config file's stage must be one of "
                        f"{', '.join(STAGE_MODULES)})")
    check_resumable(workdir, config)
    return importlib.import_module(STAGE_MODULES[stage]).train_and_evaluate(config, workdir)
