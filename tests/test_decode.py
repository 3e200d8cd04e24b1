"""Long-term decoding (`t2lm_jax.decode.MotionDecoder`): concat = one decode, streaming = full decode, independent /
blend lengths and mixing, de-normalisation, one compilation per window."""

import tracemalloc

import chex
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from t2lm_jax import T2LMError
from t2lm_jax import decode as decoding
from t2lm_jax.decode import MotionDecoder, crossfade_weights, junction_frames
from t2lm_jax.configs import vqvae as vqvae_configs
from t2lm_jax.models import VQVAE, QuantizerConfig, VQVAEConfig, decoder_receptive_field

FRAMES = 4  # frames per code step of the tiny config
TOL = 1e-5


@pytest.fixture(scope="module")
def vqvae_arrays():
    """Tiny VQ-VAE, random init; codebooks N(0, 1) and decoder weights x1.5 so outputs are far from constant."""
    vqvae = VQVAE(VQVAEConfig.from_mapping(vqvae_configs.get_config("tiny").model),
                  QuantizerConfig(num_books=2, codebook_size=16, code_dim=64))
    params, extra = vqvae.init(jax.random.PRNGKey(0))
    params["codebooks"] = jax.random.normal(jax.random.PRNGKey(1), params["codebooks"].shape)
    params["decoder"] = jax.tree_util.tree_map(lambda leaf: 1.5 * leaf, params["decoder"])
    return vqvae, params, extra


@pytest.fixture(scope="module")
def model(vqvae_arrays):
    """The decoder of `vqvae_arrays` with the identity normalisation (decode = the VQ-VAE's own output)."""
    vqvae, params, extra = vqvae_arrays
    return MotionDecoder.of(vqvae, params, extra, np.zeros(263, np.float32), np.ones(263, np.float32))


def random_codes(length, seed):
    return np.random.default_rng(seed).integers(0, 16, size=(length, 2)).astype(np.int32)


def full_decode(model, codes):
    """The VQ-VAE's own one-shot decode of codes [T, K] (normalised features)."""
    chex.assert_rank(codes, 2)
    return np.asarray(decoding._decode_codes_impl(model.config, model.params, model.codebooks,
                                                  jnp.asarray(codes)[None])[0])


def decode(model, segments, method, blend_frames=8):
    return model.decode(segments, method, blend_frames)


def test_outputs_are_not_near_constant(model):
    features = full_decode(model, random_codes(40, 0))
    assert features.std(axis=0).mean() > 0.05


# ----------------------------------------------------------------------------- concat / independent / blend

def test_concat_decode_equals_one_decode_of_the_concatenation(model):
    segments = [random_codes(n, seed) for seed, n in enumerate([5, 12, 3, 9])]
    features, bounds = decode(model, segments, "concat")
    expected = full_decode(model, np.concatenate(segments))
    np.testing.assert_allclose(features, expected, atol=TOL, rtol=0)
    assert bounds == [(0, 20), (20, 68), (68, 80), (80, 116)]
    assert features.shape == (116, 263)


def test_independent_decode_lengths_boundaries_and_pieces(model):
    segments = [random_codes(n, 10 + seed) for seed, n in enumerate([6, 4, 11])]
    features, bounds = decode(model, segments, "independent")
    assert bounds == [(0, 24), (24, 40), (40, 84)] and features.shape == (84, 263)
    for (start, end), codes in zip(bounds, segments):
        np.testing.assert_allclose(features[start:end], full_decode(model, codes), atol=TOL, rtol=0)
    # Junctions differ from the concatenated decode (the decoder sees different context there).
    concat, _ = decode(model, segments, "concat")
    assert np.abs(concat[20:28] - features[20:28]).max() > 1e-3


def np_blend_reference(pieces, n):
    """Explicit per-frame cross-fade: piece i+1 laid over the last n frames of piece i, w_m = (m+1)/(n+1)."""
    out = [row for row in pieces[0]]
    for piece in pieces[1:]:
        start = len(out) - n
        for m in range(n):
            w = (m + 1) / (n + 1)
            out[start + m] = (1 - w) * out[start + m] + w * piece[m]
        out.extend(piece[n:])
    return np.stack(out)


