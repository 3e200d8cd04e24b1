"""VQ-VAE encoder/decoder: numpy references for conv, upsampling and residual blocks; shapes; receptive field."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from t2lm_jax import T2LMError
from t2lm_jax.configs import vqvae as vqvae_configs
from t2lm_jax.models import (
    Conv1D,
    Decoder,
    Encoder,
    ResBlock,
    VQVAEConfig,
    decoder_code_dependency,
    decoder_receptive_field,
    upsample_nearest,
)


def model_config(arg: str = "tiny", **fields) -> VQVAEConfig:
    """The VQVAEConfig of `vqvae_configs.get_config(arg).model`, the section's `fields` overridden."""
    section = vqvae_configs.get_config(arg).model
    section.update(fields)
    return VQVAEConfig.from_mapping(section)


# ----------------------------------------------------------------------------- numpy references

def np_conv1d(inputs, kernel, bias, stride=1, dilation=1, padding=(0, 0)):
    """Explicit-loop 1-D cross-correlation. inputs [B, T, Ci], kernel [K, Ci, Co], bias [Co]."""
    batch, length, in_channels = inputs.shape
    ksize, _, out_channels = kernel.shape
    pad_lo, pad_hi = padding
    padded = np.zeros((batch, length + pad_lo + pad_hi, in_channels), np.float64)
    padded[:, pad_lo:pad_lo + length] = inputs
    out_length = (padded.shape[1] - dilation * (ksize - 1) - 1) // stride + 1
    out = np.zeros((batch, out_length, out_channels), np.float64)
    for b in range(batch):
        for t in range(out_length):
            for o in range(out_channels):
                acc = float(bias[o])
                for j in range(ksize):
                    src = t * stride + j * dilation
                    for c in range(in_channels):
                        acc += padded[b, src, c] * kernel[j, c, o]
                out[b, t, o] = acc
    return out


