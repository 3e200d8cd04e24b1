"""The VQ-VAE's 1-D convolutional encoder and decoder (T2M-GPT family), channels-last [B, T, C].

Encoder: conv k3 → ReLU → per level [conv k4 stride 2 pad 1 → dilated ResStack] → conv k3 to code_dim.
Decoder: conv k3 code_dim→width → ReLU → per level [ResStack → nearest ×2 upsample → conv k3] → conv k3 → ReLU
→ conv k3 to input_dim. With down_levels=2 one code step covers l = 4 frames.

The quantizer lives in `t2lm_jax.models.quantizer`; these modules only map features ↔ continuous latents.
Weights use PyTorch's default Conv1d initialisation (uniform ±1/sqrt(fan_in) for kernel and bias), as the
reference implementation was trained with it.
"""

from __future__ import annotations

import dataclasses
from typing import Any, Callable, Mapping, Sequence

import chex
import flax.linen as nn
import jax
import jax.numpy as jnp

from t2lm_jax.models.config_rules import assert_valid
from t2lm_jax.models.configs import fields_from_mapping
from t2lm_jax.models import quantizer as q
from t2lm_jax.models import transition as transition_lib

# Kernel sizes of the architecture (fixed by the reference family); `decoder_code_dependency` reads these too.
STEM_KERNEL = 3  # conv k3 pad 1: input/output projections and the conv after each upsampling
DOWN_KERNEL, DOWN_STRIDE, DOWN_PADDING = 4, 2, 1  # strided downsampling conv of each encoder level
RES_KERNEL = 3  # the dilated conv inside a residual block (padding = dilation); the second conv is k1
UPSAMPLE_FACTOR = 2  # nearest-neighbour upsampling of each decoder level

_ACTIVATIONS: dict[str, Callable[[jax.Array], jax.Array]] = {
    "relu": nn.relu,
    "silu": nn.silu,
    "gelu": nn.gelu,
}
_DTYPES = {"float32": jnp.float32, "bfloat16": jnp.bfloat16, "float16": jnp.float16, "float64": jnp.float64}


@dataclasses.dataclass(frozen=True)
class VQVAEConfig:
    """Shape of the encoder/decoder.

    input_dim: motion feature size D (263 HumanML3D, 251 KIT). width: channels of the conv trunk.
    code_dim: latent size d per code step. depth: residual blocks per ResStack. dilation_growth: dilations are
    dilation_growth**i for i < depth, applied largest first (9, 3, 1 for depth 3). down_levels: number of
    stride-2 levels; one code step covers 2**down_levels frames. activation: used inside residual blocks (the
    stem ReLUs are always ReLU, as in the reference). dtype: computation dtype, parameters are created in
    float32 ("float64" needs jax x64 mode; used by tests).
    """

    input_dim: int = 263
    width: int = 512
    code_dim: int = 512
    depth: int = 3
    dilation_growth: int = 3
    down_levels: int = 2
    activation: str = "relu"
    dtype: str = "float32"

    def __post_init__(self):  # values from a user are refused by models.configs.fields_from_mapping
        assert_valid(self)

    @property
    def frames_per_code(self) -> int:
        """l = 2**down_levels: frames per code step."""
        return 2 ** self.down_levels

    @property
    def dilations(self) -> tuple[int, ...]:
        """Dilations of one ResStack, in application order (largest first)."""
        return tuple(self.dilation_growth ** i for i in reversed(range(self.depth)))

    @classmethod
    def from_mapping(cls, mapping: Mapping[str, Any]) -> "VQVAEConfig":
        """Builds a config from a dict / ml_collections ConfigDict; unknown keys are an error."""
        return cls(**fields_from_mapping(cls, mapping, "VQ-VAE"))


def torch_conv_kernel_init(key, shape, dtype=jnp.float32):
    """PyTorch Conv1d default weight init: U(-1/sqrt(fan_in), 1/sqrt(fan_in)), fan_in = k * C_in."""
    fan_in = shape[0] * shape[1]
    bound = 1.0 / jnp.sqrt(fan_in)
    return jax.random.uniform(key, shape, dtype, -bound, bound)