@pytest.mark.parametrize("n", [0, 1, 3, 6])
def test_blend_decode_matches_numpy_reference(model, n):
    segments = [random_codes(k, 20 + seed) for seed, k in enumerate([4, 5, 3, 7])]
    features, bounds = decode(model, segments, "blend", n)
    pieces = [full_decode(model, codes) for codes in segments]
    lengths = [len(p) for p in pieces]
    assert features.shape[0] == sum(lengths) - n * (len(segments) - 1)
    # Reported boundaries: each segment's full decode, consecutive ones overlapping by n frames.
    starts = np.concatenate([[0], np.cumsum(lengths)[:-1] - n * np.arange(1, len(segments))])
    assert bounds == [(int(s), int(s) + L) for s, L in zip(starts, lengths)]
    np.testing.assert_allclose(features, np_blend_reference(pieces, n), atol=TOL, rtol=0)
    # Away from the junctions: exactly the independent decode of each segment.
    for i, ((start, end), piece) in enumerate(zip(bounds, pieces)):
        lo = n if i > 0 else 0
        hi = len(piece) - (n if i < len(pieces) - 1 else 0)
        np.testing.assert_allclose(features[start + lo:start + hi], piece[lo:hi], atol=TOL, rtol=0)
    # At a junction: a linear mix of tail and head.
    if n:
        (_, end0), (start1, _) = bounds[0], bounds[1]
        w = crossfade_weights(n)[:, None]
        np.testing.assert_allclose(features[start1:end0], (1 - w) * pieces[0][-n:] + w * pieces[1][:n],
                                   atol=TOL, rtol=0)


def test_blend_zero_equals_independent(model):
    segments = [random_codes(k, 30 + seed) for seed, k in enumerate([3, 6])]
    blended, bounds_b = decode(model, segments, "blend", 0)
    independent, bounds_i = decode(model, segments, "independent")
    np.testing.assert_array_equal(blended, independent)
    assert bounds_b == bounds_i


def test_blend_and_input_errors(model):
    segments = [random_codes(k, 40 + seed) for seed, k in enumerate([4, 1, 4])]  # middle has 4 frames
    with pytest.raises(T2LMError, match="segment 1"):
        decode(model, segments, "blend", 3)
    decode(model, segments, "blend", 2)  # 2 x 2 <= 4 frames is fine
    with pytest.raises(T2LMError):
        decode(model, segments, "blend", -1)
    with pytest.raises(T2LMError):
        decode(model, [], "concat")
    with pytest.raises(T2LMError):
        decode(model, [np.zeros((3, 3), np.int32)], "concat")  # K = 3, model has 2 books
    with pytest.raises(T2LMError):
        decode(model, [np.full((3, 2), 16, np.int32)], "concat")  # code out of range
    with pytest.raises(T2LMError):
        list(model.stream(random_codes(5, 0), chunk_codes=0))


# ----------------------------------------------------------------------------- streaming

def stream(model, codes, chunk, stats=None):
    chunks = list(model.stream(codes, chunk_codes=chunk, stats=stats))
    return np.concatenate(chunks) if chunks else np.zeros((0, 263), np.float32), chunks


def test_receptive_field_of_tiny_config():
    assert decoder_receptive_field(VQVAEConfig.from_mapping(vqvae_configs.get_config("tiny").model)) == 9


@pytest.mark.parametrize("length,chunk", [
    (120, 16),   # chunk divides nothing in particular, several windows
    (101, 5),    # chunk smaller than r = 9
    (64, 1),     # the smallest chunk
    (97, 32),    # chunk not dividing the length
    (60, 42),    # exactly one full window (W = 60) : the stream ends on a window edge
    (61, 42),    # one code more than a window
    (10, 16),    # stream shorter than one window (W = 34)
    (1, 8),      # a single code step
])
def test_streaming_array_equals_full_decode(model, length, chunk):
    codes = random_codes(length, length * 7 + chunk)
    stats = {}
    out, pieces = stream(model, codes, chunk, stats)
    expected = full_decode(model, codes)
    assert out.shape == expected.shape
    np.testing.assert_allclose(out, expected, atol=TOL, rtol=0)
    radius = decoder_receptive_field(model.config)
    assert model.receptive_field == radius
    assert stats["window_codes"] == chunk + 2 * radius and stats["codes"] == length
    # Chunk sizes: C + r codes first (if the stream is long enough), then C per window, the rest last.
    if length > chunk + 2 * radius:
        assert len(pieces[0]) == FRAMES * (chunk + radius)
        assert all(len(p) == FRAMES * chunk for p in pieces[1:-1])


