"""Long-term decoding of per-sentence code sequences into one motion (normalised HumanML3D features).

- `concat_decode`: the T2LM way (DESIGN.md, "Long-term"; paper Eq. 6-7): concatenate the code sequences in
  order and decode once. Segment i keeps its length l*Tz_i; boundaries tile the output.
- `independent_decode`: decode each segment on its own, concatenate in motion space (a baseline).
- `blend_decode`: independent decode plus a linear cross-fade of n overlapping frames at each junction.
- `transition_decode`: the paper's ablation: a VQ-VAE trained with random substitution of learned transition
  latents gets those n vectors inserted between consecutive segments, then one decode.
- `streaming_decode`: a generator over an unbounded code stream that decodes fixed-size windows with the
  decoder's receptive-field overlap; its concatenated output equals the full (one-shot) decode.

Codes are int [Tz, K] (no batch axis); features come back as numpy float32 [T, D], T = l*Tz.

Blending caveat: the features are normalised HumanML3D features (root angular velocity, root xz velocity,
root height, local joint positions, 6-D rotations, joint velocities, foot contacts). Mixing them linearly in
feature space is the simple baseline: root velocities are mixed (positions are integrated from them later),
rotations are mixed component-wise (not on the rotation manifold) and contacts become fractional.
"""

from __future__ import annotations

import collections
import dataclasses
import functools
from typing import Iterable, Iterator, Sequence

import flax.linen as nn
import jax
import jax.numpy as jnp
import numpy as np

from t2lm_jax.errors import T2LMError
from t2lm_jax.models.text2code import Text2CodeConfig, condition, h2_step, init_h2_cache
from t2lm_jax.text.features import TextFeatures
from t2lm_jax.models.vqvae import VQVAE, Conv1D, decoder_receptive_field

Segments = list[tuple[int, int]]

# Number of times the streaming window decoder was traced, keyed by (vqvae, codes shape); see
# `streaming_trace_count`. Tracing happens once per compilation of the jitted window decode.
_WINDOW_TRACES: collections.Counter = collections.Counter()


# ----------------------------------------------------------------------------------------------------------
# helpers


def _check_codes(codes, vqvae: VQVAE, what: str) -> np.ndarray:
    """codes as an int32 numpy [Tz, K] array with entries in [0, C); raises T2LMError otherwise."""
    array = np.asarray(codes)
    num_books, codebook_size = vqvae.quantizer.num_books, vqvae.quantizer.codebook_size
    if array.ndim != 2 or array.shape[1] != num_books:
        raise T2LMError(f"{what}: codes must have shape [Tz, {num_books}], got {array.shape}")
    if array.size and not np.issubdtype(array.dtype, np.integer):
        raise T2LMError(f"{what}: codes must be integers, got dtype {array.dtype}")
    if array.size and (array.min() < 0 or array.max() >= codebook_size):
        raise T2LMError(f"{what}: code values must lie in [0, {codebook_size}), got "
                        f"[{array.min()}, {array.max()}]")
    return array.astype(np.int32, copy=False)


def _check_segments(vqvae: VQVAE, code_segments: Sequence) -> list[np.ndarray]:
    segments = [_check_codes(codes, vqvae, f"segment {i}") for i, codes in enumerate(code_segments)]
    if not segments:
        raise T2LMError("long-term decode: need at least one code segment")
    for i, codes in enumerate(segments):
        if codes.shape[0] < 1:
            raise T2LMError(f"segment {i}: needs at least one code step, got 0")
    return segments


@functools.lru_cache(maxsize=None)
def _full_decoder(vqvae: VQVAE):
    """jit(vqvae.decode); compiles once per input length."""
    return jax.jit(vqvae.decode)


def _decode(vqvae: VQVAE, params, extra, codes: np.ndarray) -> np.ndarray:
    """Features [l*Tz, D] (numpy float32) of codes [Tz, K], decoded in one call."""
    features = _full_decoder(vqvae)(params, extra, jnp.asarray(codes)[None])
    return np.asarray(features[0], np.float32)


def _tile(lengths: Sequence[int], overlap: int = 0) -> Segments:
    """(start, end) of consecutive pieces of the given lengths, each starting `overlap` frames before the
    previous one ends."""
    segments, start = [], 0
    for length in lengths:
        segments.append((start, start + length))
        start += length - overlap
    return segments


