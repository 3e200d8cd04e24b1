"""Checks at the boundary: config values a user sets (command line, a model folder's model.json) are refused
with one T2LMError naming them; the same values built in code fail an assertion."""

from __future__ import annotations

import json
import shutil

import ml_collections
import pytest

from t2lm_jax.errors import T2LMError
from t2lm_jax.generate import DEMO_MODEL_DIR
from t2lm_jax.models import config_rules, transformer, vqvae
from t2lm_jax.models.bundle import load_model
from t2lm_jax.models.quantizer import QuantizerConfig
from t2lm_jax.train.vqvae import build_vqvae


def test_rule_names_are_the_model_tables():
    assert sorted(vqvae._ACTIVATIONS) == sorted(config_rules.ACTIVATION_NAMES)
    assert sorted(vqvae._DTYPES) == sorted(transformer._DTYPES) == sorted(config_rules.DTYPE_NAMES)


def test_valid_configs_have_no_problem():
    for config in (QuantizerConfig(), vqvae.VQVAEConfig(), transformer.TransformerConfig()):
        assert config_rules.config_problem(type(config), vars(config)) is None
    assert config_rules.config_problem(QuantizerConfig, {"num_books": 4, "code_dim": 6}) == (
        "code_dim=6 is not divisible by num_books=4")


def _vqvae_config(**quantizer):
    return ml_collections.ConfigDict({
        "model": {"input_dim": 263, "width": 16, "code_dim": 16, "depth": 1, "dilation_growth": 3,
                  "down_levels": 2, "activation": "relu", "dtype": "float32"},
        "quantizer": {"num_books": 2, "codebook_size": 16, "beta": 0.02, "ema": True, "ema_decay": 0.99,
                      **quantizer},
        "transition": {"num_latents": 0, "prob": 0.5}})


def test_training_config_values_are_refused_where_the_stage_builds_its_model():
    assert build_vqvae(_vqvae_config()).quantizer.num_books == 2
    for quantizer, message in [({"num_books": 3}, "quantizer config: code_dim=16 is not divisible by num_books=3"),
                               ({"codebook_size": 0}, "quantizer config: codebook_size must be >= 1, got 0"),
                               ({"ema_decay": 1.5}, r"quantizer config: ema_decay must be in \[0, 1\), got 1.5")]:
        with pytest.raises(T2LMError, match=message):
            build_vqvae(_vqvae_config(**quantizer))
    config = _vqvae_config()
    config.model.activation = "tanh"
    with pytest.raises(T2LMError, match="VQ-VAE config: activation must be one of .*, got 'tanh'"):
        build_vqvae(config)


@pytest.mark.parametrize("section, field, value, message", [
    ("vqvae", "model", {"width": 0}, "bad VQ-VAE config .*width must be a positive integer, got 0"),
    ("vqvae", "quantizer", {"num_books": 3}, "bad VQ-VAE config .*code_dim=128 is not divisible by num_books=3"),
    ("text2code", "h1", {"num_heads": 5}, "width 128 is not divisible by num_heads 5"),
    ("text2code", "h2", {"causal": False}, r"h2 must be causal \(h2.causal=True\)"),
])
def test_a_model_folder_with_bad_config_values_is_refused(tmp_path, section, field, value, message):
    folder = tmp_path / "model"
    shutil.copytree(DEMO_MODEL_DIR, folder)
    description = json.loads((folder / "model.json").read_text())
    description[section][field].update(value)
    (folder / "model.json").write_text(json.dumps(description))
    with pytest.raises(T2LMError, match=message):
        load_model(folder)
