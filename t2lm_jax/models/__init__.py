"""Models: the VQ-VAE encoder/decoder (vqvae), the quantizer (quantizer), transformers and text2code."""

from t2lm_jax.models.vqvae import (
    Conv1D,
    Decoder,
    VQVAE,
    Encoder,
    ResBlock,
    ResStack,
    VQVAEConfig,
    decoder_code_dependency,
    decoder_receptive_field,
    paper_config,
    tiny_config,
    upsample_nearest,
)

from t2lm_jax.models.quantizer import QuantizerConfig, QuantizerOutput, quantize

__all__ = [
    "QuantizerConfig", "QuantizerOutput", "quantize",
    "VQVAE", "Conv1D", "Decoder", "Encoder", "ResBlock", "ResStack", "VQVAEConfig", "decoder_code_dependency",
    "decoder_receptive_field", "paper_config", "tiny_config", "upsample_nearest",
]