def test_streaming_iterator_with_ragged_chunks_equals_full_decode(model):
    codes = random_codes(157, 3)
    sizes = [0, 1, 30, 2, 0, 7, 64, 3, 1, 49]
    assert sum(sizes) == len(codes)
    splits = np.split(codes, np.cumsum(sizes)[:-1])

    pulled = []

    def lazy():
        for piece in splits:
            pulled.append(len(piece))
            yield piece

    stats = {}
    generator = model.stream(lazy(), chunk_codes=12, stats=stats)
    first = next(generator)
    assert sum(pulled) < len(codes)  # the iterator is consumed lazily
    out = np.concatenate([first] + list(generator))
    np.testing.assert_allclose(out, full_decode(model, codes), atol=TOL, rtol=0)
    assert stats["max_buffer_codes"] <= stats["window_codes"] + max(sizes)
    # jax arrays as chunks, and an empty stream.
    out_jax, _ = stream(model, iter([jnp.asarray(s) for s in splits]), 12)
    np.testing.assert_allclose(out_jax, full_decode(model, codes), atol=TOL, rtol=0)
    empty, pieces = stream(model, iter([]), 12)
    assert pieces == [] and empty.shape == (0, 263)


def test_streaming_padding_is_needed_for_exactness(model):
    """Negative control: decoding the padded last window WITHOUT the valid length is not exact, so the
    equality tests above do test the end-of-stream handling."""
    codes = random_codes(10, 5)
    window = model.window_codes(16)
    padded = jnp.asarray(np.concatenate([codes, np.zeros((window - 10, 2), np.int32)])[None])
    args = (model.config, model.params, model.codebooks, padded)
    masked = np.asarray(decoding._window_decode(*args, jnp.asarray(10, jnp.int32))[0, :40])
    unmasked = np.asarray(decoding._window_decode(*args, jnp.asarray(window, jnp.int32))[0, :40])
    expected = full_decode(model, codes)
    np.testing.assert_allclose(masked, expected, atol=TOL, rtol=0)
    assert np.abs(unmasked - expected).max() > 1e-3


def test_decode_and_stream_return_raw_features(vqvae_arrays):
    """decode / stream de-normalise with the decoder's mean / std; decode_normalized does not."""
    vqvae, params, extra = vqvae_arrays
    rng = np.random.default_rng(11)
    mean = rng.normal(size=263).astype(np.float32)
    std = rng.uniform(0.5, 2.0, size=263).astype(np.float32)
    decoder = MotionDecoder.of(vqvae, params, extra, mean, std)
    segments = [random_codes(6, 1), random_codes(5, 2)]
    normalized, spans = decoder.decode_normalized(segments, "concat")
    raw, raw_spans = decoder.decode(segments, "concat")
    assert raw.dtype == np.float32 and spans == raw_spans
    np.testing.assert_allclose(raw, normalized * std + mean, atol=1e-5, rtol=0)
    np.testing.assert_allclose(normalized, full_decode(decoder, np.concatenate(segments)), atol=TOL, rtol=0)
    streamed = np.concatenate(list(decoder.stream(np.concatenate(segments), chunk_codes=4)))
    np.testing.assert_allclose(streamed, raw, atol=1e-4, rtol=0)
    streamed_normalized = np.concatenate(list(decoder.stream(np.concatenate(segments), chunk_codes=4,
                                                             normalized=True)))
    np.testing.assert_allclose(streamed_normalized, normalized, atol=TOL, rtol=0)


def test_ema_and_learned_codebooks_give_the_same_decoder(vqvae_arrays):
    """Where the codebooks live (params, or the EMA state in extra) is settled when the decoder is built."""
    vqvae, params, extra = vqvae_arrays
    ema = VQVAE(vqvae.model, QuantizerConfig(num_books=2, codebook_size=16, code_dim=64, ema=True))
    ema_params = {k: v for k, v in params.items() if k != "codebooks"}
    ema_extra = {"quantizer": {"codebooks": params["codebooks"]}}
    zeros, ones = np.zeros(263, np.float32), np.ones(263, np.float32)
    learned = MotionDecoder.of(vqvae, params, extra, zeros, ones)
    from_ema = MotionDecoder.of(ema, ema_params, ema_extra, zeros, ones)
    segments = [random_codes(7, 3)]
    np.testing.assert_array_equal(learned.decode(segments)[0], from_ema.decode(segments)[0])


