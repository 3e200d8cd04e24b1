"""The Guo et al. (CVPR 2022) text-to-motion evaluator in Flax linen, numerically equal to the PyTorch original.

Three networks map a motion and a caption into one 512-d co-embedding space; every metric of the field
(R-precision, FID, MM-dist, diversity, multimodality) is computed on these embeddings.

- `MovementConvEncoder`: motion features without the 4 foot contacts [B, T, dim_pose-4] →
  conv k4 s2 p1 → dropout 0.2 → LeakyReLU 0.2 → conv k4 s2 p1 → dropout 0.2 → LeakyReLU 0.2 → linear →
  movements [B, T//4, dim_movement_latent] (one step per 4 frames).
- `MotionEncoderBiGRUCo`: movements → linear → bidirectional GRU (learned initial state) over the first
  length//unit_length steps → concat(final forward, final backward) → linear → LayerNorm → LeakyReLU 0.2 →
  linear → [B, dim_coemb_hidden].
- `TextEncoderBiGRUCo`: word vectors + linear(POS one-hot) → linear → bidirectional GRU (learned initial state)
  over the first sent_len steps → same head → [B, dim_coemb_hidden].

PyTorch's packed sequences are reproduced by masking inside one `jax.lax.scan` that runs both directions: the
forward state stops changing after a sequence's last valid step, the backward state stays at the initial
state until it reaches that step. Mixed-length batches therefore give what `pack_padded_sequence` gives, in
input order (the reference returns motion embeddings sorted by length; this code does not reorder).

The GRU follows PyTorch's equations exactly (the hidden bias of the candidate sits inside the reset product):
r = σ(W_ir x + b_ir + W_hr h + b_hr), z = σ(W_iz x + b_iz + W_hz h + b_hz),
n = tanh(W_in x + b_in + r ⊙ (W_hn h + b_hn)), h' = (1 − z) ⊙ n + z ⊙ h.
LayerNorm uses PyTorch's epsilon 1e-5 (Flax's default is 1e-6).

Parameters are created with the reference initialisation (Xavier-normal weights and zero biases for linear and
conv layers, PyTorch's uniform ±1/sqrt(H) for the GRU, a standard normal initial state); the official weights
come from `t2lm_jax.evaluator.convert.load_official_evaluator`.
"""

from __future__ import annotations

import dataclasses
import functools
from typing import Any, Mapping, Optional

import chex
import flax.linen as nn
import jax
import jax.numpy as jnp
import numpy as np

from t2lm_jax.errors import T2LMError
from t2lm_jax.models.configs import config_from_mapping

FOOT_CONTACT_CHANNELS = 4  # the last 4 feature channels (foot contacts) are not shown to the evaluator
DOWNSAMPLING = 4  # two stride-2 convolutions: one movement step per 4 frames
CONV_KERNEL, CONV_STRIDE, CONV_PADDING = 4, 2, 1
DROPOUT_RATE = 0.2
LEAKY_SLOPE = 0.2
LAYER_NORM_EPSILON = 1e-5  # torch.nn.LayerNorm's default
NUM_GATES = 3  # GRU gates in PyTorch's order: reset r, update z, candidate n

_xavier_normal = nn.initializers.xavier_normal()
_zeros = nn.initializers.zeros


@dataclasses.dataclass(frozen=True)
class EvaluatorConfig:
    """Widths of the evaluator. Defaults are the official HumanML3D ("t2m") evaluator.

    dim_pose: motion feature size D (263 HumanML3D, 251 KIT); the evaluator reads the first D-4 channels.
    dim_movement_enc_hidden / dim_movement_latent: conv width and output width of the movement encoder.
    dim_motion_hidden: GRU width of the motion encoder. dim_text_hidden: GRU width of the text encoder.
    dim_coemb_hidden: size of the shared embedding. dim_word: word-vector size (300, GloVe).
    dim_pos_ohot: number of POS categories (15). unit_length: frames per motion-encoder step (lengths are
    divided by it). max_text_len: words kept per caption (plus sos/eos: max_text_len + 2 steps).
    """

    dim_pose: int = 263
    dim_movement_enc_hidden: int = 512
    dim_movement_latent: int = 512
    dim_motion_hidden: int = 1024
    dim_coemb_hidden: int = 512
    dim_text_hidden: int = 512
    dim_word: int = 300
    dim_pos_ohot: int = 15
    unit_length: int = 4
    max_text_len: int = 20

    def __post_init__(self):
        for field in dataclasses.fields(self):
            value = getattr(self, field.name)
            if not isinstance(value, (int, np.integer)) or isinstance(value, bool) or value < 1:
                raise T2LMError(f"evaluator config: {field.name} must be a positive integer, got {value!r}")
            object.__setattr__(self, field.name, int(value))
        if self.dim_pose <= FOOT_CONTACT_CHANNELS:
            raise T2LMError(
                f"evaluator config: dim_pose must exceed the {FOOT_CONTACT_CHANNELS} foot-contact channels, "
                f"got {self.dim_pose}")

    @property
    def motion_input_dim(self) -> int:
        """Channels the movement encoder reads: dim_pose without the 4 foot contacts (259 for HumanML3D)."""
        return self.dim_pose - FOOT_CONTACT_CHANNELS

    @property
    def text_steps(self) -> int:
        """Caption steps after sos/eos and padding: max_text_len + 2 (22 officially)."""
        return self.max_text_len + 2

    def to_dict(self) -> dict[str, int]:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, mapping: Mapping[str, Any], what: str = "evaluator") -> "EvaluatorConfig":
        """A config from a plain mapping (`models.configs.config_from_mapping`); unknown keys raise T2LMError
        naming `what`."""
        return config_from_mapping(cls, mapping, what)


