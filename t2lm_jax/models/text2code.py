"""The text-and-length conditioned code predictor of T2LM (H1 + causal H2), as a Flax linen module.

H1 (bidirectional): the sequence [Dense(text embedding), length embedding(Tz), PE1_0 .. PE1_{T-1}] with a key
padding mask (PE1 positions t >= Tz are padding) runs through a Transformer; the first two outputs are dropped,
leaving Tz conditioning vectors cond [B, T, W] (rows t >= Tz are zeros and masked).

With `text_tokens = L > 0` the sequence starts with the first L token states of the frozen text backbone
(LayerNorm → Dense → + a learned position per token; padding tokens masked) before the pooled embedding:
[tokens_0 .. tokens_{L-1}, Dense(text embedding), length, PE1...], and the first L + 2 outputs are dropped.
A pooled sentence embedding puts "waves the left hand" and "waves the right hand" at cosine 0.98; the token
states of "left" and "right" differ outright, and H1 attends to them. L = 0 is the paper's design.

H2 (causal): the input of code step t is Dense(concat(cond_t, e_t)) + PE2_t, where e_0 is a learned start vector
and e_t (t > 0) is the SUM of the K book embeddings of the codes of step t-1 (one table per book). K output heads
give logits [B, T, K, C]; the logits of step t predict codes[:, t].

Shapes: text (a `TextFeatures`: embedding [B, text_dim], tokens [B, L, token_dim], token_mask [B, L] bool; or
just the embedding array when text_tokens = 0), lengths [B] int (Tz, code steps, 1..max_code_len), codes [B, T, K] int32
with T <= max_code_len, step masks [B, T] bool (True = real step t < Tz). "prev_codes" of step t are the codes of
step t-1 (`shift_codes`); at position 0 they are ignored and the start vector is used instead.

Training: corrupt the H2 inputs with `corrupt_codes`, keep the clean codes as targets:

    inputs = corrupt_codes(codes, rng, prob, config.codebook_size, mask)
    logits = model.apply(params, text, lengths, inputs, deterministic=False, rngs={"dropout": key})
    loss, metrics = text2code_loss(logits, codes, mask)

Sampling: `condition` once, then `h2_step` per position with an explicit KV cache (`init_h2_cache`), or
`h2_prefill` for a known prefix; cached decoding gives the teacher-forced logits.
"""

from __future__ import annotations

import dataclasses
from typing import Any, Mapping

import chex
import flax.linen as nn
import jax
import jax.numpy as jnp
import optax

from t2lm_jax.models.config_rules import assert_valid
from t2lm_jax.models.configs import config_from_mapping, fields_from_mapping
from t2lm_jax.models.transformer import (
    Cache,
    Transformer,
    TransformerConfig,
    init_cache,
)
from t2lm_jax.text.features import TextFeatures

__all__ = [
    "Text2Code",
    "Text2CodeConfig",
    "TextFeatures",
    "stack_config",
    "text2code_config",
    "init_text2code",
    "as_text_features",
    "dummy_text",
    "step_mask",
    "shift_codes",
    "condition",
    "h2_prefill",
    "h2_step",
    "init_h2_cache",
    "corrupt_codes",
    "text2code_loss",
]

_INIT_STDDEV = 0.02  # same as the transformer: N(0, 0.02) weights and embeddings, zero biases


