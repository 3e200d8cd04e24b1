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

from t2lm_jax.models.transformer import (
    MultiHeadAttention,
    Transformer,
    TransformerBlock,
    TransformerConfig,
    attention_mask,
    causal_mask,
    decode_step,
    init_cache,
    paper_transformer_config,
    prefill,
    tiny_transformer_config,
)

__all__ = [
    "MultiHeadAttention", "Transformer", "TransformerBlock", "TransformerConfig", "attention_mask", "causal_mask",
    "decode_step", "init_cache", "paper_transformer_config", "prefill", "tiny_transformer_config",
    "QuantizerConfig", "QuantizerOutput", "quantize",
    "VQVAE", "Conv1D", "Decoder", "Encoder", "ResBlock", "ResStack", "VQVAEConfig", "decoder_code_dependency",
    "decoder_receptive_field", "paper_config", "tiny_config", "upsample_nearest",
]