def _gru_uniform(hidden_size: int):
    """PyTorch's nn.GRU initialisation: uniform in ±1/sqrt(hidden_size) for every weight and bias."""
    bound = 1.0 / np.sqrt(hidden_size)

    def init(key, shape, dtype=jnp.float32):
        return jax.random.uniform(key, shape, dtype, -bound, bound)

    return init


def _standard_normal(key, shape, dtype=jnp.float32):
    """torch.randn: the initial hidden state of the reference GRUs."""
    return jax.random.normal(key, shape, dtype)


class BidirectionalGRU(nn.Module):
    """One-layer bidirectional GRU with a learned initial state, PyTorch numerics, packed-sequence semantics.

    Parameters (direction axis: 0 forward, 1 backward; gate axis: 0 reset r, 1 update z, 2 candidate n):
    input_kernel [2, 3, I, H], input_bias [2, 3, H], hidden_kernel [2, 3, H, H], hidden_bias [2, 3, H],
    initial_hidden [2, H].

    inputs [B, T, I], lengths [B] (valid steps per sequence, 1..T) → final states [B, 2H]: the forward state
    after step length-1 and the backward state after step 0 (having started at step length-1), concatenated.
    """

    hidden_size: int

    @nn.compact
    def __call__(self, inputs: jax.Array, lengths: jax.Array) -> jax.Array:
        chex.assert_rank(inputs, 3)
        batch, steps, input_size = inputs.shape
        chex.assert_shape(lengths, (batch,))
        hidden = self.hidden_size
        init = _gru_uniform(hidden)
        input_kernel = self.param("input_kernel", init, (2, NUM_GATES, input_size, hidden))
        input_bias = self.param("input_bias", init, (2, NUM_GATES, hidden))
        hidden_kernel = self.param("hidden_kernel", init, (2, NUM_GATES, hidden, hidden))
        hidden_bias = self.param("hidden_bias", init, (2, NUM_GATES, hidden))
        initial_hidden = self.param("initial_hidden", _standard_normal, (2, hidden))

        inputs = inputs.astype(jnp.float32)
        # Input projections of every step at once: [direction, T, B, gate, H].
        projected = jnp.einsum("bti,dgih->dtbgh", inputs, input_kernel) + input_bias[:, None, None]
        # Scan step s feeds time s to the forward direction and time T-1-s to the backward one.
        projected = jnp.stack([projected[0], projected[1, ::-1]], axis=1)  # [T, 2, B, gate, H]
        times = jnp.arange(steps)
        valid = times[:, None] < lengths[None, :]  # [T, B]
        valid = jnp.stack([valid, valid[::-1]], axis=1)  # [T, 2, B]

        def step(state, step_inputs):
            step_projected, step_valid = step_inputs  # [2, B, gate, H], [2, B]
            recurrent = jnp.einsum("dbh,dghk->dbgk", state, hidden_kernel) + hidden_bias[:, None]
            reset = jax.nn.sigmoid(step_projected[:, :, 0] + recurrent[:, :, 0])
            update = jax.nn.sigmoid(step_projected[:, :, 1] + recurrent[:, :, 1])
            candidate = jnp.tanh(step_projected[:, :, 2] + reset * recurrent[:, :, 2])
            new_state = (1.0 - update) * candidate + update * state
            return jnp.where(step_valid[..., None], new_state, state), None

        start = jnp.broadcast_to(initial_hidden[:, None, :], (2, batch, hidden))
        final, _ = jax.lax.scan(step, start, (projected, valid))
        return jnp.concatenate([final[0], final[1]], axis=-1)