@dataclasses.dataclass(frozen=True)
class Text2CodeConfig:
    """Hyper-parameters of the code predictor (frozen, hashable).

    text_dim: size of the frozen text embedding (384 for MiniLM). width: W, model size of H1 and H2.
    num_books: K codebooks; codebook_size: C entries each. max_code_len: the largest Tz (196 frames / 4 = 49);
    sizes the length table and PE1/PE2. h1: bidirectional TransformerConfig (causal=False). h2: causal
    TransformerConfig (causal=True), its max_len is the default KV-cache length. dropout: rate on the H1 and H2
    input sequences (the transformers have their own rate). text_tokens: L, how many token states of the
    frozen backbone H1 attends to (0: the pooled embedding only, the paper's design); token_dim: their size
    (0: text_dim). With L > 0, h1.max_len must hold L + 2 + max_code_len positions.
    """

    text_dim: int = 384
    width: int = 512
    num_books: int = 2
    codebook_size: int = 256
    max_code_len: int = 49
    h1: TransformerConfig = TransformerConfig(causal=False, max_len=51)
    h2: TransformerConfig = TransformerConfig(causal=True, max_len=49)
    dropout: float = 0.1
    text_tokens: int = 0
    token_dim: int = 0

    @property
    def token_width(self) -> int:
        """Size of one token state (token_dim, or text_dim when token_dim is 0)."""
        return self.token_dim or self.text_dim

    @property
    def h1_prefix(self) -> int:
        """H1 positions before the first PE1 position: the token states, the text and the length tokens."""
        return self.text_tokens + 2

    def __post_init__(self):  # values from a user are refused by models.configs.fields_from_mapping
        assert_valid(self)

    @classmethod
    def from_mapping(cls, mapping: Mapping[str, Any]) -> "Text2CodeConfig":
        """Builds a config from a dict / ml_collections ConfigDict (h1, h2 as nested mappings); unknown keys are
        an error."""
        return cls(**fields_from_mapping(cls, mapping, "text2code"))  # builds the nested h1, h2 too


# Keys of a text-to-code config's `model` section (t2lm_jax/configs/t2m.py) that are no TransformerConfig
# fields: the depth of each stack and the dropout rate on their input sequences.
_NOT_STACK_FIELDS = ("h1_layers", "h2_layers", "input_dropout")


def stack_config(section: Mapping[str, Any], *, num_layers: int, causal: bool, max_len: int) -> TransformerConfig:
    """H1's or H2's TransformerConfig of a text-to-code `model` section (t2lm_jax/configs/t2m.py): its width,
    num_heads, mlp_dim and dropout, with `num_layers` blocks, `causal` and `max_len` positions."""
    return config_from_mapping(TransformerConfig, section, "text2code stack", exclude=_NOT_STACK_FIELDS,
                               num_layers=num_layers, causal=causal, max_len=max_len)


def text2code_config(section: Mapping[str, Any], *, text_dim: int, num_books: int, codebook_size: int,
                     max_code_len: int, text_tokens: int = 0, token_dim: int = 0) -> Text2CodeConfig:
    """The Text2CodeConfig of a text-to-code config's `model` section (t2lm_jax/configs/t2m.py: width; h1_layers,
    h2_layers, num_heads, mlp_dim and dropout of the stacks; input_dropout of their input sequences).

    The other fields come from elsewhere: text_dim (token_dim of its text_tokens token states) from the text
    backbone, num_books and codebook_size from the VQ-VAE, max_code_len from the longest training window. H1
    holds text_tokens + 2 + max_code_len positions, H2 max_code_len.
    """
    if hasattr(section, "to_dict"):
        section = section.to_dict()
    h1 = stack_config(section, num_layers=section["h1_layers"], causal=False,
                      max_len=text_tokens + 2 + max_code_len)
    h2 = stack_config(section, num_layers=section["h2_layers"], causal=True, max_len=max_code_len)
    return config_from_mapping(
        Text2CodeConfig, {"width": section["width"], "dropout": section["input_dropout"]}, "text2code",
        text_dim=int(text_dim), num_books=num_books, codebook_size=codebook_size, max_code_len=max_code_len,
        h1=h1, h2=h2, text_tokens=text_tokens, token_dim=int(token_dim) if text_tokens else 0)


# ----------------------------------------------------------------------------- helpers

def step_mask(lengths: jax.Array, num_steps: int) -> jax.Array:
    """[B, num_steps] bool, True where step t < lengths[b]."""
    lengths = jnp.asarray(lengths, jnp.int32)
    chex.assert_rank(lengths, 1)
    return jnp.arange(num_steps)[None, :] < lengths[:, None]


