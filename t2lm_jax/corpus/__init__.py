"""The procedural starter corpus: per family its motion and its phrasings (`actions/<name>.py`, on the
pose tracks of `body`, the arm and leg poses of `poses` and the gait planner of `gait`), the caption
grammar (`phrasing`, `captions`) and the build of the dataset folder (`build`).

`families()` maps each action family name to its generator `fn(rng, body) -> ActionSample` (in the
order of the family specs, sorted by name);
`build_starter_corpus(out)` writes the corpus in the HumanML3D layout (`t2lm prepare`).
"""

from __future__ import annotations

from t2lm_jax.corpus.actions import families
from t2lm_jax.corpus.body import ActionSample, Body, PoseTrack, chain, realize
from t2lm_jax.corpus.build import DEFAULT_PER_FAMILY, DEFAULT_PER_PAIR, DEFAULT_TRANSITIONS, build_starter_corpus


__all__ = ["ActionSample", "Body", "DEFAULT_PER_FAMILY", "DEFAULT_PER_PAIR", "DEFAULT_TRANSITIONS", "PoseTrack", "build_starter_corpus",
           "chain", "families", "realize"]
