"""A T2M-GPT VQ-VAE checkpoint as a project VQ-VAE run, for the text-to-code stage and `t2lm export`.

    t2lm import --t2mgpt_vq=net_last.pth --data=HumanML3D --out=runs/t2mgpt_vq
    t2lm train --config=t2m:paper --workdir=runs/t2m --config.vqvae_workdir=runs/t2mgpt_vq

T2M-GPT (Zhang et al. 2023) saves `{'net': state_dict}` of its `HumanVQVAE`: `vqvae.encoder.model.*` and
`vqvae.decoder.*` (1-D convolutions in `nn.Sequential`s) and the EMA codebook `vqvae.quantizer.codebook`
[C, d] with its `code_sum` / `code_count`. Its layout is the project's VQ-VAE (`models.vqvae`) with one book
(K = 1), tensor for tensor:

    encoder.model.0                     encoder/conv_in         conv k3
    encoder.model.{2+i}.0               encoder/down_{i}        conv k4 stride 2
    encoder.model.{2+i}.1.model.{b}     encoder/res_{i}/block_{b}  conv1 -> conv_dilated, conv2 -> conv_pointwise
    encoder.model.{2+L}                 encoder/conv_out
    decoder.model.0                     decoder/conv_in
    decoder.model.{2+i}.0.model.{b}     decoder/res_{i}/block_{b}
    decoder.model.{2+i}.2               decoder/up_{i}          (model.{2+i}.1 is the nearest x2 upsampling)
    decoder.model.{2+L}                 decoder/conv_mid
    decoder.model.{4+L}                 decoder/conv_out
    quantizer.codebook, code_sum, code_count   extra/quantizer/codebooks, embed_sum, cluster_size (book 0)

PyTorch's Conv1d weight [out, in, k] is the transpose of Flax's kernel [k, in, out]. The width, code size,
levels, blocks per level and the feature size come from the tensors; the dilation growth (not stored: it is
the padding of the dilated convs) is T2M-GPT's 3 unless given. The run's normalisation is the Mean/Std of
`--data` (T2M-GPT normalises with the dataset's Mean.npy / Std.npy). torch is needed for this import only.
"""

from __future__ import annotations

import os
import re
from pathlib import Path
from typing import Mapping

import jax
import jax.numpy as jnp
import numpy as np

from t2lm_jax.errors import T2LMError, first_line

PREFIX = "vqvae."


def read_torch_state_dict(path: str | os.PathLike) -> dict[str, np.ndarray]:
    """The tensors of a T2M-GPT checkpoint file (its 'net' entry, or the file itself when it is a state dict),
    as float32 numpy arrays, a 'module.' prefix (DataParallel) removed."""
    path = Path(path)
    if not path.is_file():
        raise T2LMError(f"{path}: no such file")
    try:
        import torch
    except ImportError:
        raise T2LMError("importing a T2M-GPT checkpoint needs torch (python3 -m pip install torch)") from None
    try:
        loaded = torch.load(str(path), map_location="cpu", weights_only=True)
    except Exception as error:  # noqa: BLE001 - pickle / zip / torch errors alike
        raise T2LMError(f"{path}: cannot be read as a PyTorch checkpoint ({first_line(error)})") from None
    state = loaded.get("net", loaded) if isinstance(loaded, Mapping) else None
    if not isinstance(state, Mapping) or not any(str(key).startswith(("vqvae.", "module.vqvae.")) for key in state):
        raise T2LMError(f"{path}: not a T2M-GPT VQ-VAE checkpoint (no 'net' state dict with vqvae.* tensors)")
    return {str(key).removeprefix("module."): value.detach().cpu().numpy().astype(np.float32)
            for key, value in state.items() if hasattr(value, "detach")}


def _count(state: Mapping[str, np.ndarray], pattern: str) -> int:
    regex = re.compile(pattern)
    return len({match.group(1) for key in state if (match := regex.fullmatch(key))})


def t2mgpt_architecture(state: Mapping[str, np.ndarray], where: str) -> dict:
    """The project VQ-VAE model / quantizer fields of a T2M-GPT state dict (see the module doc)."""
    try:
        stem = state[PREFIX + "encoder.model.0.weight"]
        levels = _count(state, re.escape(PREFIX) + r"encoder\.model\.(\d+)\.0\.weight")
        blocks = _count(state, re.escape(PREFIX) + r"encoder\.model\.2\.1\.model\.(\d+)\.conv1\.weight")
        code_dim = state[PREFIX + f"encoder.model.{2 + levels}.weight"].shape[0]
        codebook = state[PREFIX + "quantizer.codebook"]
    except KeyError as error:
        raise T2LMError(f"{where}: missing tensor {error.args[0]} of T2M-GPT's VQ-VAE layout") from None
    if levels < 1 or blocks < 1 or codebook.ndim != 2 or codebook.shape[1] != code_dim:
        raise T2LMError(f"{where}: unexpected T2M-GPT layout ({levels} levels, {blocks} blocks, codebook "
                        f"{codebook.shape}, code size {code_dim})")
    return {"model": {"input_dim": int(stem.shape[1]), "width": int(stem.shape[0]), "code_dim": int(code_dim),
                      "depth": blocks, "down_levels": levels},
            "quantizer": {"num_books": 1, "codebook_size": int(codebook.shape[0]), "ema": True}}


