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
    upsample_nearest,
)

from t2lm_jax.models.quantizer import QuantizerConfig, QuantizerOutput, quantize

from t2lm_jax.models.text2code import (
    Text2Code,
    Text2CodeConfig,
    condition,
    corrupt_codes,
    h2_prefill,
    h2_step,
    init_h2_cache,
    init_text2code,
    shift_codes,
    stack_config,
    step_mask,
    text2code_config,
    text2code_loss,
)
from t2lm_jax.models.transformer import (
    MultiHeadAttention,
    Transformer,
    TransformerBlock,
    TransformerConfig,
    attention_mask,
    causal_mask,
    decode_step,
    init_cache,
    prefill,
)

__all__ = [
    "Text2Code", "Text2CodeConfig", "condition", "corrupt_codes", "h2_prefill", "h2_step", "init_h2_cache",
    "init_text2code", "shift_codes", "stack_config", "step_mask", "text2code_config", "text2code_loss",
    "MultiHeadAttention", "Transformer", "TransformerBlock", "TransformerConfig", "attention_mask", "causal_mask",
    "decode_step", "init_cache", "prefill",
    "QuantizerConfig", "QuantizerOutput", "quantize",
    "VQVAE", "Conv1D", "Decoder", "Encoder", "ResBlock", "ResStack", "VQVAEConfig", "decoder_code_dependency",
    "decoder_receptive_field", "upsample_nearest",
]
