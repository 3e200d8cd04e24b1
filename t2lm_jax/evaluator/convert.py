"""Import of the official PyTorch evaluator checkpoint, and a torch-free safetensors copy of the converted weights.

The official file (``checkpoints/t2m/text_mot_match/model/finest.tar``) is a torch-saved dict whose entries
``text_encoder``, ``motion_encoder`` and ``movement_encoder`` are state dicts of the reference modules; other
entries (epoch, optimizer states) are ignored. Tensor names of the reference:

movement_encoder: ``main.0.{weight,bias}`` (Conv1d [out, in, k]), ``main.3.{weight,bias}``, ``out_net.*``.
motion_encoder / text_encoder: ``hidden`` [2, 1, H] (initial GRU state), ``input_emb.*``, (text only)
``pos_emb.*``, ``gru.{weight_ih,weight_hh,bias_ih,bias_hh}_l0[_reverse]`` (gate rows r, z, n), and
``output_net.0.*`` (linear), ``output_net.1.*`` (LayerNorm), ``output_net.3.*`` (linear).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, Callable, Mapping

import numpy as np
from flax import traverse_util

from t2lm_jax.errors import T2LMError, first_line
from t2lm_jax.files import read_json
from t2lm_jax.evaluator.model import NUM_GATES, EvaluatorConfig, parameter_shapes

ENCODER_NAMES = ("text_encoder", "motion_encoder", "movement_encoder")
WEIGHTS_FILE = "evaluator.safetensors"
CONFIG_FILE = "evaluator_config.json"

Converter = Callable[[np.ndarray], np.ndarray]


def _linear(array: np.ndarray) -> np.ndarray:
    """torch Linear weight [out, in] → Flax Dense kernel [in, out]."""
    return array.T


def _conv(array: np.ndarray) -> np.ndarray:
    """torch Conv1d weight [out, in, k] → Flax Conv kernel [k, in, out]."""
    return np.transpose(array, (2, 1, 0))


def _identity(array: np.ndarray) -> np.ndarray:
    return array


def _tensor_map(encoder: str) -> dict[str, tuple[tuple[str, ...], Converter]]:
    """PyTorch tensor name → (Flax path, converter) for the parts that are not the GRU."""
    if encoder == "movement_encoder":
        mapping = {}
        for torch_index, flax_name in (("0", "conv_0"), ("3", "conv_1")):
            mapping[f"main.{torch_index}.weight"] = ((flax_name, "kernel"), _conv)
            mapping[f"main.{torch_index}.bias"] = ((flax_name, "bias"), _identity)
        mapping["out_net.weight"] = (("out_net", "kernel"), _linear)
        mapping["out_net.bias"] = (("out_net", "bias"), _identity)
        return mapping
    mapping = {
        "input_emb.weight": (("input_emb", "kernel"), _linear),
        "input_emb.bias": (("input_emb", "bias"), _identity),
        "output_net.0.weight": (("output_net", "dense_in", "kernel"), _linear),
        "output_net.0.bias": (("output_net", "dense_in", "bias"), _identity),
        "output_net.1.weight": (("output_net", "layer_norm", "scale"), _identity),
        "output_net.1.bias": (("output_net", "layer_norm", "bias"), _identity),
        "output_net.3.weight": (("output_net", "dense_out", "kernel"), _linear),
        "output_net.3.bias": (("output_net", "dense_out", "bias"), _identity),
    }
    if encoder == "text_encoder":
        mapping["pos_emb.weight"] = (("pos_emb", "kernel"), _linear)
        mapping["pos_emb.bias"] = (("pos_emb", "bias"), _identity)
    return mapping


_GRU_TENSORS = ("hidden", "gru.weight_ih_l0", "gru.weight_hh_l0", "gru.bias_ih_l0", "gru.bias_hh_l0",
                "gru.weight_ih_l0_reverse", "gru.weight_hh_l0_reverse", "gru.bias_ih_l0_reverse",
                "gru.bias_hh_l0_reverse")


def _split_gates_weight(weight: np.ndarray) -> np.ndarray:
    """torch GRU weight [3H, in] (rows r, z, n) → [3, in, H]."""
    rows, columns = weight.shape
    return np.transpose(weight.reshape(NUM_GATES, rows // NUM_GATES, columns), (0, 2, 1))


def _split_gates_bias(bias: np.ndarray) -> np.ndarray:
    """torch GRU bias [3H] → [3, H]."""
    return bias.reshape(NUM_GATES, bias.shape[0] // NUM_GATES)


def _gru_params(state: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
    """The Flax `BidirectionalGRU` parameters from a reference state dict (forward/backward stacked)."""
    def stacked(name: str, split: Converter) -> np.ndarray:
        return np.stack([split(state[f"gru.{name}_l0"]), split(state[f"gru.{name}_l0_reverse"])])

    hidden = state["hidden"]
    return {
        "input_kernel": stacked("weight_ih", _split_gates_weight),
        "input_bias": stacked("bias_ih", _split_gates_bias),
        "hidden_kernel": stacked("weight_hh", _split_gates_weight),
        "hidden_bias": stacked("bias_hh", _split_gates_bias),
        "initial_hidden": hidden.reshape(hidden.shape[0], hidden.shape[-1]),
    }


def _shape_of(state: Mapping[str, np.ndarray], encoder: str, name: str, rank: int, path: Path) -> tuple:
    if name not in state:
        raise T2LMError(f"evaluator checkpoint {path}: {encoder} has no tensor {name!r}")
    shape = tuple(state[name].shape)
    if len(shape) != rank:
        raise T2LMError(f"evaluator checkpoint {path}: {encoder}.{name} has shape {shape}, expected rank {rank}")
    return shape


def infer_config(states: Mapping[str, Mapping[str, np.ndarray]], path: Path, unit_length: int = 4,
                 max_text_len: int = 20) -> EvaluatorConfig:
    """The widths of the evaluator stored in `states` (the three state dicts); unit_length and max_text_len
    are not stored in the weights and come from the arguments."""
    first_conv = _shape_of(states["movement_encoder"], "movement_encoder", "main.0.weight", 3, path)
    second_conv = _shape_of(states["movement_encoder"], "movement_encoder", "main.3.weight", 3, path)
    motion_input = _shape_of(states["motion_encoder"], "motion_encoder", "input_emb.weight", 2, path)
    motion_output = _shape_of(states["motion_encoder"], "motion_encoder", "output_net.3.weight", 2, path)
    text_input = _shape_of(states["text_encoder"], "text_encoder", "input_emb.weight", 2, path)
    text_pos = _shape_of(states["text_encoder"], "text_encoder", "pos_emb.weight", 2, path)
    text_output = _shape_of(states["text_encoder"], "text_encoder", "output_net.3.weight", 2, path)
    if text_output[0] != motion_output[0]:
        raise T2LMError(f"evaluator checkpoint {path}: text and motion embeddings differ in size "
                        f"({text_output[0]} vs {motion_output[0]})")
    return EvaluatorConfig(
        dim_pose=first_conv[1] + 4,
        dim_movement_enc_hidden=first_conv[0],
        dim_movement_latent=second_conv[0],
        dim_motion_hidden=motion_input[0],
        dim_coemb_hidden=motion_output[0],
        dim_text_hidden=text_input[0],
        dim_word=text_input[1],
        dim_pos_ohot=text_pos[1],
        unit_length=unit_length,
        max_text_len=max_text_len,
    )


def _flat(tree) -> dict[tuple[str, ...], Any]:
    return traverse_util.flatten_dict(tree)


def _nest(flat: Mapping[tuple[str, ...], np.ndarray]) -> dict:
    return traverse_util.unflatten_dict(dict(flat))


def expected_shapes(config: EvaluatorConfig) -> dict[tuple[str, ...], tuple[int, ...]]:
    """Flax parameter path → shape for `config` (computed without allocating the parameters)."""
    return {key: tuple(leaf.shape) for key, leaf in _flat(parameter_shapes(config)).items()}


def _check_against(flat: Mapping[tuple[str, ...], np.ndarray], config: EvaluatorConfig, where: str) -> None:
    expected = expected_shapes(config)
    missing = sorted(set(expected) - set(flat))
    if missing:
        raise T2LMError(f"{where}: missing parameter {'/'.join(missing[0])}")
    unexpected = sorted(set(flat) - set(expected))
    if unexpected:
        raise T2LMError(f"{where}: unexpected parameter {'/'.join(unexpected[0])}")
    for key, shape in expected.items():
        if tuple(flat[key].shape) != shape:
            raise T2LMError(f"{where}: parameter {'/'.join(key)} has shape {tuple(flat[key].shape)}, expected "
                            f"{shape}")


def convert_state_dicts(states: Mapping[str, Mapping[str, Any]], path: Path | str = "<memory>", *,
                        unit_length: int = 4, max_text_len: int = 20) -> tuple[EvaluatorConfig, dict]:
    """(config, Flax params) from the three reference state dicts (tensors or numpy arrays).

    Missing or unexpected tensor names and wrong shapes raise T2LMError naming the key and `path`.
    """
    path = Path(path)
    numpy_states: dict[str, dict[str, np.ndarray]] = {}
    for encoder in ENCODER_NAMES:
        if encoder not in states:
            raise T2LMError(f"evaluator checkpoint {path}: no entry {encoder!r} (found {sorted(states)})")
        state = states[encoder]
        if not isinstance(state, Mapping):
            raise T2LMError(f"evaluator checkpoint {path}: entry {encoder!r} is not a state dict")
        numpy_states[encoder] = {name: _to_numpy(tensor, f"{encoder}.{name}", path)
                                 for name, tensor in state.items()}

    for encoder in ENCODER_NAMES:
        state = numpy_states[encoder]
        known = set(_tensor_map(encoder))
        if encoder != "movement_encoder":
            known |= set(_GRU_TENSORS)
        for name in sorted(known):
            if name not in state:
                raise T2LMError(f"evaluator checkpoint {path}: {encoder} has no tensor {name!r}")
        for name in sorted(state):
            if name not in known:
                raise T2LMError(f"evaluator checkpoint {path}: unexpected tensor {encoder}.{name}")

    config = infer_config(numpy_states, path, unit_length=unit_length, max_text_len=max_text_len)
    flat: dict[tuple[str, ...], np.ndarray] = {}
    for encoder in ENCODER_NAMES:
        state = numpy_states[encoder]
        for name, (flax_path, convert) in _tensor_map(encoder).items():
            flat[(encoder,) + flax_path] = np.ascontiguousarray(convert(state[name]), dtype=np.float32)
        if encoder != "movement_encoder":
            hidden_shape = state["hidden"].shape
            if len(hidden_shape) != 3 or hidden_shape[0] != 2 or hidden_shape[1] != 1:
                raise T2LMError(f"evaluator checkpoint {path}: {encoder}.hidden has shape {hidden_shape}, "
                                f"expected (2, 1, H)")
            for gru_name in _GRU_TENSORS[1:]:
                if state[gru_name].shape[0] % NUM_GATES:
                    raise T2LMError(f"evaluator checkpoint {path}: {encoder}.{gru_name} has shape "
                                    f"{state[gru_name].shape}; its first axis is not 3 gates")
            for name, array in _gru_params(state).items():
                flat[(encoder, "gru", name)] = np.ascontiguousarray(array, dtype=np.float32)
    _check_against(flat, config, f"evaluator checkpoint {path}")
    return config, _nest(flat)


def _to_numpy(tensor, name: str, path: Path) -> np.ndarray:
    if hasattr(tensor, "detach"):  # a torch tensor
        tensor = tensor.detach().cpu().float().numpy()
    array = np.asarray(tensor)
    if not np.issubdtype(array.dtype, np.floating):
        raise T2LMError(f"evaluator checkpoint {path}: tensor {name} has dtype {array.dtype}, expected floats")
    return array.astype(np.float32)


def load_official_evaluator(path: Path | str, *, unit_length: int = 4, max_text_len: int = 20,
                            allow_pickle: bool = False) -> tuple[EvaluatorConfig, dict]:
    """(EvaluatorConfig, Flax params) from the official torch-saved evaluator checkpoint at `path`.

    Widths are inferred from the tensor shapes. The file is read with ``torch.load(weights_only=True)``; a file
    that needs full unpickling is refused unless `allow_pickle=True` (only for files you trust). torch is
    needed only here.
    """
    path = Path(path)
    try:
        import torch
    except ImportError:
        raise T2LMError(f"reading the PyTorch evaluator checkpoint {path} needs torch: pip install torch") from None
    if not path.is_file():
        raise T2LMError(f"evaluator checkpoint {path} does not exist")
    try:
        checkpoint = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as error:  # torch raises UnpicklingError, RuntimeError, EOFError... for unreadable files
        message = str(error)
        if "weights only load failed" not in message.lower():
            raise T2LMError(f"evaluator checkpoint {path} cannot be read: {first_line(error, limit=None)}") from None
        if not allow_pickle:
            raise T2LMError(f"evaluator checkpoint {path} holds more than tensors and plain containers and needs "
                            f"full unpickling; pass allow_pickle=True only if you trust the file") from None
        try:
            checkpoint = torch.load(path, map_location="cpu", weights_only=False)
        except Exception as second_error:
            reason = first_line(second_error, limit=None)
            raise T2LMError(f"evaluator checkpoint {path} cannot be read: {reason}") from None
    if not isinstance(checkpoint, Mapping):
        raise T2LMError(f"evaluator checkpoint {path} holds a {type(checkpoint).__name__}, expected a dict with "
                        f"{list(ENCODER_NAMES)}")
    return convert_state_dicts(checkpoint, path, unit_length=unit_length, max_text_len=max_text_len)


def save_flax_evaluator(path: Path | str, config: EvaluatorConfig, params: Mapping[str, Any]) -> Path:
    """Write `params` to ``path/evaluator.safetensors`` and `config` to ``path/evaluator_config.json``.

    `path` is a folder (created if missing). Returns the folder.
    """
    from safetensors.numpy import save_file

    folder = Path(path)
    flat = {key: np.ascontiguousarray(np.asarray(leaf), dtype=np.float32) for key, leaf in _flat(params).items()}
    _check_against(flat, config, f"evaluator parameters to save in {folder}")
    folder.mkdir(parents=True, exist_ok=True)
    save_file({"/".join(key): array for key, array in flat.items()}, str(folder / WEIGHTS_FILE))
    (folder / CONFIG_FILE).write_text(json.dumps(config.to_dict(), indent=2, sort_keys=True) + "\n")
    return folder


def load_flax_evaluator(path: Path | str) -> tuple[EvaluatorConfig, dict]:
    """(EvaluatorConfig, params) written by `save_flax_evaluator` to the folder `path`; needs no torch."""
    from safetensors import SafetensorError
    from safetensors.numpy import load_file

    folder = Path(path)
    config_path, weights_path = folder / CONFIG_FILE, folder / WEIGHTS_FILE
    for required in (config_path, weights_path):
        if not required.is_file():
            raise T2LMError(f"evaluator folder {folder}: missing {required.name} ({required})")
    config_dict = read_json(config_path, "evaluator config")
    config = EvaluatorConfig.from_dict(config_dict, what=f"evaluator {config_path}")
    try:
        tensors = load_file(str(weights_path))
    except (SafetensorError, OSError) as error:
        raise T2LMError(f"evaluator weights {weights_path} cannot be read: {error}") from None
    flat = {tuple(name.split("/")): np.asarray(array, dtype=np.float32) for name, array in tensors.items()}
    _check_against(flat, config, f"evaluator weights {weights_path}")
    return config, _nest(flat)