def test_streaming_memory_is_flat_in_stream_length(model, monkeypatch):
    """What this measures, for a 10x longer lazily generated stream with the output chunks dropped:
    (1) the jitted window decode is traced (compiled) once (`chex.assert_max_traces` around the window
    decode, re-jitted the way the module jits it), so every call runs the same executable on fixed argument
    shapes [1, W, K] and its XLA temporaries do not depend on the stream length;
    (2) the bytes held by live JAX arrays (`jax.live_arrays()`, above those alive before: window
    inputs/outputs still referenced), sampled at every yield, do not grow; (3) the generator's code buffer
    stays <= W + input chunk; (4) the tracemalloc peak of host Python/numpy allocations (the code buffer,
    Python objects; the yielded chunks are views of XLA buffers, which tracemalloc does not see) does not
    grow."""
    chunk, piece = 24, 16
    window = model.window_codes(chunk)
    monkeypatch.setattr(decoding, "_window_decode",
                        jax.jit(chex.assert_max_traces(decoding._decode_codes_impl, n=1), static_argnums=0))

    def lazy(num_pieces, seed):
        rng = np.random.default_rng(seed)
        for _ in range(num_pieces):
            yield rng.integers(0, 16, size=(piece, 2)).astype(np.int32)

    def consume(num_pieces):
        stats, frames, live_peak = {}, 0, 0
        baseline = sum(array.nbytes for array in jax.live_arrays())  # parameters and anything else alive
        tracemalloc.start()
        for out in model.stream(lazy(num_pieces, num_pieces), chunk_codes=chunk, stats=stats, normalized=True):
            frames += len(out)
            live_peak = max(live_peak, sum(array.nbytes for array in jax.live_arrays()) - baseline)
        _, host_peak = tracemalloc.get_traced_memory()
        tracemalloc.stop()
        return frames, live_peak, host_peak, stats

    consume(2)  # warm-up: compilation and first-call allocations
    short_frames, short_live, short_host, short_stats = consume(25)  # 400 codes
    long_frames, long_live, long_host, long_stats = consume(250)     # 4000 codes (a second trace would raise)
    assert (short_frames, long_frames) == (FRAMES * 400, FRAMES * 4000)
    assert long_stats["windows"] > 9 * short_stats["windows"]
    assert max(short_stats["max_buffer_codes"], long_stats["max_buffer_codes"]) <= window + piece
    one_window = window * FRAMES * 263 * 4  # bytes of one window's features
    assert long_live <= short_live + one_window, (short_live, long_live)
    assert long_live <= 3 * one_window  # about one window's inputs/outputs, not the stream's
    assert long_host < 1.5 * short_host + 64 * 1024, (short_host, long_host)
    print(f"live JAX bytes {short_live} / {long_live}; tracemalloc peak {short_host} / {long_host} B "
          f"for {short_frames} / {long_frames} frames")


def test_trace_counting_catches_a_second_compilation(model, monkeypatch):
    """Negative control for the test above: a new window size is a second trace, which the counter refuses."""
    monkeypatch.setattr(decoding, "_window_decode",
                        jax.jit(chex.assert_max_traces(decoding._decode_codes_impl, n=1), static_argnums=0))
    list(model.stream(random_codes(80, 1), chunk_codes=8))
    with pytest.raises(AssertionError):
        list(model.stream(random_codes(80, 1), chunk_codes=12))


def test_decoders_come_from_one_table_and_junctions_sit_between_segments(model):
    assert decoding.LONG_TERM_METHODS == ("concat", "independent", "blend", "transition")
    assert tuple(decoding.DECODERS) == decoding.LONG_TERM_METHODS
    segments = [random_codes(5, 1), random_codes(3, 2), random_codes(7, 3)]
    concat, concat_spans = model.decode(segments, "concat")
    np.testing.assert_allclose(concat, full_decode(model, np.concatenate(segments)), atol=TOL, rtol=0)
    assert concat_spans == [(0, 20), (20, 32), (32, 60)]
    blend, blend_spans = model.decode(segments, "blend", blend_frames=6)
    assert blend.shape[0] == 60 - 2 * 6 and blend_spans == [(0, 20), (14, 26), (20, 48)]
    assert junction_frames([(0, 20), (20, 32), (32, 60)]) == [20, 32]  # tiling: first frame of the next
    assert junction_frames([(0, 20), (14, 26), (20, 48)]) == [17, 23]  # blend overlaps: their middle
    assert junction_frames([(0, 20), (28, 40), (48, 76)]) == [24, 44]  # transition gaps: their middle
    with pytest.raises(T2LMError, match="transition latents"):
        model.decode(segments, "transition")
    with pytest.raises(T2LMError, match="must be one of"):
        model.decode(segments, "morph")
