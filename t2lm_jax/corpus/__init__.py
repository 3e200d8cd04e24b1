"""The procedural starter corpus: motion generators (`body`: pose tracks, foot-pinned realisation, chaining;
`locomotion`, `gestures`), their captions (`captions`) and the build of the dataset folder (`build`).

`families()` maps each action family name to its generator `fn(rng, body) -> ActionSample`;
`build_starter_corpus(out)` writes the corpus in the HumanML3D layout (`t2lm prepare`).
"""

from __future__ import annotations

from typing import Callable

import numpy as np

from t2lm_jax.corpus.body import ActionSample, Body, PoseTrack, chain, realize
from t2lm_jax.corpus.build import DEFAULT_SIZE, DEFAULT_TRANSITIONS, build_starter_corpus


def families() -> dict[str, Callable[[np.random.Generator, Body], ActionSample]]:
    """All action families, locomotion first, in a fixed order."""
    from t2lm_jax.corpus import gestures, locomotion

    return {**locomotion.FAMILIES, **gestures.FAMILIES}


__all__ = ["ActionSample", "Body", "DEFAULT_SIZE", "DEFAULT_TRANSITIONS", "PoseTrack", "build_starter_corpus",
           "chain", "families", "realize"]