def shift_codes(codes: jax.Array) -> jax.Array:
    """codes [B, T, K] → prev_codes [B, T, K]: row t holds codes[:, t-1]; row 0 is zeros (replaced by the start
    vector inside the model)."""
    chex.assert_rank(codes, 3)
    return jnp.pad(codes[:, :-1], ((0, 0), (1, 0), (0, 0)))


def _normal():
    return nn.initializers.normal(stddev=_INIT_STDDEV)


# ----------------------------------------------------------------------------- module

class Text2Code(nn.Module):
    """H1 (text + length → Tz conditioning vectors) and causal H2 (conditioning + previous codes → logits).

    Parameters: text_proj (Dense text_dim→W), with text_tokens > 0 token_norm (LayerNorm), token_proj (Dense
    token_dim→W) and token_pe [text_tokens, W]; length_embedding [max_code_len, W] (row Tz-1), pe1/pe2
    [max_code_len, W], h1/h2 (Transformer), code_embedding [K, C, W], start [W], h2_in (Dense 2W→W),
    heads (kernel [W, K, C], bias [K, C]).
    """

    config: Text2CodeConfig

    def setup(self):
        cfg = self.config
        dense = dict(param_dtype=jnp.float32, kernel_init=_normal(), bias_init=nn.initializers.zeros)
        self.text_proj = nn.Dense(cfg.width, **dense)
        if cfg.text_tokens:
            self.token_norm = nn.LayerNorm(param_dtype=jnp.float32)
            self.token_proj = nn.Dense(cfg.width, **dense)
            self.token_pe = self.param("token_pe", _normal(), (cfg.text_tokens, cfg.width))
        self.length_embedding = self.param("length_embedding", _normal(), (cfg.max_code_len, cfg.width))
        self.pe1 = self.param("pe1", _normal(), (cfg.max_code_len, cfg.width))
        self.h1 = Transformer(cfg.h1)
        self.code_embedding = self.param("code_embedding", _normal(),
                                         (cfg.num_books, cfg.codebook_size, cfg.width))
        self.start = self.param("start", _normal(), (cfg.width,))
        self.h2_in = nn.Dense(cfg.width, **dense)
        self.pe2 = self.param("pe2", _normal(), (cfg.max_code_len, cfg.width))
        self.h2 = Transformer(cfg.h2)
        self.heads = nn.DenseGeneral((cfg.num_books, cfg.codebook_size), **dense)
        self.input_dropout = nn.Dropout(cfg.dropout)

    # --- H1

    def _check_steps(self, num_steps: int):
        assert 1 <= num_steps <= self.config.max_code_len, (
            f"text2code: {num_steps} code steps is outside 1..max_code_len={self.config.max_code_len}")

    def h1_inputs(self, text, lengths: jax.Array, num_steps: int):
        """The H1 sequence [B, P + T, W] = [token states (text_tokens of them), Dense(embedding),
        length_embedding[Tz-1], pe1[0..T-1]] and its key mask [B, P + T] (padding tokens and PE1 positions
        t >= Tz False); P = h1_prefix."""
        cfg = self.config
        self._check_steps(num_steps)
        text = as_text_features(text, cfg)
        batch = text.embedding.shape[0]
        lengths = jnp.asarray(lengths, jnp.int32)
        chex.assert_shape(lengths, (batch,))
        text_token = self.text_proj(jnp.asarray(text.embedding, jnp.float32))
        length_token = self.length_embedding[jnp.clip(lengths, 1, cfg.max_code_len) - 1]
        positions = jnp.broadcast_to(self.pe1[:num_steps], (batch, num_steps, cfg.width))
        parts = [text_token[:, None], length_token[:, None], positions]
        masks = [jnp.ones((batch, 2), bool), step_mask(lengths, num_steps)]
        if cfg.text_tokens:
            tokens = self.token_proj(self.token_norm(jnp.asarray(text.tokens, jnp.float32))) + self.token_pe
            parts.insert(0, tokens)
            masks.insert(0, jnp.asarray(text.token_mask, bool))
        return jnp.concatenate(parts, axis=1), jnp.concatenate(masks, axis=1)

    def condition(self, text, lengths: jax.Array, num_steps: int | None = None,
                  deterministic: bool = True) -> tuple[jax.Array, jax.Array]:
        """H1: text (TextFeatures or embedding [B, text_dim]), lengths [B] → (cond [B, T, W], mask [B, T]);
        T = num_steps (default max_code_len). Rows t >= Tz are zeros."""
        num_steps = self.config.max_code_len if num_steps is None else num_steps
        sequence, mask = self.h1_inputs(text, lengths, num_steps)
        sequence = self.input_dropout(sequence, deterministic=deterministic)
        outputs = self.h1(sequence, mask, deterministic=deterministic)
        prefix = self.config.h1_prefix
        step_valid = mask[:, prefix:]
        cond = jnp.where(step_valid[..., None], outputs[:, prefix:], 0.0)
        chex.assert_shape(cond, (sequence.shape[0], num_steps, self.config.width))
        return cond, step_valid

    # --- H2

    def _code_input(self, prev_codes: jax.Array, is_start: jax.Array) -> jax.Array:
        """prev_codes [..., K] → sum of the K book embeddings [..., W]; the start vector where is_start."""
        cfg = self.config
        chex.assert_axis_dimension(prev_codes, -1, cfg.num_books)
        codes = jnp.clip(jnp.asarray(prev_codes, jnp.int32), 0, cfg.codebook_size - 1)  # padding may hold junk
        embedded = sum(self.code_embedding[k][codes[..., k]] for k in range(cfg.num_books))
        return jnp.where(is_start[..., None], self.start, embedded)

    def h2_inputs(self, cond: jax.Array, prev_codes: jax.Array, positions: jax.Array) -> jax.Array:
        """Dense(concat(cond, code input)) + pe2[positions]; cond [..., W], prev_codes [..., K], positions
        broadcastable to cond[..., 0] (the start vector replaces the codes at position 0)."""
        positions = jnp.clip(jnp.asarray(positions, jnp.int32), 0, self.config.max_code_len - 1)
        positions = jnp.broadcast_to(positions, cond.shape[:-1])
        code_input = self._code_input(prev_codes, positions == 0)
        combined = self.h2_in(jnp.concatenate([cond.astype(jnp.float32), code_input], axis=-1))
        return combined + self.pe2[positions]

    def _logits(self, hidden: jax.Array) -> jax.Array:
        return self.heads(hidden.astype(jnp.float32))

    def __call__(self, text, lengths: jax.Array, codes: jax.Array,
                 deterministic: bool = True) -> jax.Array:
        """Teacher forcing: codes [B, T, K] (the H2 inputs; pass corrupted codes here when training) →
        logits [B, T, K, C]; logits of step t see codes of steps < t only. Padding steps t >= Tz are masked
        (their logits are finite but meaningless). Dropout needs the 'dropout' rng when not deterministic."""
        cfg = self.config
        chex.assert_rank(codes, 3)
        batch, num_steps, _ = codes.shape
        chex.assert_shape(codes, (batch, num_steps, cfg.num_books))
        cond, mask = self.condition(text, lengths, num_steps, deterministic)
        prev_codes = jnp.where(mask[..., None], codes, 0)  # junk in padding steps never reaches the model
        inputs = self.h2_inputs(cond, shift_codes(prev_codes), jnp.arange(num_steps)[None, :])
        inputs = self.input_dropout(inputs, deterministic=deterministic)
        logits = self._logits(self.h2(inputs, mask, deterministic=deterministic))
        chex.assert_shape(logits, (batch, num_steps, cfg.num_books, cfg.codebook_size))
        return logits

    def h2_prefill(self, cond: jax.Array, prev_codes: jax.Array, mask: jax.Array | None = None,
                   max_len: int | None = None) -> tuple[jax.Array, Cache]:
        """Runs steps 0..P-1 of H2 at once (deterministic). cond [B, P, W], prev_codes [B, P, K] (row t = codes
        of step t-1, row 0 ignored; see `shift_codes`), mask [B, P] (None = all real) → (logits [B, P, K, C],
        cache of max_len slots, default h2.max_len). Continue with `h2_step` at position P."""
        chex.assert_rank([cond, prev_codes], 3)
        num_steps = cond.shape[1]
        self._check_steps(num_steps)
        chex.assert_shape(prev_codes, (cond.shape[0], num_steps, self.config.num_books))
        inputs = self.h2_inputs(cond, prev_codes, jnp.arange(num_steps)[None, :])
        hidden, cache = self.h2.prefill(inputs, mask, max_len)
        return self._logits(hidden), cache

    def h2_step(self, cond_t: jax.Array, prev_codes_t: jax.Array, cache: Cache, position,
                mask_t: jax.Array | None = None) -> tuple[jax.Array, Cache]:
        """One cached H2 step (deterministic, fixed shapes: usable in `lax.scan`). cond_t [B, W], prev_codes_t
        [B, K] (codes of step position-1; ignored at position 0), position scalar or [B], mask_t [B] bool
        (whether this step is real; default True) → (logits [B, K, C] predicting the codes of this step,
        new cache)."""
        cfg = self.config
        chex.assert_shape(cond_t, (None, cfg.width))
        chex.assert_shape(prev_codes_t, (cond_t.shape[0], cfg.num_books))
        position = jnp.asarray(position, jnp.int32)
        row_position = jnp.broadcast_to(position, (cond_t.shape[0],))
        inputs = self.h2_inputs(cond_t, prev_codes_t, row_position)
        hidden, cache = self.h2.decode_step(inputs, cache, position, mask_t)
        return self._logits(hidden), cache