class Conv1D(nn.Module):
    """1-D cross-correlation over [B, T, C_in] → [B, T_out, features] with explicit zero padding.

    T_out = (T + pad_lo + pad_hi - dilation*(kernel_size-1) - 1) // stride + 1. `padding` is an int (both
    sides) or a (lo, hi) pair. Parameters: `conv/kernel` [kernel_size, C_in, features], `conv/bias` [features].
    """

    features: int
    kernel_size: int
    stride: int = 1
    dilation: int = 1
    padding: int | Sequence[int] = 0
    dtype: Any = jnp.float32

    @nn.compact
    def __call__(self, inputs: jax.Array, valid_length: jax.Array | None = None) -> jax.Array:
        """valid_length (optional, traced): input positions >= it are zeroed first, so the outputs that
        depend only on the first valid_length inputs equal those of a sequence that ends there."""
        chex.assert_rank(inputs, 3)
        if valid_length is not None:
            keep = jnp.arange(inputs.shape[1]) < valid_length
            inputs = jnp.where(keep[None, :, None], inputs, jnp.zeros((), inputs.dtype))
        if isinstance(self.padding, int):
            pad_lo = pad_hi = self.padding
        else:
            pad_lo, pad_hi = self.padding
        batch, length, in_channels = inputs.shape
        out_length = (length + pad_lo + pad_hi - self.dilation * (self.kernel_size - 1) - 1) // self.stride + 1
        conv = nn.Conv(
            features=self.features,
            kernel_size=(self.kernel_size,),
            strides=(self.stride,),
            padding=[(pad_lo, pad_hi)],
            kernel_dilation=(self.dilation,),
            dtype=self.dtype,
            param_dtype=jnp.float32,
            kernel_init=torch_conv_kernel_init,
            bias_init=_torch_bias_init(self.kernel_size * in_channels),
            name="conv",
        )
        outputs = conv(inputs)
        chex.assert_shape(outputs, (batch, out_length, self.features))
        return outputs


def _torch_bias_init(fan_in: int):
    def init(key, shape, dtype=jnp.float32):
        bound = 1.0 / jnp.sqrt(fan_in)
        return jax.random.uniform(key, shape, dtype, -bound, bound)
    return init


def upsample_nearest(inputs: jax.Array, factor: int = UPSAMPLE_FACTOR) -> jax.Array:
    """Nearest-neighbour upsampling along time: [B, T, C] → [B, factor*T, C], out[:, i] = in[:, i // factor]."""
    chex.assert_rank(inputs, 3)
    return jnp.repeat(inputs, factor, axis=1)


class ResBlock(nn.Module):
    """x + conv_k1(act(conv_k3_dilated(act(x)))), the dilated conv padded by `dilation` (length-preserving)."""

    width: int
    dilation: int
    activation: str = "relu"
    dtype: Any = jnp.float32

    @nn.compact
    def __call__(self, inputs: jax.Array, valid_length: jax.Array | None = None) -> jax.Array:
        chex.assert_rank(inputs, 3)
        chex.assert_axis_dimension(inputs, 2, self.width)
        act = _ACTIVATIONS[self.activation]
        hidden = act(inputs)
        hidden = Conv1D(self.width, RES_KERNEL, dilation=self.dilation, padding=self.dilation,
                        dtype=self.dtype, name="conv_dilated")(hidden, valid_length)
        hidden = act(hidden)
        hidden = Conv1D(self.width, 1, dtype=self.dtype, name="conv_pointwise")(hidden, valid_length)
        return inputs + hidden


class ResStack(nn.Module):
    """`len(dilations)` ResBlocks in the given order (the config gives largest dilation first)."""

    width: int
    dilations: Sequence[int]
    activation: str = "relu"
    dtype: Any = jnp.float32

    @nn.compact
    def __call__(self, inputs: jax.Array, valid_length: jax.Array | None = None) -> jax.Array:
        hidden = inputs
        for index, dilation in enumerate(self.dilations):
            hidden = ResBlock(self.width, dilation, self.activation, self.dtype,
                              name=f"block_{index}")(hidden, valid_length)
        return hidden