def np_upsample_nearest(inputs, factor=2):
    batch, length, channels = inputs.shape
    out = np.zeros((batch, length * factor, channels), inputs.dtype)
    for t in range(length * factor):
        out[:, t] = inputs[:, t // factor]
    return out


def np_relu(x):
    return np.maximum(x, 0.0)


def np_resblock(inputs, params, dilation):
    dil = params["conv_dilated"]["conv"]
    pw = params["conv_pointwise"]["conv"]
    hidden = np_conv1d(np_relu(inputs), np.asarray(dil["kernel"]), np.asarray(dil["bias"]),
                       dilation=dilation, padding=(dilation, dilation))
    hidden = np_conv1d(np_relu(hidden), np.asarray(pw["kernel"]), np.asarray(pw["bias"]))
    return inputs + hidden


def conv_params(kernel, in_ch, out_ch):
    return kernel * in_ch * out_ch + out_ch


def expected_param_count(cfg):
    """Encoder + decoder parameter count from the architecture description, written out independently."""
    w, d, D = cfg.width, cfg.code_dim, cfg.input_dim
    res_stack = cfg.depth * (conv_params(3, w, w) + conv_params(1, w, w))
    encoder = conv_params(3, D, w) + cfg.down_levels * (conv_params(4, w, w) + res_stack) + conv_params(3, w, d)
    decoder = (conv_params(3, d, w) + cfg.down_levels * (res_stack + conv_params(3, w, w))
               + conv_params(3, w, w) + conv_params(3, w, D))
    return encoder, decoder


def count(params):
    return sum(int(np.prod(x.shape)) for x in jax.tree_util.tree_leaves(params))


# ----------------------------------------------------------------------------- layers

@pytest.mark.parametrize("ksize,stride,dilation,padding", [
    (3, 1, 1, 1), (4, 2, 1, 1), (3, 1, 9, 9), (1, 1, 1, 0), (5, 3, 2, (4, 1)), (3, 2, 3, 0),
])
def test_conv1d_matches_numpy_loops(ksize, stride, dilation, padding):
    rng = np.random.default_rng(ksize * 100 + stride * 10 + dilation)
    inputs = rng.normal(size=(2, 23, 3)).astype(np.float32)
    layer = Conv1D(features=4, kernel_size=ksize, stride=stride, dilation=dilation, padding=padding)
    params = layer.init(jax.random.PRNGKey(0), inputs)
    assert params["params"]["conv"]["kernel"].shape == (ksize, 3, 4)
    # Random kernel/bias chosen here (independent of the init) and put into the layer.
    kernel = rng.normal(size=(ksize, 3, 4)).astype(np.float32)
    bias = rng.normal(size=(4,)).astype(np.float32)
    params = {"params": {"conv": {"kernel": jnp.asarray(kernel), "bias": jnp.asarray(bias)}}}
    got = np.asarray(layer.apply(params, inputs))
    pads = (padding, padding) if isinstance(padding, int) else padding
    want = np_conv1d(inputs, kernel, bias, stride=stride, dilation=dilation, padding=pads)
    assert got.shape == want.shape
    np.testing.assert_allclose(got, want, rtol=1e-5, atol=1e-5)


def test_upsample_nearest_matches_numpy():
    inputs = np.random.default_rng(1).normal(size=(2, 7, 5)).astype(np.float32)
    got = np.asarray(upsample_nearest(jnp.asarray(inputs), 2))
    np.testing.assert_array_equal(got, np_upsample_nearest(inputs, 2))


@pytest.mark.parametrize("dilation", [1, 3, 9])
def test_resblock_matches_numpy(dilation):
    inputs = np.random.default_rng(dilation).normal(size=(2, 20, 6)).astype(np.float32)
    block = ResBlock(width=6, dilation=dilation)
    params = block.init(jax.random.PRNGKey(dilation), inputs)
    got = np.asarray(block.apply(params, inputs))
    want = np_resblock(inputs.astype(np.float64), params["params"], dilation)
    np.testing.assert_allclose(got, want, rtol=1e-5, atol=1e-5)


def test_torch_like_init_bounds():
    layer = Conv1D(features=16, kernel_size=3)
    params = layer.init(jax.random.PRNGKey(0), jnp.zeros((1, 8, 10)))["params"]["conv"]
    bound = 1.0 / np.sqrt(3 * 10)
    for leaf in (params["kernel"], params["bias"]):
        assert np.all(np.abs(np.asarray(leaf)) <= bound)
        assert np.max(np.abs(np.asarray(leaf))) > 0.5 * bound


# ----------------------------------------------------------------------------- encoder / decoder

@pytest.fixture(scope="module")
def paper_models():
    cfg = model_config("paper")
    features = jnp.zeros((1, 16, cfg.input_dim))
    enc = Encoder(cfg)
    dec = Decoder(cfg)
    enc_params = enc.init(jax.random.PRNGKey(0), features)
    dec_params = dec.init(jax.random.PRNGKey(1), jnp.zeros((1, 4, cfg.code_dim)))
    return cfg, enc, dec, enc_params, dec_params


@pytest.fixture(scope="module")
def tiny_models():
    cfg = model_config("tiny")
    enc, dec = Encoder(cfg), Decoder(cfg)
    enc_params = enc.init(jax.random.PRNGKey(0), jnp.zeros((1, 16, cfg.input_dim)))
    dec_params = dec.init(jax.random.PRNGKey(1), jnp.zeros((1, 4, cfg.code_dim)))
    return cfg, enc, dec, enc_params, dec_params


def test_configs():
    paper = model_config("paper")
    assert paper == VQVAEConfig()  # the dataclass defaults are the paper's shape
    assert (paper.input_dim, paper.width, paper.code_dim, paper.depth, paper.dilation_growth,
            paper.down_levels, paper.activation) == (263, 512, 512, 3, 3, 2, "relu")
    assert paper.dilations == (9, 3, 1)
    assert paper.frames_per_code == 4
    tiny = model_config("tiny")
    assert (tiny.width, tiny.code_dim, tiny.depth) == (64, 64, 2)
    assert tiny.dilations == (3, 1) and tiny.frames_per_code == 4
    assert VQVAEConfig.from_mapping(dataclasses.asdict(tiny)) == tiny
    with pytest.raises(T2LMError, match="widht"):
        VQVAEConfig.from_mapping({"widht": 3})
    with pytest.raises(AssertionError, match="activation"):  # built in code: a programmer error
        VQVAEConfig(activation="tanh")
    with pytest.raises(AssertionError, match="width"):
        VQVAEConfig(width=0)
    for bad, message in [({"activation": "tanh"}, "VQ-VAE config: activation must be one of .*, got 'tanh'"),
                         ({"width": 0}, "width must be a positive integer, got 0"),
                         ({"down_levels": 1.5}, "down_levels must be a positive integer, got 1.5"),
                         ({"dtype": "int8"}, "dtype must be one of .*, got 'int8'")]:
        with pytest.raises(T2LMError, match=message):  # read from a user (config, model.json)
            VQVAEConfig.from_mapping(bad)


@pytest.mark.parametrize("which", ["paper", "tiny"])
@pytest.mark.parametrize("frames", [4, 196])
def test_shapes(which, frames, paper_models, tiny_models):
    cfg, enc, dec, enc_params, dec_params = paper_models if which == "paper" else tiny_models
    features = jax.random.normal(jax.random.PRNGKey(2), (2, frames, cfg.input_dim))
    latents = enc.apply(enc_params, features)
    assert latents.shape == (2, frames // 4, cfg.code_dim)
    recon = dec.apply(dec_params, latents)
    assert recon.shape == (2, frames, cfg.input_dim)
    assert np.all(np.isfinite(np.asarray(recon)))


def test_frames_not_multiple_of_four(tiny_models):
    cfg, enc, _, enc_params, _ = tiny_models
    with pytest.raises(AssertionError, match="T=42"):
        enc.apply(enc_params, jnp.zeros((1, 42, cfg.input_dim)))
    with pytest.raises(AssertionError, match="multiple of 4"):
        jax.jit(enc.apply)(enc_params, jnp.zeros((1, 6, cfg.input_dim)))


def test_wrong_feature_dim_is_caught(tiny_models):
    cfg, enc, dec, enc_params, dec_params = tiny_models
    with pytest.raises(AssertionError):
        enc.apply(enc_params, jnp.zeros((1, 8, cfg.input_dim + 1)))
    with pytest.raises(AssertionError):
        dec.apply(dec_params, jnp.zeros((1, 2, cfg.code_dim + 1)))


def test_paper_parameter_count(paper_models):
    cfg, _, _, enc_params, dec_params = paper_models
    want_enc, want_dec = expected_param_count(cfg)
    assert count(enc_params) == want_enc == 9_587_200
    assert count(dec_params) == want_dec == 9_849_607
    assert want_enc + want_dec == 19_436_807


def test_tiny_parameter_count(tiny_models):
    cfg, _, _, enc_params, dec_params = tiny_models
    assert (count(enc_params), count(dec_params)) == expected_param_count(cfg)


def test_jit_matches_eager(tiny_models):
    cfg, enc, dec, enc_params, dec_params = tiny_models
    features = jax.random.normal(jax.random.PRNGKey(3), (2, 24, cfg.input_dim))
    roundtrip = lambda ep, dp, x: dec.apply(dp, enc.apply(ep, x))
    eager = roundtrip(enc_params, dec_params, features)
    jitted = jax.jit(roundtrip)(enc_params, dec_params, features)
    np.testing.assert_allclose(np.asarray(jitted), np.asarray(eager), rtol=1e-5, atol=1e-5)


def test_gradients_flow(tiny_models):
    cfg, enc, dec, enc_params, dec_params = tiny_models
    features = jax.random.normal(jax.random.PRNGKey(4), (1, 16, cfg.input_dim))
    loss = lambda ep, dp: jnp.mean(jnp.abs(dec.apply(dp, enc.apply(ep, features)) - features))
    grads = jax.grad(loss, argnums=(0, 1))(enc_params, dec_params)
    assert all(np.any(np.asarray(g) != 0) for g in jax.tree_util.tree_leaves(grads))


# ----------------------------------------------------------------------------- receptive field

def test_receptive_field_values():
    assert decoder_receptive_field(model_config("paper")) == 22
    assert decoder_receptive_field(model_config("tiny")) == 9
    # One level: head convs + up conv reach frames f-3..f+3 = codes -2..+1 (frame 0) / -1..+2 (frame 1);
    # ResStack (3, 1) adds 4, conv_in adds 1.
    assert decoder_receptive_field(model_config(down_levels=1)) == 7
    assert decoder_receptive_field(model_config(depth=3)) == 22  # paper structure at tiny width


IMPULSE_CONFIGS = {
    "paper": model_config("paper"),
    "tiny": model_config("tiny"),
    "tiny_1_level": model_config(down_levels=1),
    "tiny_3_levels": model_config(down_levels=3),
    "tiny_depth_3": model_config(depth=3),
}


def predicted_frames(cfg, step, code_length):
    """Frames f with `step` inside decoder_code_dependency(cfg, f) (shifted by f's own code step)."""
    l = cfg.frames_per_code
    frames = []
    for frame in range(code_length * l):
        first, last = decoder_code_dependency(cfg, frame % l)
        if first + frame // l <= step <= last + frame // l:
            frames.append(frame)
    return np.asarray(frames)


def check_impulse_response(cfg, per_frame, step):
    """per_frame[f] = size of the change of output frame f; checks radius, tightness and the exact frames."""
    radius = decoder_receptive_field(cfg)
    changed_frames = np.flatnonzero(per_frame > 0)
    # Within the radius, and tight: the code steps whose frames changed are exactly step-r .. step+r.
    changed_codes = np.unique(changed_frames // cfg.frames_per_code)
    np.testing.assert_array_equal(changed_codes, np.arange(step - radius, step + radius + 1))
    # Frame-exact: frame f changes iff `step` lies in decoder_code_dependency(cfg, f).
    np.testing.assert_array_equal(changed_frames, predicted_frames(cfg, step, len(per_frame) // cfg.frames_per_code))
    return per_frame[changed_frames].min()


def impulse_setup(cfg, dtype):
    radius = decoder_receptive_field(cfg)
    code_length = 2 * radius + 21
    step = radius + 10  # far enough from both ends that zero padding plays no part
    dec = Decoder(cfg)
    params = dec.init(jax.random.PRNGKey(7), jnp.zeros((1, code_length, cfg.code_dim), dtype))
    params = jax.tree_util.tree_map(lambda x: x.astype(dtype), params)
    latents = jax.random.normal(jax.random.PRNGKey(5), (1, code_length, cfg.code_dim), dtype)
    impulse = jax.random.normal(jax.random.PRNGKey(6), (cfg.code_dim,), dtype)
    return dec, params, latents, impulse, step


@pytest.mark.parametrize("name", sorted(IMPULSE_CONFIGS))
def test_receptive_field_impulse_linearised(name):
    """Random weights; the JVP with a tangent at one code step only (float32: zero tangents stay exactly zero
    outside the field, and inside nothing cancels against the O(1) outputs)."""
    cfg = IMPULSE_CONFIGS[name]
    dec, params, latents, impulse, step = impulse_setup(cfg, jnp.float32)
    tangent = jnp.zeros_like(latents).at[:, step].set(impulse)
    _, response = jax.jit(lambda x, t: jax.jvp(lambda z: dec.apply(params, z), (x,), (t,)))(latents, tangent)
    smallest = check_impulse_response(cfg, np.abs(np.asarray(response[0])).max(axis=-1), step)
    assert smallest > 1e-30


@pytest.mark.parametrize("name", ["tiny", "tiny_depth_3"])
def test_receptive_field_impulse_perturbation(name):
    """Random weights; perturb one code step by a finite amount and compare the outputs. Runs in float64 (slow
    on CPU at paper width, hence tiny width only; tiny_depth_3 has the paper's structure) so that the small changes at the edge of the field stand far
    above round-off."""
    with jax.enable_x64(True):
        cfg = dataclasses.replace(IMPULSE_CONFIGS[name], dtype="float64")
        dec, params, latents, impulse, step = impulse_setup(cfg, jnp.float64)
        apply = jax.jit(dec.apply)
        diff = np.abs(np.asarray(apply(params, latents.at[:, step].add(impulse)))
                      - np.asarray(apply(params, latents)))[0]
    smallest = check_impulse_response(cfg, diff.max(axis=-1), step)
    assert smallest > 1e-12  # float64 round-off is ~1e-16 of the O(1) output scale