# ----------------------------------------------------------------------------- functional wrappers

def as_text_features(text, cfg: Text2CodeConfig) -> TextFeatures:
    """`text` (a TextFeatures, or the embedding array alone for a model without token states) as
    TextFeatures, with its shapes checked against the config."""
    if not isinstance(text, TextFeatures):
        text = TextFeatures(text)
    chex.assert_shape(text.embedding, (None, cfg.text_dim))
    if cfg.text_tokens:
        assert text.tokens is not None and text.token_mask is not None, (
            f"text2code: this model attends to {cfg.text_tokens} token states per sentence; pass TextFeatures "
            "with tokens and token_mask")
        batch = text.embedding.shape[0]
        chex.assert_shape(text.tokens, (batch, cfg.text_tokens, cfg.token_width))
        chex.assert_shape(text.token_mask, (batch, cfg.text_tokens))
    return text


def dummy_text(cfg: Text2CodeConfig, batch: int) -> TextFeatures:
    """Zero text features of the config's shapes (for init and shape inference); one real token per row."""
    if not cfg.text_tokens:
        return TextFeatures(jnp.zeros((batch, cfg.text_dim), jnp.float32))
    mask = jnp.zeros((batch, cfg.text_tokens), bool).at[:, 0].set(True)
    return TextFeatures(jnp.zeros((batch, cfg.text_dim), jnp.float32),
                        jnp.zeros((batch, cfg.text_tokens, cfg.token_width), jnp.float32), mask)


