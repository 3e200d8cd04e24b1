"""Code sequences to motion: a trained VQ-VAE's decoding half bound to its arrays (`MotionDecoder`).

Long-term methods (`MotionDecoder.decode(code_segments, method)`), chosen from one table (`DECODERS`):
- "concat": the T2LM way (DESIGN.md, "Long-term"; paper Eq. 6-7): concatenate the code sequences in order
  and decode once. Segment i keeps its length l*Tz_i; boundaries tile the output.
- "independent": decode each segment on its own, concatenate in motion space (a baseline).
- "blend": independent decodes plus a linear cross-fade of n overlapping frames at each junction.
- "transition": the paper's ablation: a VQ-VAE trained with random substitution of learned transition
  latents gets those n vectors inserted between consecutive segments, then one decode.
`MotionDecoder.stream` decodes an unbounded code stream in fixed-size windows with the decoder's
receptive-field overlap; its concatenated output equals the one-shot decode.

Codes are int [Tz, K] (no batch axis); features come back as numpy float32 [T, D], T = l*Tz, de-normalised
(raw HumanML3D features) by `decode` and `stream`, normalised by `decode_normalized`.

Blending caveat: the cross-fade mixes normalised HumanML3D features (root angular velocity, root xz
velocity, root height, local joint positions, 6-D rotations, joint velocities, foot contacts) linearly: root
velocities are mixed (positions are integrated from them later), rotations are mixed component-wise (not on
the rotation manifold) and contacts become fractional.

The jitted decodes are module-level functions with the (hashable) `VQVAEConfig` as a static argument and the
arrays as ordinary arguments: one compilation per config and input shape, shared by every decoder object; with
the program store on (`t2lm_jax.programs`) they are read from it instead of traced.
"""

from __future__ import annotations

import dataclasses
from typing import Any, Callable, Iterable, Iterator, Sequence

import chex
import jax
import jax.numpy as jnp
import numpy as np

from t2lm_jax.errors import T2LMError
from t2lm_jax.models.quantizer import codes_to_latents
from t2lm_jax.models.transition import insert_transitions
from t2lm_jax.models.vqvae import VQVAE, Decoder, VQVAEConfig, decoder_receptive_field
from t2lm_jax.programs import call

Segments = list[tuple[int, int]]


# ----------------------------------------------------------------------------------------------------------
# jitted decodes (config static, arrays traced)


def _decode_codes_impl(config: VQVAEConfig, decoder_params, codebooks, codes, valid_codes=None):
    """Normalised features [B, l*W, D] of codes [B, W, K]; code steps >= valid_codes (if given) are padding
    whose positions the decoder zeroes (`models.vqvae.Decoder`)."""
    latents = codes_to_latents(codes, codebooks)
    return Decoder(config).apply({"params": decoder_params}, latents, valid_codes)


def _transition_decode_impl(config: VQVAEConfig, decoder_params, codebooks, transition, codes, lengths):
    """Normalised features of codes [sum Tz_i, K] with the transition vectors [n, d] between segments of
    the given (static) lengths."""
    latents = codes_to_latents(codes, codebooks)
    bounds = np.cumsum(lengths)[:-1].tolist()
    joined = insert_transitions(jnp.split(latents, bounds, axis=0), transition)
    return Decoder(config).apply({"params": decoder_params}, joined[None])[0]


_decode_codes = jax.jit(_decode_codes_impl, static_argnums=0)
_window_decode = jax.jit(_decode_codes_impl, static_argnums=0)  # its own cache: one trace per window size
_transition_decode = jax.jit(_transition_decode_impl, static_argnums=(0, 5))


# ----------------------------------------------------------------------------------------------------------
# the bound decoder


def _tile(lengths: Sequence[int], overlap: int = 0) -> Segments:
    """(start, end) of consecutive pieces of the given lengths, each starting `overlap` frames before the
    previous one ends."""
    segments, start = [], 0
    for length in lengths:
        segments.append((start, start + length))
        start += length - overlap
    return segments


