"""Models: the VQ-VAE encoder/decoder (vqvae), the quantizer (quantizer), transformers and text2code."""

from t2lm_jax.models.vqvae import (
    Conv1D,
    Decoder,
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

__all__ = [
    "Conv1D", "Decoder", "Encoder", "ResBlock", "ResStack", "VQVAEConfig", "decoder_code_dependency",
    "decoder_receptive_field", "paper_config", "tiny_config", "upsample_nearest",
]