# ----------------------------------------------------------------------------------------------------------
# whole-stream decodes


def concat_decode(vqvae: VQVAE, params, extra, code_segments: Sequence) -> tuple[np.ndarray, Segments]:
    """T2LM long-term decode: concatenate the segments' codes [Tz_i, K] in order and decode once.

    Returns (features [sum_i l*Tz_i, D], segments): segment i covers frames [start_i, end_i) with
    end_i - start_i = l*Tz_i; the segments tile the output without overlap. Junction frames mix both
    neighbours' codes through the decoder's receptive field (that is the point of decoding once).
    """
    segments = _check_segments(vqvae, code_segments)
    features = _decode(vqvae, params, extra, np.concatenate(segments, axis=0))
    frames = vqvae.model.frames_per_code
    return features, _tile([frames * len(codes) for codes in segments])


def independent_decode(vqvae: VQVAE, params, extra, code_segments: Sequence) -> tuple[np.ndarray, Segments]:
    """Decode each segment [Tz_i, K] separately (zero padding at both of its ends), concatenate the frames.

    Same length and (start, end) boundaries as `concat_decode`; one compilation per distinct segment length.
    """
    segments = _check_segments(vqvae, code_segments)
    pieces = [_decode(vqvae, params, extra, codes) for codes in segments]
    return np.concatenate(pieces, axis=0), _tile([len(piece) for piece in pieces])


def crossfade_weights(blend_frames: int) -> np.ndarray:
    """Weights w_m = (m + 1) / (n + 1), m < n, of the incoming segment over an n-frame cross-fade.

    Strictly between 0 and 1, linear, symmetric (w_m + w_{n-1-m} = 1).
    """
    return (np.arange(blend_frames, dtype=np.float64) + 1.0) / (blend_frames + 1.0)


def blend_decode(vqvae: VQVAE, params, extra, code_segments: Sequence,
                 blend_frames: int = 8) -> tuple[np.ndarray, Segments]:
    """Independent decodes joined by a linear cross-fade of n = `blend_frames` frames at each junction.

    Segment i+1 is laid over the last n frames of segment i: in the overlap, frame m (m < n) is
    (1 - w_m) * tail_i[m] + w_m * head_{i+1}[m] with w_m from `crossfade_weights`. The motion therefore gets
    SHORTER by n frames per junction: total = sum_i L_i - n * (S - 1), L_i = l*Tz_i. Returned segments are
    the (start, end) frames of each segment's full decode in the output: they overlap by n frames, and
    [start_{i+1}, end_i) is the cross-fade between segments i and i+1. Needs L_i >= n at the ends and
    L_i >= 2n for interior segments (cross-fades never overlap each other). n = 0 is `independent_decode`.
    Mixing happens in normalised feature space (see the module docstring).
    """
    segments = _check_segments(vqvae, code_segments)
    if not isinstance(blend_frames, (int, np.integer)) or blend_frames < 0:
        raise T2LMError(f"blend_decode: blend_frames must be a non-negative integer, got {blend_frames!r}")
    blend_frames = int(blend_frames)
    pieces = [_decode(vqvae, params, extra, codes) for codes in segments]
    for i, piece in enumerate(pieces):
        ends = (i > 0) + (i < len(pieces) - 1)
        if len(piece) < ends * blend_frames:
            raise T2LMError(f"blend_decode: segment {i} has {len(piece)} frames, fewer than the "
                            f"{ends} x {blend_frames} frames of its cross-fade(s)")
    weights = crossfade_weights(blend_frames)[:, None]
    out = [pieces[0]]
    for piece in pieces[1:]:
        if blend_frames:
            tail = out[-1][-blend_frames:]
            mixed = ((1.0 - weights) * tail + weights * piece[:blend_frames]).astype(np.float32)
            out[-1] = out[-1][:-blend_frames]
            out.append(mixed)
        out.append(piece[blend_frames:])
    return np.concatenate(out, axis=0), _tile([len(piece) for piece in pieces], blend_frames)


# ----------------------------------------------------------------------------------------------------------
# streaming decode