class Encoder(nn.Module):
    """Motion features [B, T, input_dim] → latents [B, T/l, code_dim]; T must be a positive multiple of l."""

    config: VQVAEConfig

    @nn.compact
    def __call__(self, features: jax.Array) -> jax.Array:
        cfg = self.config
        dtype = _DTYPES[cfg.dtype]
        chex.assert_rank(features, 3)
        chex.assert_axis_dimension(features, 2, cfg.input_dim)
        batch, length, _ = features.shape
        frames_per_code = cfg.frames_per_code
        assert length >= 1 and length % frames_per_code == 0, (
            f"VQ-VAE encoder: the number of frames must be a positive multiple of {frames_per_code} "
            f"(2**down_levels), got T={length}")
        hidden = Conv1D(cfg.width, STEM_KERNEL, padding=STEM_KERNEL // 2, dtype=dtype, name="conv_in")(features)
        hidden = nn.relu(hidden)
        for level in range(cfg.down_levels):
            hidden = Conv1D(cfg.width, DOWN_KERNEL, stride=DOWN_STRIDE, padding=DOWN_PADDING, dtype=dtype,
                            name=f"down_{level}")(hidden)
            hidden = ResStack(cfg.width, cfg.dilations, cfg.activation, dtype, name=f"res_{level}")(hidden)
        latents = Conv1D(cfg.code_dim, STEM_KERNEL, padding=STEM_KERNEL // 2, dtype=dtype,
                         name="conv_out")(hidden)
        chex.assert_shape(latents, (batch, length // frames_per_code, cfg.code_dim))
        return latents


class Decoder(nn.Module):
    """Latents [B, Tz, code_dim] → motion features [B, l*Tz, input_dim].

    valid_codes (optional, traced): latents at code steps >= valid_codes are padding; the input of every conv
    is zeroed from the matching position on (valid_codes * frames per step at each level), so the frames of
    the first valid_codes code steps decode exactly as a sequence that ends there (the decoder's own zero
    padding). That is what lets a streaming decode run fixed-size windows through one compilation.
    """

    config: VQVAEConfig

    @nn.compact
    def __call__(self, latents: jax.Array, valid_codes: jax.Array | None = None) -> jax.Array:
        cfg = self.config
        dtype = _DTYPES[cfg.dtype]
        chex.assert_rank(latents, 3)
        chex.assert_axis_dimension(latents, 2, cfg.code_dim)
        batch, code_length, _ = latents.shape

        def valid(hidden):  # valid positions at the resolution of `hidden`
            return None if valid_codes is None else valid_codes * (hidden.shape[1] // code_length)

        hidden = Conv1D(cfg.width, STEM_KERNEL, padding=STEM_KERNEL // 2, dtype=dtype,
                        name="conv_in")(latents, valid(latents))
        hidden = nn.relu(hidden)
        for level in range(cfg.down_levels):
            hidden = ResStack(cfg.width, cfg.dilations, cfg.activation, dtype,
                              name=f"res_{level}")(hidden, valid(hidden))
            hidden = upsample_nearest(hidden, UPSAMPLE_FACTOR)
            hidden = Conv1D(cfg.width, STEM_KERNEL, padding=STEM_KERNEL // 2, dtype=dtype,
                            name=f"up_{level}")(hidden, valid(hidden))
        hidden = Conv1D(cfg.width, STEM_KERNEL, padding=STEM_KERNEL // 2, dtype=dtype,
                        name="conv_mid")(hidden, valid(hidden))
        hidden = nn.relu(hidden)
        features = Conv1D(cfg.input_dim, STEM_KERNEL, padding=STEM_KERNEL // 2, dtype=dtype,
                          name="conv_out")(hidden, valid(hidden))
        chex.assert_shape(features, (batch, code_length * cfg.frames_per_code, cfg.input_dim))
        return features


def _conv_span(lo: int, hi: int, kernel_size: int, dilation: int, padding: int) -> tuple[int, int]:
    """Input indices read by stride-1 conv outputs lo..hi: output i reads i - padding + j*dilation, j < k."""
    return lo - padding, hi - padding + dilation * (kernel_size - 1)


def decoder_code_dependency(config: VQVAEConfig, frame: int) -> tuple[int, int]:
    """(first, last): the code steps that output frame `frame` of the decoder depends on (inclusive).

    Walks the decoder backwards on an unbounded sequence (zero padding at the sequence ends only shrinks the
    set): each conv with kernel k, dilation r, padding p maps output indices [a, b] to input [a-p, b-p+r(k-1)];
    a residual block is the union of its skip (identity) and its conv path; nearest ×2 upsampling maps
    [a, b] to [a // 2, b // 2]. Indices may be negative (frames/codes before the start).
    """
    lo = hi = frame
    # Output head: conv k3 (conv_out), ReLU, conv k3 (conv_mid).
    for _ in range(2):
        lo, hi = _conv_span(lo, hi, STEM_KERNEL, 1, STEM_KERNEL // 2)
    for _level in reversed(range(config.down_levels)):
        lo, hi = _conv_span(lo, hi, STEM_KERNEL, 1, STEM_KERNEL // 2)  # conv after the upsampling
        lo, hi = lo // UPSAMPLE_FACTOR, hi // UPSAMPLE_FACTOR  # nearest upsampling
        for dilation in reversed(config.dilations):  # ResStack, last block first
            span_lo, span_hi = _conv_span(lo, hi, RES_KERNEL, dilation, dilation)  # the k1 conv adds nothing
            lo, hi = min(lo, span_lo), max(hi, span_hi)
    lo, hi = _conv_span(lo, hi, STEM_KERNEL, 1, STEM_KERNEL // 2)  # conv_in
    return lo, hi


def decoder_receptive_field(config: VQVAEConfig) -> int:
    """Half-width r, in code steps, of the decoder's receptive field.

    The output frames of code step t (frames l*t .. l*t + l-1) depend only on code steps t-r .. t+r, and r is the
    smallest such number (some frame of step t reads step t-r or t+r). Equivalently, changing code step s can
    change only the output frames of code steps s-r .. s+r. Paper config: 22; tiny config: 9.
    """
    radius = 0
    for frame in range(config.frames_per_code):  # code step 0; the decoder is shift-equivariant by l frames
        first, last = decoder_code_dependency(config, frame)
        radius = max(radius, -first, last)
    return radius


# ----------------------------------------------------------------------------------------------------------
# The whole VQ-VAE: encoder, product quantizer, decoder


_TRANSITION_RNG_STREAM = 0x7452  # fold_in stream of the transition vectors' initial values


@dataclasses.dataclass(frozen=True)
class VQVAE:
    """Encoder + product quantizer + decoder over explicit pytrees.

    `params` = {"encoder", "decoder"} plus "codebooks" [K, C, d/K] when the codebooks are learned by the
    codebook loss; with `quantizer.ema` they live in `extra["quantizer"]` (EMA state) instead.
    Features are normalised [B, T, D]; codes are int32 [B, T/l, K].

    `transition_latents` = n > 0 adds `params["transition"]` [n, d], the learned transition vectors of the
    T2LM ablation (`t2lm_jax.models.transition`): training substitutes them for random spans of z_q, long-term
    decoding inserts them between sentences (`t2lm_jax.decode`, method "transition"). 0 (the default) is the
    standard VQ-VAE, with exactly the parameters and initial values it had before the field existed.
    """

    model: VQVAEConfig
    quantizer: q.QuantizerConfig
    transition_latents: int = 0

    def __post_init__(self):  # values from a user are refused by models.configs.fields_from_mapping
        assert_valid(self)

    def init(self, rng: jax.Array) -> tuple[dict, dict]:
        """(params, extra) for a fresh model."""
        enc_rng, dec_rng, book_rng = jax.random.split(rng, 3)
        frames = 4 * self.model.frames_per_code
        features = jnp.zeros((1, frames, self.model.input_dim), jnp.float32)
        latents = jnp.zeros((1, 4, self.model.code_dim), jnp.float32)
        params = {
            "encoder": Encoder(self.model).init(enc_rng, features)["params"],
            "decoder": Decoder(self.model).init(dec_rng, latents)["params"],
        }
        codebooks = q.init_codebooks(book_rng, self.quantizer)
        if self.transition_latents:
            # A key of its own (folded from `rng`), so the other parameters keep their n = 0 values.
            params["transition"] = transition_lib.init_transition(
                jax.random.fold_in(rng, _TRANSITION_RNG_STREAM), self.transition_latents, self.model.code_dim)
        if self.quantizer.ema:
            return params, {"quantizer": q.init_ema_state(codebooks)}
        params["codebooks"] = codebooks
        return params, {}

    def codebooks(self, params: dict, extra: dict) -> jax.Array:
        return extra["quantizer"]["codebooks"] if self.quantizer.ema else params["codebooks"]

    def transition(self, params: dict) -> jax.Array:
        """The learned transition vectors [n, d] (this VQ-VAE must have some: transition_latents > 0)."""
        assert self.transition_latents, "this VQ-VAE has no transition latents (transition_latents=0)"
        assert "transition" in params, (f"transition_latents={self.transition_latents} but the parameters have "
                                        f"no 'transition' entry (keys: {sorted(params)})")
        transition = params["transition"]
        chex.assert_shape(transition, (self.transition_latents, self.model.code_dim))
        return transition

    def encode_latents(self, params: dict, features: jax.Array) -> jax.Array:
        return Encoder(self.model).apply({"params": params["encoder"]}, features)

    def decode_latents(self, params: dict, latents: jax.Array) -> jax.Array:
        return Decoder(self.model).apply({"params": params["decoder"]}, latents)

    def encode(self, params: dict, extra: dict, features: jax.Array) -> jax.Array:
        """Codes int32 [B, T/l, K] of normalised features [B, T, D] (T a multiple of l)."""
        return q.latents_to_codes(self.encode_latents(params, features), self.codebooks(params, extra))

    def decode(self, params: dict, extra: dict, codes: jax.Array) -> jax.Array:
        """Normalised features [B, T, D] of codes int32 [B, T/l, K]."""
        return self.decode_latents(params, q.codes_to_latents(codes, self.codebooks(params, extra)))