def crossfade_weights(blend_frames: int) -> np.ndarray:
    """Weights w_m = (m + 1) / (n + 1), m < n, of the incoming segment over an n-frame cross-fade.

    Strictly between 0 and 1, linear, symmetric (w_m + w_{n-1-m} = 1).
    """
    return (np.arange(blend_frames, dtype=np.float64) + 1.0) / (blend_frames + 1.0)


def junction_frames(segments: Segments) -> list[int]:
    """The frame of each junction between consecutive segments of a long-term decode: the first frame of the
    next segment when they tile, the middle of the overlap (blend) or of the gap (transition latents)."""
    return [(segments[i + 1][0] + segments[i][1]) // 2 for i in range(len(segments) - 1)]


@dataclasses.dataclass(frozen=True, eq=False)
class MotionDecoder:
    """A trained VQ-VAE's decoder with its arrays: config, decoder params, codebooks [K, C, d/K], the learned
    transition vectors [n, d] (None when the VQ-VAE has none) and the feature normalisation mean / std [D].

    Build one with `MotionDecoder.of(vqvae, params, extra, mean, std)` from a training run's arrays (where
    the codebooks live, params or the EMA state, is settled there) or get it from a model folder
    (`t2lm_jax.models.bundle.load_model(...).decoder`).
    """

    config: VQVAEConfig
    params: Any
    codebooks: jax.Array
    mean: np.ndarray
    std: np.ndarray
    transition: jax.Array | None = None

    def __post_init__(self):
        chex.assert_rank(self.codebooks, 3)
        chex.assert_shape([self.mean, self.std], (self.config.input_dim,))
        if self.transition is not None:
            chex.assert_shape(self.transition, (None, self.config.code_dim))

    @classmethod
    def of(cls, vqvae: VQVAE, params, extra, mean, std) -> "MotionDecoder":
        """The decoder of a VQ-VAE's (params, extra) as training keeps them."""
        transition = vqvae.transition(params) if vqvae.transition_latents else None
        return cls(vqvae.model, params["decoder"], jnp.asarray(vqvae.codebooks(params, extra)),
                   np.asarray(mean, np.float32), np.asarray(std, np.float32),
                   None if transition is None else jnp.asarray(transition))

    @property
    def frames_per_code(self) -> int:
        return self.config.frames_per_code

    @property
    def num_books(self) -> int:
        return int(self.codebooks.shape[0])

    @property
    def codebook_size(self) -> int:
        return int(self.codebooks.shape[1])

    @property
    def transition_latents(self) -> int:
        return 0 if self.transition is None else int(self.transition.shape[0])

    @property
    def receptive_field(self) -> int:
        """r = `decoder_receptive_field`: output frames of code step t depend on code steps t-r .. t+r."""
        return decoder_receptive_field(self.config)

    def denormalize(self, normalized: np.ndarray) -> np.ndarray:
        """Raw features of normalised ones, float32."""
        return (np.asarray(normalized, np.float32) * self.std + self.mean).astype(np.float32)

    # -- checks on what a caller passes

    def _checked_codes(self, codes, what: str) -> np.ndarray:
        """codes as an int32 numpy [Tz, K] array with entries in [0, C); T2LMError otherwise."""
        array = np.asarray(codes)
        if array.ndim != 2 or array.shape[1] != self.num_books:
            raise T2LMError(f"{what}: codes must have shape [Tz, {self.num_books}], got {array.shape}")
        if array.size and not np.issubdtype(array.dtype, np.integer):
            raise T2LMError(f"{what}: codes must be integers, got dtype {array.dtype}")
        if array.size and (array.min() < 0 or array.max() >= self.codebook_size):
            raise T2LMError(f"{what}: code values must lie in [0, {self.codebook_size}), got "
                            f"[{array.min()}, {array.max()}]")
        return array.astype(np.int32, copy=False)

    def _checked_segments(self, code_segments: Sequence) -> list[np.ndarray]:
        segments = [self._checked_codes(codes, f"segment {i} (sentence {i + 1})") for i, codes in enumerate(code_segments)]
        if not segments:
            raise T2LMError("long-term decode: need at least one code segment")
        for i, codes in enumerate(segments):
            if codes.shape[0] < 1:
                raise T2LMError(f"segment {i} (sentence {i + 1}): needs at least one code step, got 0")
        return segments

    # -- decoding

    def _decode_one(self, codes: np.ndarray) -> np.ndarray:
        """Normalised features [l*Tz, D] of codes [Tz, K], decoded in one call."""
        features = call("decode.decode_codes", _decode_codes,
                        (self.config, self.params, self.codebooks, jnp.asarray(codes)[None]), static_argnums=(0,))
        return np.asarray(features[0], np.float32)

    def decode_normalized(self, code_segments: Sequence, method: str = "concat",
                          blend_frames: int = 8) -> tuple[np.ndarray, Segments]:
        """(normalised features [T, D], segments) of per-sentence codes [Tz_i, K] decoded by `method` (a key
        of `DECODERS`). The segments tile the output for concat / independent, overlap by the cross-fade
        for blend and leave the transition latents' frames between them for transition."""
        if method not in DECODERS:
            raise T2LMError(f"long-term method must be one of {', '.join(DECODERS)}, got {method!r}")
        return DECODERS[method](self, self._checked_segments(code_segments), blend_frames)

    def decode(self, code_segments: Sequence, method: str = "concat",
               blend_frames: int = 8) -> tuple[np.ndarray, Segments]:
        """(raw features [T, D] float32, segments): `decode_normalized`, de-normalised."""
        normalized, segments = self.decode_normalized(code_segments, method, blend_frames)
        return self.denormalize(normalized), segments

    def decode_span(self, codes, start: int, stop: int, bucket: int = 32) -> np.ndarray:
        """Raw features [stop - start, D] of frames [start, stop) of the one-shot decode of codes [Tz, K] (what
        `decode([codes])[0][start:stop]` gives, up to float rounding), computed from the codes those frames
        can see only: code steps [start // l - r, ceil(stop / l) + r) clipped to the sequence (r =
        `receptive_field`), decoded as one window padded to a multiple of `bucket` code steps (the padding
        zeroed by the decoder's valid length, as the sequence's own end), so edits of any size share a few
        compilations."""
        codes = self._checked_codes(codes, "span decode")
        frames_per_code, radius = self.frames_per_code, self.receptive_field
        if not 0 <= start < stop <= len(codes) * frames_per_code:
            raise T2LMError(f"span decode: frames [{start}, {stop}) must lie in [0, {len(codes) * frames_per_code})")
        first = max(0, start // frames_per_code - radius)
        last = min(len(codes), -(-stop // frames_per_code) + radius)
        window = codes[first:last]
        size = -(-len(window) // bucket) * bucket
        padded = np.concatenate([window, np.zeros((size - len(window), self.num_books), np.int32)], axis=0)
        features = call("decode.window_decode", _window_decode, (self.config, self.params, self.codebooks,
                        jnp.asarray(padded)[None], jnp.asarray(len(window), jnp.int32)), static_argnums=(0,))[0]
        offset = first * frames_per_code
        return self.denormalize(np.asarray(features[start - offset:stop - offset]))

    def window_codes(self, chunk_codes: int) -> int:
        """Window size W = chunk_codes + 2 r of `stream`, in code steps."""
        return int(chunk_codes) + 2 * self.receptive_field

    def stream(self, codes: np.ndarray | jax.Array | Iterable, chunk_codes: int = 64, *,
               stats: dict | None = None, normalized: bool = False) -> Iterator[np.ndarray]:
        """Yields consecutive raw (or, with normalized=True, normalised) feature chunks [frames, D] of a code
        stream; their concatenation equals the one-shot decode of the whole stream (up to float rounding
        of the different conv sizes).

        codes: one int array [T, K], or an iterable of int arrays [t_i, K] of any sizes (t_i = 0 allowed),
        consumed lazily. Every decode is one window of W = chunk_codes + 2r code steps (r =
        `receptive_field`) through one jitted function (one compilation per W; device memory flat in the
        stream length). With `emitted` code steps output so far, the next window starts at
        s = max(0, emitted - r), so every emitted code step sees r steps of left context or the stream start:
          - while more than s + W codes are known to exist, decode codes [s, s + W) and emit code steps
            [emitted, s + W - r) (full right context): C + r steps for the first window, C after;
          - once the stream has ended with N <= s + W codes, decode [s, N) padded to W with the valid length
            N - s given to the decoder, which zeroes the padding positions before every conv (the full
            decode's zero padding at the end), and emit [emitted, N).
        The code buffer holds at most W + (largest input chunk) steps. `stats`, if given, receives
        window_codes, windows (decode calls), max_buffer_codes and codes (stream length).
        """
        if isinstance(chunk_codes, bool) or not isinstance(chunk_codes, (int, np.integer)) or chunk_codes < 1:
            raise T2LMError(f"streaming decode: chunk_codes must be a positive integer, got {chunk_codes!r}")
        radius = self.receptive_field
        window = self.window_codes(chunk_codes)
        frames_per_code = self.frames_per_code
        finish = (lambda x: np.asarray(x, np.float32)) if normalized else self.denormalize
        return self._stream(self._code_chunks(codes), radius, window, frames_per_code, finish, stats)

    def _code_chunks(self, codes) -> Iterator[np.ndarray]:
        if hasattr(codes, "shape") and hasattr(codes, "dtype"):  # one array [T, K]
            yield self._checked_codes(codes, "streaming decode")
            return
        for index, chunk in enumerate(codes):
            yield self._checked_codes(chunk, f"streaming decode, chunk {index}")

    def _stream(self, chunks: Iterator[np.ndarray], radius: int, window: int, frames_per_code: int,
                finish: Callable, stats: dict | None) -> Iterator[np.ndarray]:
        buffer = np.zeros((0, self.num_books), np.int32)  # code steps [base, base + len(buffer))
        base = emitted = windows = max_buffer = 0
        exhausted = False
        if stats is not None:
            stats.update(window_codes=window, windows=0, max_buffer_codes=0, codes=0)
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
            if total > start + window:  # a full window with right context beyond it
                stop, emit_stop = start + window, start + window - radius
            elif emitted < total:  # the stream has ended: last (padded) window
                stop, emit_stop = total, total
            else:
                break
            window_codes = buffer[start - base:stop - base]
            valid = len(window_codes)
            if valid < window:
                window_codes = np.concatenate(
                    [window_codes, np.zeros((window - valid, self.num_books), np.int32)], axis=0)
            features = call("decode.window_decode", _window_decode, (self.config, self.params, self.codebooks,
                            jnp.asarray(window_codes)[None], jnp.asarray(valid, jnp.int32)), static_argnums=(0,))[0]
            windows += 1
            out = features[(emitted - start) * frames_per_code:(emit_stop - start) * frames_per_code]
            emitted = emit_stop
            # Keep only what the next window can read: codes from emitted - r on.
            drop = max(0, emitted - radius - base)
            buffer, base = buffer[drop:], base + drop
            if stats is not None:
                stats.update(windows=windows, max_buffer_codes=max_buffer, codes=total)
            yield finish(out)
            if exhausted and emitted >= base + len(buffer):
                break
        if stats is not None:
            stats.update(windows=windows, max_buffer_codes=max_buffer, codes=base + len(buffer))


# ----------------------------------------------------------------------------------------------------------
# the long-term methods: (decoder, checked segments, blend_frames) -> (normalised features, segments)


def _concat(decoder: MotionDecoder, segments: list[np.ndarray], blend_frames: int):
    """Concatenate the segments' codes in order and decode once: segment i covers [start_i, end_i) with
    end_i - start_i = l*Tz_i, tiling the output; junction frames mix both neighbours' codes through the
    decoder's receptive field (the point of decoding once)."""
    features = decoder._decode_one(np.concatenate(segments, axis=0))
    return features, _tile([decoder.frames_per_code * len(codes) for codes in segments])


def _independent(decoder: MotionDecoder, segments: list[np.ndarray], blend_frames: int):
    """Decode each segment alone (zero padding at both of its ends), concatenate the frames: same length and
    boundaries as concat; one compilation per distinct segment length."""
    pieces = [decoder._decode_one(codes) for codes in segments]
    return np.concatenate(pieces, axis=0), _tile([len(piece) for piece in pieces])


def _blend(decoder: MotionDecoder, segments: list[np.ndarray], blend_frames: int):
    """Independent decodes joined by a linear cross-fade of n = blend_frames frames at each junction.

    Segment i+1 is laid over the last n frames of segment i: in the overlap, frame m (m < n) is
    (1 - w_m) * tail_i[m] + w_m * head_{i+1}[m] with w_m from `crossfade_weights`. The motion gets SHORTER by
    n frames per junction: total = sum_i L_i - n * (S - 1), L_i = l*Tz_i. The segments are the (start, end)
    frames of each segment's full decode in the output: they overlap by n frames, and [start_{i+1}, end_i)
    is the cross-fade. Needs L_i >= n at the ends and L_i >= 2n for interior segments (cross-fades never
    overlap each other). n = 0 is the independent decode.
    """
    if isinstance(blend_frames, bool) or not isinstance(blend_frames, (int, np.integer)) or blend_frames < 0:
        raise T2LMError(f"blend decode: blend_frames must be a non-negative integer, got {blend_frames!r}")
    blend_frames = int(blend_frames)
    pieces = [decoder._decode_one(codes) for codes in segments]
    for i, piece in enumerate(pieces):
        ends = (i > 0) + (i < len(pieces) - 1)
        if len(piece) < ends * blend_frames:
            raise T2LMError(f"blend decode: segment {i} (sentence {i + 1}) has {len(piece)} frames, fewer than the "
                            f"{ends} x {blend_frames} frames of its cross-fade(s) (blend_frames={blend_frames})")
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


def _transition(decoder: MotionDecoder, segments: list[np.ndarray], blend_frames: int):
    """z_q_1, T, z_q_2, T, ..., z_q_S decoded once: the n learned transition vectors go between consecutive
    segments (none before the first or after the last). Segment i is the frame range of sentence i's own
    code steps; the n*l frames of each transition span lie between end_i and start_{i+1} and belong to no
    sentence. One segment decodes exactly like concat."""
    if decoder.transition is None:
        raise T2LMError("transition decode: the VQ-VAE has no transition latents (transition_latents=0); use "
                        "the concat method, or a VQ-VAE trained with transition latents")
    lengths = tuple(len(codes) for codes in segments)
    features = call("decode.transition_decode", _transition_decode,
                    (decoder.config, decoder.params, decoder.codebooks, decoder.transition,
                     jnp.asarray(np.concatenate(segments, axis=0)), lengths), static_argnums=(0, 5))
    frames = decoder.frames_per_code
    bounds = _tile([frames * length for length in lengths], overlap=-frames * decoder.transition_latents)
    features = np.asarray(features, np.float32)
    assert features.shape[0] == bounds[-1][1], (features.shape, bounds)
    return features, bounds


DECODERS: dict[str, Callable] = {"concat": _concat, "independent": _independent, "blend": _blend,
                                 "transition": _transition}
LONG_TERM_METHODS = tuple(DECODERS)
