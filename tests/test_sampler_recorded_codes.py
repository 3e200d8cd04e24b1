"""The sampler's codes stay what they were: every change made to its speed (the cache layout, the batching of
long streams, the text features) must give, bit for bit, the codes recorded before those changes.

`tests/recorded_codes.npz` was written by `recorded_cases()` below running on the code of commit 36e647f (the
sampler before its performance work): `python3 tests/test_sampler_recorded_codes.py --record FILE` with that
checkout first on PYTHONPATH. Cases: the paper-size text-to-code model (random init, seed 0) on random text
embeddings and random lengths, greedy, plain sampling and temperature + top-k + top-p, at 5 and 32 sentences;
and the bundled demo model through `Generator.generate` on six sentences of mixed lengths, seeds 0, 1, 2.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import jax
import numpy as np

RECORDED = Path(__file__).with_name("recorded_codes.npz")
DEMO_PROMPTS = [("a person raises both arms up high.", 60), ("the person walks forward.", 100),
                ("a person does two deep squats.", 80), ("someone waves the left hand.", 120),
                ("a man kicks with his right leg.", 40), ("the person jumps forward twice.", 188)]


def recorded_cases() -> dict[str, np.ndarray]:
    """Codes of every case, keyed "paper_<sentences>_<sampling>" and "demo_<seed>_<sentence>"."""
    from t2lm_jax.configs import t2m as t2m_configs
    from t2lm_jax.generate import Generator, Prompt
    from t2lm_jax.models.text2code import init_text2code, text2code_config
    from t2lm_jax.sampler import CodeSampler, SamplingConfig

    cases = {}
    cfg = text2code_config(t2m_configs.get_config("paper").model, text_dim=384, num_books=2, codebook_size=256,
                           max_code_len=49)
    sampler = CodeSampler(cfg, init_text2code(cfg, jax.random.PRNGKey(0))["params"])
    samplings = {"greedy": SamplingConfig(method="greedy"), "sample": SamplingConfig(),
                 "filtered": SamplingConfig(temperature=0.8, top_k=20, top_p=0.9)}
    for count, names in ((5, ("sample",)), (32, ("greedy", "filtered"))):
        embedding = jax.random.normal(jax.random.PRNGKey(count), (count, cfg.text_dim))
        steps = np.random.default_rng(count).integers(1, cfg.max_code_len + 1, count)
        for name in names:
            codes = sampler.sample(embedding, steps, jax.random.PRNGKey(3), samplings[name])
            cases[f"paper_{count}_{name}"] = np.asarray(codes)
    generator = Generator.load()
    prompts = [Prompt(text, frames) for text, frames in DEMO_PROMPTS]
    for seed in (0, 1, 2):
        for index, codes in enumerate(generator.generate(prompts, seed=seed).codes):
            cases[f"demo_{seed}_{index}"] = np.asarray(codes)
    return cases


def test_codes_equal_the_recorded_codes():
    recorded = np.load(RECORDED)
    cases = recorded_cases()
    assert sorted(cases) == sorted(recorded.files)
    for name, codes in cases.items():
        np.testing.assert_array_equal(codes, recorded[name], err_msg=name)


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description="Record the codes of recorded_cases() (see the docstring).")
    parser.add_argument("--record", required=True, metavar="FILE")
    args = parser.parse_args()
    np.savez_compressed(args.record, **{name: codes.astype(np.int16) for name, codes in recorded_cases().items()})