def _conv(state: Mapping[str, np.ndarray], name: str, used: set) -> dict:
    weight, bias = PREFIX + name + ".weight", PREFIX + name + ".bias"
    used.update((weight, bias))
    return {"conv": {"kernel": jnp.asarray(np.transpose(state[weight], (2, 1, 0))), "bias": jnp.asarray(state[bias])}}


def t2mgpt_to_project(state: Mapping[str, np.ndarray], vqvae, where: str) -> tuple[dict, dict]:
    """(params, extra) of the project's `vqvae` (one EMA book) holding the T2M-GPT tensors of `state`; every
    tensor is used, and each one's shape is checked against the project's."""
    used: set = set()
    levels, blocks = vqvae.model.down_levels, vqvae.model.depth

    def stack(prefix: str) -> dict:
        return {f"block_{b}": {"conv_dilated": _conv(state, f"{prefix}.model.{b}.conv1", used),
                               "conv_pointwise": _conv(state, f"{prefix}.model.{b}.conv2", used)}
                for b in range(blocks)}

    encoder = {"conv_in": _conv(state, "encoder.model.0", used),
               "conv_out": _conv(state, f"encoder.model.{2 + levels}", used)}
    decoder = {"conv_in": _conv(state, "decoder.model.0", used),
               "conv_mid": _conv(state, f"decoder.model.{2 + levels}", used),
               "conv_out": _conv(state, f"decoder.model.{4 + levels}", used)}
    for level in range(levels):
        encoder[f"down_{level}"] = _conv(state, f"encoder.model.{2 + level}.0", used)
        encoder[f"res_{level}"] = stack(f"encoder.model.{2 + level}.1")
        decoder[f"res_{level}"] = stack(f"decoder.model.{2 + level}.0")
        decoder[f"up_{level}"] = _conv(state, f"decoder.model.{2 + level}.2", used)
    params = {"encoder": encoder, "decoder": decoder}
    codebook = state[PREFIX + "quantizer.codebook"]
    size = codebook.shape[0]
    code_sum = state.get(PREFIX + "quantizer.code_sum", codebook)
    code_count = state.get(PREFIX + "quantizer.code_count", np.ones(size, np.float32))
    used.update(PREFIX + f"quantizer.{name}" for name in ("codebook", "code_sum", "code_count"))
    extra = {"quantizer": {"codebooks": jnp.asarray(codebook[None]), "embed_sum": jnp.asarray(code_sum[None]),
                           "cluster_size": jnp.asarray(code_count[None]), "initialised": jnp.asarray(True)}}
    left = sorted(key for key in state if key.startswith(PREFIX) and key not in used)
    if left:
        raise T2LMError(f"{where}: tensors the project's VQ-VAE has no place for: {left[:5]}")
    want_params, want_extra = jax.eval_shape(vqvae.init, jax.random.PRNGKey(0))
    for name, got, want in (("params", params, want_params), ("extra", extra, want_extra)):
        got_shapes = jax.tree.map(lambda leaf: (tuple(leaf.shape), jnp.dtype(leaf.dtype)), got)
        want_shapes = jax.tree.map(lambda leaf: (tuple(leaf.shape), jnp.dtype(leaf.dtype)), want)
        if got_shapes != want_shapes:
            raise T2LMError(f"{where}: the converted {name} do not fit the project's VQ-VAE")
    return params, extra


def import_t2mgpt_vqvae(checkpoint: str | os.PathLike, data_root: str | os.PathLike, out: str | os.PathLike,
                        overwrite: bool = False, dilation_growth: int = 3) -> Path:
    """Writes the VQ-VAE run OUT (config.json + an Orbax checkpoint of step 0) of a T2M-GPT checkpoint, with
    the Mean/Std of `data_root`; the folder appears complete or not at all. Returns OUT."""
    from t2lm_jax.configs import vqvae as vqvae_configs
    from t2lm_jax.data.humanml3d import read_mean_std
    from t2lm_jax.files import check_output_folder, staged_folder
    from t2lm_jax.train.checkpoint import Checkpointer
    from t2lm_jax.train.mesh import make_mesh
    from t2lm_jax.train.state import create_train_state, optimizer_from_config
    from t2lm_jax.train.vqvae import build_vqvae

    out = check_output_folder(out, overwrite, "--out")
    state = read_torch_state_dict(checkpoint)
    architecture = t2mgpt_architecture(state, str(checkpoint))
    config = vqvae_configs.get_config("paper")
    config.model.update(architecture["model"], dilation_growth=int(dilation_growth))
    config.quantizer.update(architecture["quantizer"])
    config.data.root = str(Path(data_root).absolute())
    config.train.total_steps = 0
    vqvae = build_vqvae(config)
    read_mean_std(config.data.root, (vqvae.model.input_dim + 1) // 12)  # the normalisation must be there
    params, extra = t2mgpt_to_project(state, vqvae, str(checkpoint))
    optimizer, _ = optimizer_from_config(config.optim)
    train_state, _ = create_train_state(lambda rng: (params, extra), optimizer, jax.random.PRNGKey(config.seed),
                                        make_mesh())
    with staged_folder(out, overwrite, what="--out") as staging:
        config.t2mgpt_checkpoint = str(Path(checkpoint).absolute())
        with Checkpointer(staging, every=0, keep=1, config=config, async_save=False) as checkpointer:
            checkpointer.save(0, train_state, force=True)
    return Path(out)


__all__ = ["import_t2mgpt_vqvae", "read_torch_state_dict", "t2mgpt_architecture", "t2mgpt_to_project"]