def _window_decoder(vqvae: VQVAE):
    """The jitted decode of one window: (params, extra, codes [1, W, K], valid_codes) -> features [1, l*W, D].

    Codes at positions >= valid_codes are padding: the input of every Conv1D of the decoder is zeroed from
    the corresponding position on, so the first valid_codes code steps decode exactly as a sequence that ends
    there (the decoder's own zero padding). valid_codes is traced: one compilation per window size W.
    """
    return _window_decoder_cached(vqvae)


@functools.lru_cache(maxsize=None)
def _window_decoder_cached(vqvae: VQVAE):
    def decode(params, extra, codes, valid_codes):
        _WINDOW_TRACES[(vqvae, tuple(codes.shape))] += 1
        window = codes.shape[1]

        def zero_padding_positions(next_fun, args, kwargs, context):
            if isinstance(context.module, Conv1D) and context.method_name == "__call__":
                (inputs,) = args
                length = inputs.shape[1]
                if length % window:
                    raise T2LMError(f"streaming decode: decoder layer length {length} is not a multiple of "
                                    f"the window {window}")
                keep = jnp.arange(length) < valid_codes * (length // window)
                args = (jnp.where(keep[None, :, None], inputs, jnp.zeros((), inputs.dtype)),)
            return next_fun(*args, **kwargs)

        with nn.intercept_methods(zero_padding_positions):
            return vqvae.decode(params, extra, codes)

    return jax.jit(decode)


def streaming_trace_count(vqvae: VQVAE, window_codes: int) -> int:
    """How many times the streaming window decode of `vqvae` was traced (compiled) for windows of
    `window_codes` code steps in this process."""
    shape = (1, window_codes, vqvae.quantizer.num_books)
    return _WINDOW_TRACES[(vqvae, shape)]


def streaming_window_codes(vqvae: VQVAE, chunk_codes: int) -> int:
    """Window size W = chunk_codes + 2 r in code steps, r = decoder_receptive_field(vqvae.model)."""
    return chunk_codes + 2 * decoder_receptive_field(vqvae.model)


def _code_chunks(codes, vqvae: VQVAE) -> Iterator[np.ndarray]:
    if hasattr(codes, "shape") and hasattr(codes, "dtype"):  # one array [T, K]
        yield _check_codes(codes, vqvae, "streaming decode")
        return
    for index, chunk in enumerate(codes):
        yield _check_codes(chunk, vqvae, f"streaming decode, chunk {index}")


def streaming_decode(vqvae: VQVAE, params, extra, codes: np.ndarray | jax.Array | Iterable,
                     chunk_codes: int = 64, *, stats: dict | None = None) -> Iterator[np.ndarray]:
    """Yields consecutive feature chunks [frames, D] (numpy float32) of a code stream; their concatenation
    equals `VQVAE.decode` of the whole stream (up to float rounding of the different conv sizes).

    codes: one int array [T, K], or an iterable of int arrays [t_i, K] of any sizes (t_i = 0 allowed),
    consumed lazily. Every decode is one window of W = chunk_codes + 2r code steps (r =
    `decoder_receptive_field`), through a single jitted function (one compilation per W; device memory flat
    in the stream length). With `emitted` code steps output so far, the next window starts at
    s = max(0, emitted - r), so every emitted code step sees r steps of left context or the stream start:
      - while more than s + W codes are known to exist, decode codes [s, s + W) and emit code steps
        [emitted, s + W - r) (full right context): C + r steps for the first window, C after;
      - once the stream has ended with N <= s + W codes, decode [s, N) padded to W — the padding positions
        zeroed before every decoder conv, which reproduces the full decode's zero padding at the end — and
        emit [emitted, N).
    The stream start needs no special case: the first window starts at code 0, like the full decode.
    The code buffer holds at most W + (largest input chunk) steps. `stats`, if given, receives
    window_codes, windows (decode calls), max_buffer_codes and codes (stream length).
    """
    if not isinstance(chunk_codes, (int, np.integer)) or chunk_codes < 1:
        raise T2LMError(f"streaming decode: chunk_codes must be a positive integer, got {chunk_codes!r}")
    radius = decoder_receptive_field(vqvae.model)
    window = int(chunk_codes) + 2 * radius
    num_books = vqvae.quantizer.num_books
    frames_per_code = vqvae.model.frames_per_code
    decode = _window_decoder(vqvae)
    chunks = _code_chunks(codes, vqvae)

    buffer = np.zeros((0, num_books), np.int32)  # code steps [base, base + len(buffer))
    base = emitted = windows = max_buffer = 0
    exhausted = False
    if stats is not None:
        stats.update(window_codes=window, windows=0, max_buffer_codes=0, codes=0)

    def run_window(start: int, stop: int) -> np.ndarray:
        nonlocal windows
        window_codes = buffer[start - base:stop - base]
        valid = len(window_codes)
        if valid < window:
            window_codes = np.concatenate(
                [window_codes, np.zeros((window - valid, num_books), np.int32)], axis=0)
        features = decode(params, extra, jnp.asarray(window_codes)[None], jnp.asarray(valid, jnp.int32))
        windows += 1
        return features[0]

    while True:
        start = max(0, emitted - radius)
        # Pull until we know whether more than start + W codes exist.
        while not exhausted and base + len(buffer) <= start + window:
            try:
                chunk = next(chunks)
            except StopIteration:
                exhausted = True
                break
            if len(chunk):
                buffer = np.concatenate([buffer, chunk], axis=0) if len(buffer) else chunk
                max_buffer = max(max_buffer, len(buffer))
        total = base + len(buffer)
        if base + len(buffer) > start + window:  # a full window with right context beyond it
            stop, emit_stop = start + window, start + window - radius
        elif emitted < total:  # the stream has ended: last (padded) window
            stop, emit_stop = total, total
        else:
            break
        features = run_window(start, stop)
        out = features[(emitted - start) * frames_per_code:(emit_stop - start) * frames_per_code]
        emitted = emit_stop
        # Keep only what the next window can read: codes from emitted - r on.
        drop = max(0, emitted - radius - base)
        buffer, base = buffer[drop:], base + drop
        if stats is not None:
            stats.update(windows=windows, max_buffer_codes=max_buffer, codes=total)
        yield np.asarray(out, np.float32)
        if exhausted and emitted >= base + len(buffer):
            break
    if stats is not None:
        stats.update(windows=windows, max_buffer_codes=max_buffer, codes=base + len(buffer))


# ----------------------------------------------------------------------------------------------------------
# code sampler (H1 once, then cached H2 steps in lax.scan)

# Number of times the jitted sampler was traced, keyed by (text2code config, sampling config, num_steps); see
# `sampler_trace_count`.
_SAMPLER_TRACES: collections.Counter = collections.Counter()

_BUCKET = 8  # code-step buckets: max(lengths) rounded up to a multiple of this, capped at max_code_len


@dataclasses.dataclass(frozen=True)
class SamplingConfig:
    """How codes are drawn from the per-book logits (frozen, hashable: a static jit argument).

    method: "greedy" (argmax; temperature / top_k / top_p ignored) or "sample" (categorical draw).
    temperature: logits are divided by it before filtering (> 0). top_k: keep the k largest logits per book
    (0 = off). top_p: nucleus filter, keep the smallest set of largest-probability codes whose cumulative
    probability is >= top_p, at least one (1.0 = off). Order: temperature, top-k, top-p, draw.
    """

    method: str = "sample"
    temperature: float = 1.0
    top_k: int = 0
    top_p: float = 1.0

    def __post_init__(self):
        if self.method not in ("greedy", "sample"):
            raise T2LMError(f"sampling config: method must be 'greedy' or 'sample', got {self.method!r}")
        if not isinstance(self.temperature, (int, float)) or not self.temperature > 0:
            raise T2LMError(f"sampling config: temperature must be > 0, got {self.temperature!r}")
        if not isinstance(self.top_k, (int, np.integer)) or isinstance(self.top_k, bool) or self.top_k < 0:
            raise T2LMError(f"sampling config: top_k must be a non-negative integer, got {self.top_k!r}")
        if not isinstance(self.top_p, (int, float)) or not 0.0 < self.top_p <= 1.0:
            raise T2LMError(f"sampling config: top_p must be in (0, 1], got {self.top_p!r}")


def top_k_filter(logits: jax.Array, k: int) -> jax.Array:
    """Logits [..., C] with all but the k largest entries of the last axis set to -inf (entries tied with the
    k-th largest are kept too). k = 0 or k >= C returns the logits unchanged."""
    size = logits.shape[-1]
    if k <= 0 or k >= size:
        return logits
    kth = jax.lax.top_k(logits, k)[0][..., -1:]
    return jnp.where(logits >= kth, logits, -jnp.inf)


def top_p_filter(logits: jax.Array, p: float) -> jax.Array:
    """Nucleus filter on logits [..., C]: keeps the smallest set of largest-probability entries whose
    cumulative softmax probability is >= p (always at least the largest; entries tied with the smallest kept
    logit are kept too); the rest become -inf. p >= 1 returns the logits unchanged."""
    if p >= 1.0:
        return logits
    order = jnp.argsort(-logits, axis=-1)
    sorted_logits = jnp.take_along_axis(logits, order, axis=-1)
    probs = jax.nn.softmax(sorted_logits, axis=-1)
    before = jnp.cumsum(probs, axis=-1) - probs  # probability mass strictly before each sorted entry
    keep_sorted = before < p
    keep_sorted = keep_sorted.at[..., 0].set(True)
    threshold = jnp.min(jnp.where(keep_sorted, sorted_logits, jnp.inf), axis=-1, keepdims=True)
    return jnp.where(logits >= threshold, logits, -jnp.inf)


def choose_codes(logits: jax.Array, rng: jax.Array, sampling: SamplingConfig) -> jax.Array:
    """Codes int32 [...] from logits [..., C]: argmax (greedy) or one independent categorical draw per row
    after temperature, top-k and top-p."""
    if sampling.method == "greedy":
        return jnp.argmax(logits, axis=-1).astype(jnp.int32)
    scaled = logits.astype(jnp.float32) / sampling.temperature
    scaled = top_p_filter(top_k_filter(scaled, sampling.top_k), sampling.top_p)
    return jax.random.categorical(rng, scaled, axis=-1).astype(jnp.int32)


def code_bucket(cfg: Text2CodeConfig, max_length: int) -> int:
    """Number of code steps T the sampler runs for a batch whose longest sentence has max_length steps:
    max_length rounded up to a multiple of 8, capped at cfg.max_code_len."""
    return min(-(-int(max_length) // _BUCKET) * _BUCKET, cfg.max_code_len)


def _h2_scan(cfg: Text2CodeConfig, params, cond: jax.Array, mask: jax.Array, step_fn, forced=None):
    """Runs H2 over positions 0..T-1 in `lax.scan` with a KV cache of T slots.

    step_fn(t, logits [B, K, C], mask_t [B], forced_t) -> (codes_t [B, K] fed as the next step's previous
    codes, per-step output). forced: optional [T, B, K] scanned alongside. Returns the stacked outputs
    (time-major)."""
    batch, num_steps, _ = cond.shape
    cache = init_h2_cache(cfg, batch, num_steps)
    prev = jnp.zeros((batch, cfg.num_books), jnp.int32)  # ignored at position 0 (start vector)
    xs = (jnp.arange(num_steps, dtype=jnp.int32), jnp.swapaxes(cond, 0, 1), jnp.swapaxes(mask, 0, 1),
          forced)

    def body(carry, x):
        cache, prev = carry
        t, cond_t, mask_t, forced_t = x
        logits, cache = h2_step(cfg, params, cond_t, prev, cache, t, mask_t)
        codes_t, out = step_fn(t, logits, mask_t, forced_t)
        prev = jnp.where(mask_t[:, None], codes_t, 0)  # like the full model: padding steps feed zeros
        return (cache, prev), out

    _, outputs = jax.lax.scan(body, (cache, prev), xs)
    return outputs


@functools.partial(jax.jit, static_argnums=(0,))
def _scan_logits(cfg: Text2CodeConfig, params, text_emb: jax.Array, lengths: jax.Array,
                 codes_in: jax.Array) -> jax.Array:
    """Teacher-forced logits [B, T, K, C] of codes_in [B, T, K] computed the sampler's way (H1 once, cached H2
    steps in `lax.scan`); equals `Text2Code.apply(..., codes_in, deterministic=True)` on real steps."""
    num_steps = codes_in.shape[1]
    cond, mask = condition(cfg, params, text_emb, lengths, num_steps)
    forced = jnp.swapaxes(jnp.asarray(codes_in, jnp.int32), 0, 1)

    def step_fn(t, logits, mask_t, forced_t):
        return forced_t, logits

    logits = _h2_scan(cfg, params, cond, mask, step_fn, forced)
    return jnp.swapaxes(logits, 0, 1)


@functools.partial(jax.jit, static_argnums=(0, 5, 6))
def _sample_jit(cfg: Text2CodeConfig, params, text_emb, lengths, rng, sampling: SamplingConfig,
                num_steps: int) -> jax.Array:
    _SAMPLER_TRACES[(cfg, sampling, num_steps)] += 1
    cond, mask = condition(cfg, params, text_emb, lengths, num_steps)

    def step_fn(t, logits, mask_t, forced_t):
        codes_t = choose_codes(logits, jax.random.fold_in(rng, t), sampling)
        codes_t = jnp.where(mask_t[:, None], codes_t, 0)
        return codes_t, codes_t

    codes = _h2_scan(cfg, params, cond, mask, step_fn)
    return jnp.swapaxes(codes, 0, 1)


def sample_codes(cfg: Text2CodeConfig, params, text_emb: jax.Array, lengths, rng: jax.Array,
                 sampling: SamplingConfig = SamplingConfig(), num_steps: int | None = None) -> jax.Array:
    """Samples codes int32 [B, T, K] for text_emb (the embeddings [B, text_dim], or `TextFeatures` with the token
    states for a model with text_tokens > 0) and lengths [B] (code steps Tz_i, concrete
    ints in 1..max_code_len); steps t >= Tz_i are 0.

    One jitted computation (cfg, sampling and T static): H1 once (`condition`), then H2 position by position
    with the explicit KV cache in `lax.scan`; step 0 uses the start vector, step t > 0 the codes drawn at
    t-1. Each book's code is drawn independently from its logits (`choose_codes`) with the key
    fold_in(rng, t), so the result is a deterministic function of rng. T = num_steps, default
    `code_bucket(cfg, max(lengths))`: batches of new lengths in the same bucket reuse the compilation.
    """
    lengths_np = np.asarray(lengths)
    if lengths_np.ndim != 1 or not np.issubdtype(lengths_np.dtype, np.integer):
        raise T2LMError(f"sample_codes: lengths must be a 1-D integer array, got {lengths_np.dtype} "
                        f"{lengths_np.shape}")
    if lengths_np.size == 0 or lengths_np.min() < 1 or lengths_np.max() > cfg.max_code_len:
        raise T2LMError(f"sample_codes: lengths must lie in 1..{cfg.max_code_len}, got {lengths_np.tolist()}")
    text = text_emb if isinstance(text_emb, TextFeatures) else TextFeatures(text_emb)
    if np.shape(text.embedding) != (len(lengths_np), cfg.text_dim):
        raise T2LMError(f"sample_codes: text embeddings must have shape [{len(lengths_np)}, {cfg.text_dim}], got "
                        f"{np.shape(text.embedding)}")
    if cfg.text_tokens:
        expected = (len(lengths_np), cfg.text_tokens, cfg.token_width)
        if text.tokens is None or np.shape(text.tokens) != expected or np.shape(text.token_mask) != expected[:2]:
            raise T2LMError(f"sample_codes: this model attends to token states [{expected[0]}, {expected[1]}, "
                            f"{expected[2]}] with a [{expected[0]}, {expected[1]}] mask (TextFeatures.tokens / "
                            f"token_mask), got {None if text.tokens is None else np.shape(text.tokens)}")
        text = TextFeatures(jnp.asarray(text.embedding, jnp.float32), jnp.asarray(text.tokens, jnp.float32),
                            jnp.asarray(text.token_mask, bool))
    else:
        text = TextFeatures(jnp.asarray(text.embedding, jnp.float32))
    if num_steps is None:
        num_steps = code_bucket(cfg, lengths_np.max())
    if not lengths_np.max() <= num_steps <= cfg.max_code_len:
        raise T2LMError(f"sample_codes: num_steps={num_steps} must lie in max(lengths)={lengths_np.max()}.."
                        f"{cfg.max_code_len}")
    return _sample_jit(cfg, params, text, jnp.asarray(lengths_np, jnp.int32),
                       rng, sampling, int(num_steps))


def sampler_trace_count(cfg: Text2CodeConfig, sampling: SamplingConfig, num_steps: int) -> int:
    """How many times `sample_codes` was traced (compiled) for (cfg, sampling, T = num_steps) in this process
    (any batch size)."""
    return _SAMPLER_TRACES[(cfg, sampling, num_steps)]


# ----------------------------------------------------------------------------------------------------------
# transition latents (the T2LM ablation)


@functools.lru_cache(maxsize=None)
def _transition_decoder(vqvae: VQVAE):
    """jit((params, extra, codes [sum Tz_i, K], lengths) -> features [l*(sum Tz_i + (S-1)*n), D]); `lengths`
    (the Tz_i, a tuple) is static, so it compiles once per segment layout."""
    from t2lm_jax.models.quantizer import codes_to_latents
    from t2lm_jax.models.transition import insert_transitions

    def decode(params, extra, codes, lengths):
        latents = codes_to_latents(codes, vqvae.codebooks(params, extra))  # [sum Tz_i, d]
        bounds = np.cumsum(lengths)[:-1].tolist()
        joined = insert_transitions(jnp.split(latents, bounds, axis=0), vqvae.transition(params))
        return vqvae.decode_latents(params, joined[None])[0]

    return jax.jit(decode, static_argnums=3)


def transition_decode(vqvae: VQVAE, params, extra, code_segments: Sequence) -> tuple[np.ndarray, Segments]:
    """Long-term decode with learned transition latents: z_q_1, T, z_q_2, T, ..., z_q_S decoded once.

    Each segment's codes [Tz_i, K] become its quantized latents (codebook entries, `codes_to_latents`); the
    VQ-VAE's n transition vectors `params["transition"]` [n, d] go between consecutive segments (none before
    the first or after the last). Returns (features [sum_i l*Tz_i + (S-1)*n*l, D], segments): segment i is
    the frame range [start_i, end_i), end_i - start_i = l*Tz_i, of sentence i's own code steps; the n*l frames
    decoded from each transition span lie between end_i and start_{i+1} and belong to no sentence. One
    segment decodes exactly like `concat_decode`. T2LMError when the VQ-VAE has no transition latents
    (`transition_latents` 0) or a segment's codes are malformed.
    """
    if not vqvae.transition_latents:
        raise T2LMError("transition_decode: the VQ-VAE has no transition latents (transition_latents=0); use "
                        "concat_decode, or a VQ-VAE trained with --config.transition.num_latents=N")
    vqvae.transition(params)  # T2LMError when the parameters lack the transition vectors
    segments = _check_segments(vqvae, code_segments)
    lengths = tuple(len(codes) for codes in segments)
    features = _transition_decoder(vqvae)(params, extra, jnp.asarray(np.concatenate(segments, axis=0)), lengths)
    frames = vqvae.model.frames_per_code
    bounds = _tile([frames * length for length in lengths], overlap=-frames * vqvae.transition_latents)
    features = np.asarray(features, np.float32)
    assert features.shape[0] == bounds[-1][1], (features.shape, bounds)
    return features, bounds


LONG_TERM_METHODS = ("concat", "independent", "blend", "transition")


def long_term_decode(vqvae: VQVAE, params, extra, code_segments: Sequence, method: str = "concat",
                     blend_frames: int = 8) -> tuple[np.ndarray, Segments]:
    """One of the long-term decodes by name: "concat" (`concat_decode`), "independent", "blend" (with
    `blend_frames`) or "transition" (`transition_decode`). Returns its (features, segments) unchanged: the
    segments tile the output for concat / independent, overlap by the cross-fade for blend, and leave the
    transition latents' frames between them for transition."""
    if method == "concat":
        return concat_decode(vqvae, params, extra, code_segments)
    if method == "independent":
        return independent_decode(vqvae, params, extra, code_segments)
    if method == "blend":
        return blend_decode(vqvae, params, extra, code_segments, blend_frames=blend_frames)
    if method == "transition":
        return transition_decode(vqvae, params, extra, code_segments)
    raise T2LMError(f"long-term method must be one of {', '.join(LONG_TERM_METHODS)}, got {method!r}")


def junction_frames(segments: Segments) -> list[int]:
    """The frame of each junction between consecutive segments of a long-term decode: the first frame of the
    next segment when they tile, the middle of the overlap (blend) or of the gap (transition latents)."""
    return [(segments[i + 1][0] + segments[i][1]) // 2 for i in range(len(segments) - 1)]