class CoEmbeddingHead(nn.Module):
    """The reference `output_net`: linear(2H → H) → LayerNorm → LeakyReLU 0.2 → linear(H → output)."""

    hidden_size: int
    output_size: int

    @nn.compact
    def __call__(self, final_states: jax.Array) -> jax.Array:
        hidden = nn.Dense(self.hidden_size, kernel_init=_xavier_normal, bias_init=_zeros, name="dense_in")(
            final_states)
        hidden = nn.LayerNorm(epsilon=LAYER_NORM_EPSILON, use_fast_variance=False, name="layer_norm")(hidden)
        hidden = nn.leaky_relu(hidden, LEAKY_SLOPE)
        return nn.Dense(self.output_size, kernel_init=_xavier_normal, bias_init=_zeros, name="dense_out")(hidden)


class MovementConvEncoder(nn.Module):
    """features [B, T, dim_pose-4] → movements [B, T//4, output_size] (see module docstring for the layers)."""

    hidden_size: int
    output_size: int
    dropout_rate: float = DROPOUT_RATE

    @nn.compact
    def __call__(self, features: jax.Array, *, deterministic: bool = True) -> jax.Array:
        chex.assert_rank(features, 3)
        conv = functools.partial(nn.Conv, kernel_size=(CONV_KERNEL,), strides=(CONV_STRIDE,),
                                 padding=((CONV_PADDING, CONV_PADDING),), kernel_init=_xavier_normal,
                                 bias_init=_zeros)
        hidden = conv(self.hidden_size, name="conv_0")(features.astype(jnp.float32))
        hidden = nn.Dropout(self.dropout_rate)(hidden, deterministic=deterministic)
        hidden = nn.leaky_relu(hidden, LEAKY_SLOPE)
        hidden = conv(self.output_size, name="conv_1")(hidden)
        hidden = nn.Dropout(self.dropout_rate)(hidden, deterministic=deterministic)
        hidden = nn.leaky_relu(hidden, LEAKY_SLOPE)
        return nn.Dense(self.output_size, kernel_init=_xavier_normal, bias_init=_zeros, name="out_net")(hidden)


class MotionEncoderBiGRUCo(nn.Module):
    """movements [B, S, I], steps [B] (valid movement steps) → motion embeddings [B, output_size]."""

    hidden_size: int
    output_size: int

    @nn.compact
    def __call__(self, movements: jax.Array, steps: jax.Array) -> jax.Array:
        chex.assert_rank(movements, 3)
        embedded = nn.Dense(self.hidden_size, kernel_init=_xavier_normal, bias_init=_zeros, name="input_emb")(
            movements.astype(jnp.float32))
        final_states = BidirectionalGRU(self.hidden_size, name="gru")(embedded, steps)
        return CoEmbeddingHead(self.hidden_size, self.output_size, name="output_net")(final_states)


class TextEncoderBiGRUCo(nn.Module):
    """word_embs [B, L, W], pos_onehot [B, L, P], sent_lens [B] → text embeddings [B, output_size]."""

    word_size: int
    hidden_size: int
    output_size: int

    @nn.compact
    def __call__(self, word_embs: jax.Array, pos_onehot: jax.Array, sent_lens: jax.Array) -> jax.Array:
        chex.assert_rank([word_embs, pos_onehot], 3)
        pos_embs = nn.Dense(self.word_size, kernel_init=_xavier_normal, bias_init=_zeros, name="pos_emb")(
            pos_onehot.astype(jnp.float32))
        inputs = word_embs.astype(jnp.float32) + pos_embs
        embedded = nn.Dense(self.hidden_size, kernel_init=_xavier_normal, bias_init=_zeros, name="input_emb")(
            inputs)
        final_states = BidirectionalGRU(self.hidden_size, name="gru")(embedded, sent_lens)
        return CoEmbeddingHead(self.hidden_size, self.output_size, name="output_net")(final_states)


def build_modules(config: EvaluatorConfig) -> dict[str, nn.Module]:
    """The three modules of `config`, keyed "text_encoder", "motion_encoder", "movement_encoder"."""
    return {
        "text_encoder": TextEncoderBiGRUCo(word_size=config.dim_word, hidden_size=config.dim_text_hidden,
                                           output_size=config.dim_coemb_hidden),
        "motion_encoder": MotionEncoderBiGRUCo(hidden_size=config.dim_motion_hidden,
                                               output_size=config.dim_coemb_hidden),
        "movement_encoder": MovementConvEncoder(hidden_size=config.dim_movement_enc_hidden,
                                                output_size=config.dim_movement_latent),
    }