def _as_model(model: Text2Code | Text2CodeConfig) -> Text2Code:
    return model if isinstance(model, Text2Code) else Text2Code(model)


def _as_variables(params) -> dict:
    return params if isinstance(params, Mapping) and set(params) == {"params"} else {"params": params}


def init_text2code(model: Text2Code | Text2CodeConfig, rng: jax.Array, batch: int = 1,
                   num_steps: int | None = None) -> dict:
    """Initial variables {"params": ...} from dummy inputs (all parameters are created)."""
    model = _as_model(model)
    cfg = model.config
    num_steps = cfg.max_code_len if num_steps is None else num_steps
    lengths = jnp.full((batch,), num_steps, jnp.int32)
    codes = jnp.zeros((batch, num_steps, cfg.num_books), jnp.int32)
    return model.init(rng, dummy_text(cfg, batch), lengths, codes)


def condition(model: Text2Code | Text2CodeConfig, params, text, lengths: jax.Array,
              num_steps: int | None = None) -> tuple[jax.Array, jax.Array]:
    """`Text2Code.condition` (deterministic) as a pure function → (cond [B, T, W], mask [B, T])."""
    return _as_model(model).apply(_as_variables(params), text, lengths, num_steps,
                                  method=Text2Code.condition)


def h2_prefill(model: Text2Code | Text2CodeConfig, params, cond: jax.Array, prev_codes: jax.Array,
               mask: jax.Array | None = None, max_len: int | None = None) -> tuple[jax.Array, Cache]:
    """`Text2Code.h2_prefill` as a pure function → (logits [B, P, K, C], cache)."""
    return _as_model(model).apply(_as_variables(params), cond, prev_codes, mask, max_len,
                                  method=Text2Code.h2_prefill)


