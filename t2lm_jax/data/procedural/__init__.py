"""Procedural motion for the starter corpus (see `body` for the building blocks).

`families()` maps each action family name to its generator `fn(rng, body) -> ActionSample`.
"""

from __future__ import annotations

from typing import Callable

import numpy as np

from t2lm_jax.data.procedural.body import ActionSample, Body, PoseTrack, chain, realize


def families() -> dict[str, Callable[[np.random.Generator, Body], ActionSample]]:
    """All action families, locomotion first, in a fixed order."""
    from t2lm_jax.data.procedural import gestures, locomotion

    return {**locomotion.FAMILIES, **gestures.FAMILIES}


__all__ = ["ActionSample", "Body", "PoseTrack", "chain", "families", "realize"]