def _dummy_inputs(config: EvaluatorConfig) -> dict[str, tuple]:
    """Smallest inputs that make each module create all its parameters."""
    frames = 2 * DOWNSAMPLING
    return {
        "text_encoder": (jnp.zeros((1, config.text_steps, config.dim_word)),
                         jnp.zeros((1, config.text_steps, config.dim_pos_ohot)), jnp.ones((1,), jnp.int32)),
        "motion_encoder": (jnp.zeros((1, frames // DOWNSAMPLING, config.dim_movement_latent)),
                           jnp.ones((1,), jnp.int32)),
        "movement_encoder": (jnp.zeros((1, frames, config.motion_input_dim)),),
    }


def parameter_shapes(config: EvaluatorConfig) -> dict[str, Any]:
    """The parameter tree of `config` as jax.ShapeDtypeStruct leaves (traced, nothing is computed)."""
    modules = build_modules(config)
    inputs = _dummy_inputs(config)
    return {name: jax.eval_shape(module.init, jax.random.key(0), *inputs[name])["params"]
            for name, module in modules.items()}


def _initial_value_kind(path: tuple[str, ...], shape: tuple[int, ...]) -> tuple[str, float]:
    """(distribution, scale) of the reference initialisation of the parameter at `path`."""
    if "gru" in path:
        if path[-1] == "initial_hidden":
            return "normal", 1.0
        return "uniform", 1.0 / float(np.sqrt(shape[-1]))
    if path[-1] == "scale":  # LayerNorm
        return "ones", 1.0
    if path[-1] == "bias":
        return "zeros", 0.0
    receptive_field = int(np.prod(shape[:-2])) if len(shape) > 2 else 1
    fan_in, fan_out = shape[-2] * receptive_field, shape[-1] * receptive_field
    return "normal", float(np.sqrt(2.0 / (fan_in + fan_out)))  # Xavier normal


@functools.partial(jax.jit, static_argnums=0)
def init_evaluator(config: EvaluatorConfig, rng: jax.Array) -> dict[str, Any]:
    """Fresh parameters {"text_encoder", "motion_encoder", "movement_encoder"} with the reference init.

    Xavier-normal linear/conv kernels, zero biases, LayerNorm scale 1, GRU weights uniform in ±1/sqrt(H),
    initial GRU states standard normal: the distributions of the modules' own initialisers, drawn from two flat
    random blocks (one normal, one uniform) so that compiling this function stays cheap.
    """
    shapes = parameter_shapes(config)
    leaves_with_paths, treedef = jax.tree_util.tree_flatten_with_path(shapes)
    kinds = []
    sizes = {"normal": 0, "uniform": 0}
    for key_path, leaf in leaves_with_paths:
        path = tuple(getattr(key, "key", str(key)) for key in key_path)
        kind, scale = _initial_value_kind(path, tuple(leaf.shape))
        kinds.append((kind, scale, tuple(leaf.shape), sizes.get(kind, 0)))
        if kind in sizes:
            sizes[kind] += int(np.prod(leaf.shape))
    normal_rng, uniform_rng = jax.random.split(rng)
    blocks = {"normal": jax.random.normal(normal_rng, (sizes["normal"],), jnp.float32),
              "uniform": jax.random.uniform(uniform_rng, (sizes["uniform"],), jnp.float32, -1.0, 1.0)}
    values = []
    for kind, scale, shape, offset in kinds:
        if kind == "ones":
            values.append(jnp.ones(shape, jnp.float32))
        elif kind == "zeros":
            values.append(jnp.zeros(shape, jnp.float32))
        else:
            size = int(np.prod(shape))
            values.append(scale * blocks[kind][offset:offset + size].reshape(shape))
    return jax.tree_util.tree_unflatten(treedef, values)


def _is_concrete(value) -> bool:
    return not isinstance(value, jax.core.Tracer)


@functools.partial(jax.jit, static_argnums=(0, 4))
def _embed_motions(config, params, motions, lengths, deterministic, dropout_rng):
    modules = build_modules(config)
    frames = motions.shape[1]
    lengths = lengths.astype(jnp.int32)
    # Frames past each length are zeroed: the reference pipelines pad with zeros (in evaluator normalisation)
    # and the conv receptive field of the last valid steps reaches a few padded frames.
    valid = jnp.arange(frames)[None, :] < lengths[:, None]
    features = jnp.where(valid[..., None], motions[..., :config.motion_input_dim].astype(jnp.float32), 0.0)
    rngs = None if deterministic else {"dropout": dropout_rng}
    movements = modules["movement_encoder"].apply(
        {"params": params["movement_encoder"]}, features, deterministic=deterministic, rngs=rngs)
    steps = jnp.minimum(lengths // config.unit_length, movements.shape[1])
    return modules["motion_encoder"].apply({"params": params["motion_encoder"]}, movements, steps)


def embed_motions(config: EvaluatorConfig, params: Mapping[str, Any], motions: jax.Array, lengths: jax.Array,
                  *, deterministic: bool = True, dropout_rng: Optional[jax.Array] = None) -> jax.Array:
    """Motion embeddings [B, dim_coemb_hidden] of motions [B, T, dim_pose] (evaluator normalisation).

    lengths [B]: valid frames per motion (the motion encoder runs length // unit_length steps, as the
    reference does). Frames past a length are treated as zeros. The last 4 channels (foot contacts) are
    ignored. `deterministic=False` turns the movement encoder's dropout on and needs `dropout_rng`.
    Jit-compiled (config and deterministic static); can be called inside other jitted functions.

    Reference quirk, kept: the conv receptive field of the last motion-encoder step reaches frame
    4 * (length // 4) + 2, past the motion. With at least 3 zero frames after a motion the result no longer
    depends on T, but it can differ slightly from the same motion cut exactly at its length (where the convs
    pad at the array's edge instead, which skips the first conv's bias). The official pipelines zero-pad every
    motion to 196 frames; pad the same way to reproduce their numbers.
    """
    motions = jnp.asarray(motions)
    lengths = jnp.asarray(lengths)
    chex.assert_rank(motions, 3)
    batch, frames, channels = motions.shape
    if channels != config.dim_pose:
        raise T2LMError(f"evaluator: motions have {channels} channels, the config expects dim_pose="
                        f"{config.dim_pose}")
    chex.assert_shape(lengths, (batch,))
    if _is_concrete(lengths):
        lengths_host = np.asarray(lengths)
        if lengths_host.size and (lengths_host.min() < config.unit_length or lengths_host.max() > frames):
            raise T2LMError(f"evaluator: motion lengths must lie in [{config.unit_length}, {frames}] frames, got "
                            f"{lengths_host.tolist()}")
    if not deterministic and dropout_rng is None:
        raise T2LMError("evaluator: deterministic=False (dropout on) needs a dropout_rng")
    return _embed_motions(config, params, motions, lengths, bool(deterministic), dropout_rng)


@functools.partial(jax.jit, static_argnums=0)
def _embed_texts(config, params, word_embs, pos_onehot, sent_lens):
    module = build_modules(config)["text_encoder"]
    return module.apply({"params": params["text_encoder"]}, word_embs, pos_onehot, sent_lens.astype(jnp.int32))


def embed_texts(config: EvaluatorConfig, params: Mapping[str, Any], word_embs: jax.Array, pos_onehot: jax.Array,
                sent_lens: jax.Array) -> jax.Array:
    """Text embeddings [B, dim_coemb_hidden].

    word_embs [B, L, dim_word], pos_onehot [B, L, dim_pos_ohot] (as built by
    `t2lm_jax.evaluator.word_vectors.WordVectorizer.encode_captions`, L = max_text_len + 2 officially), sent_lens [B]:
    valid steps including sos/eos (1..L). Jit-compiled; can be called inside other jitted functions.
    """
    word_embs, pos_onehot, sent_lens = jnp.asarray(word_embs), jnp.asarray(pos_onehot), jnp.asarray(sent_lens)
    chex.assert_rank(word_embs, 3)
    batch, steps, word_size = word_embs.shape
    if word_size != config.dim_word or pos_onehot.shape[-1] != config.dim_pos_ohot:
        raise T2LMError(f"evaluator: word vectors of size {word_size} and POS one-hots of size "
                        f"{pos_onehot.shape[-1]}; the config expects dim_word={config.dim_word} and "
                        f"dim_pos_ohot={config.dim_pos_ohot}")
    chex.assert_shape(pos_onehot, (batch, steps, config.dim_pos_ohot))
    chex.assert_shape(sent_lens, (batch,))
    if _is_concrete(sent_lens):
        lens_host = np.asarray(sent_lens)
        if lens_host.size and (lens_host.min() < 1 or lens_host.max() > steps):
            raise T2LMError(f"evaluator: sentence lengths must lie in [1, {steps}] steps, got {lens_host.tolist()}")
    return _embed_texts(config, params, word_embs, pos_onehot, sent_lens)