def h2_step(model: Text2Code | Text2CodeConfig, params, cond_t: jax.Array, prev_codes_t: jax.Array,
            cache: Cache, position, mask_t: jax.Array | None = None) -> tuple[jax.Array, Cache]:
    """`Text2Code.h2_step` as a pure function → (logits [B, K, C], new cache)."""
    return _as_model(model).apply(_as_variables(params), cond_t, prev_codes_t, cache, position, mask_t,
                                  method=Text2Code.h2_step)


def init_h2_cache(model: Text2Code | Text2CodeConfig, batch: int, max_len: int | None = None) -> Cache:
    """An empty H2 KV cache (`transformer.init_cache` of config.h2; S = max_len or h2.max_len)."""
    return init_cache(_as_model(model).config.h2, batch, max_len)


# ----------------------------------------------------------------------------- training pieces

def corrupt_codes(codes: jax.Array, rng: jax.Array, prob, codebook_size: int,
                  mask: jax.Array | None = None) -> jax.Array:
    """T2M-GPT's input corruption: each real code step (mask [B, T] True; None = all) has, with probability
    prob, all its K codes replaced by codes drawn uniformly from [0, codebook_size). Padding steps are returned
    unchanged. codes [B, T, K] int → same shape and dtype. prob may be a traced scalar."""
    chex.assert_rank(codes, 3)
    batch, num_steps, num_books = codes.shape
    valid = jnp.ones((batch, num_steps), bool) if mask is None else jnp.asarray(mask, bool)
    chex.assert_shape(valid, (batch, num_steps))
    pick_key, code_key = jax.random.split(rng)
    replace = (jax.random.uniform(pick_key, (batch, num_steps)) < prob) & valid
    random_codes = jax.random.randint(code_key, codes.shape, 0, codebook_size, dtype=codes.dtype)
    return jnp.where(replace[..., None], random_codes, codes)


def text2code_loss(logits: jax.Array, targets: jax.Array, mask: jax.Array) -> tuple[jax.Array, dict]:
    """Cross-entropy of logits [B, T, K, C] against targets [B, T, K], averaged over real steps (mask [B, T])
    and books. Returns (loss, metrics) with metrics "loss", "accuracy" (argmax, all books) and
    "accuracy_book{k}" per book, "num_steps" (real steps in the batch)."""
    chex.assert_rank(logits, 4)
    batch, num_steps, num_books, _ = logits.shape
    chex.assert_shape(targets, (batch, num_steps, num_books))
    chex.assert_shape(mask, (batch, num_steps))
    weights = mask.astype(jnp.float32)
    count = jnp.maximum(weights.sum(), 1.0)
    losses = optax.softmax_cross_entropy_with_integer_labels(logits.astype(jnp.float32), targets)  # [B, T, K]
    loss = jnp.sum(losses * weights[..., None]) / (count * num_books)
    correct = (jnp.argmax(logits, axis=-1) == targets).astype(jnp.float32)
    book_accuracy = jnp.sum(correct * weights[..., None], axis=(0, 1)) / count  # [K]
    metrics = {"loss": loss, "accuracy": jnp.mean(book_accuracy), "num_steps": weights.sum()}
    for book in range(num_books):
        metrics[f"accuracy_book{book}"] = book_accuracy[book]
    return loss, metrics
