"""Device mesh, batch sharding and the parameter sharding rule.

One mesh axis (``"data"`` by default): the batch is split over it; parameters are replicated unless a leaf is
big enough (``min_size`` elements) for its largest divisible axis to be split over the same axis (FSDP-style).
"""

from __future__ import annotations

from typing import Any

import jax
import numpy as np
from jax.sharding import Mesh, NamedSharding, PartitionSpec as P

from t2lm_jax.errors import T2LMError

DATA_AXIS = "data"


def make_mesh(num_devices: int | None = None, axis: str = DATA_AXIS) -> Mesh:
    """A 1-D mesh over the first ``num_devices`` devices (all of them when None), axis named ``axis``."""
    devices = jax.devices()
    if num_devices is None:
        num_devices = len(devices)
    if not 1 <= num_devices <= len(devices):
        raise T2LMError(f"num_devices={num_devices}: there are {len(devices)} device(s)")
    return Mesh(np.asarray(devices[:num_devices]), (axis,))


def replicated(mesh: Mesh) -> NamedSharding:
    """A sharding that puts a full copy on every device of ``mesh``."""
    return NamedSharding(mesh, P())


def batch_sharding(mesh: Mesh, axis: str = DATA_AXIS) -> NamedSharding:
    """Leading (batch) axis split over ``axis``; the other axes whole."""
    return NamedSharding(mesh, P(axis))


def shard_batch(batch: Any, mesh: Mesh, axis: str = DATA_AXIS) -> Any:
    """Puts every leaf of a batch on the mesh, leading axis split over ``axis``.

    In one process the leaves are the whole batch. When the mesh spans several processes each process passes
    only its own rows (`t2lm_jax.train.distributed.local_rows`) and gets the global array
    (`jax.make_array_from_process_local_data`). Raises T2LMError when a leaf's leading size is not a multiple
    of the devices it is split over.
    """
    num_shards = mesh.shape[axis]
    sharding = batch_sharding(mesh, axis)
    processes = len({device.process_index for device in mesh.devices.flat})
    local_shards = num_shards // processes

    def put(path, leaf):
        if processes > 1:
            leaf = np.asarray(leaf)
            if leaf.ndim == 0 or leaf.shape[0] % local_shards:
                raise T2LMError(
                    f"batch leaf {jax.tree_util.keystr(path)} has shape {tuple(leaf.shape)}: this process's rows "
                    f"must be a multiple of its {local_shards} devices on mesh axis {axis!r}")
            return jax.make_array_from_process_local_data(sharding, leaf)
        leaf = np.asarray(leaf) if not isinstance(leaf, jax.Array) else leaf
        if leaf.ndim == 0 or leaf.shape[0] % num_shards:
            raise T2LMError(
                f"batch leaf {jax.tree_util.keystr(path)} has shape {tuple(leaf.shape)}: its leading (batch) size "
                f"must be a multiple of the {num_shards} devices on mesh axis {axis!r}"
            )
        return jax.device_put(leaf, sharding)

    return jax.tree_util.tree_map_with_path(put, batch)


def _leaf_spec(shape: tuple[int, ...], num_shards: int, min_size: int | None, axis: str) -> P:
    if min_size is None or num_shards == 1 or len(shape) < 2 or int(np.prod(shape)) < min_size:
        return P()
    # Largest axis first; ties go to the later axis (output features of a kernel).
    for dim in sorted(range(len(shape)), key=lambda d: (shape[d], d), reverse=True):
        if shape[dim] % num_shards == 0:
            spec = [None] * len(shape)
            spec[dim] = axis
            return P(*spec)
    return P()


def param_sharding(params_shape: Any, mesh: Mesh, min_size: int | None = None, axis: str = DATA_AXIS) -> Any:
    """Shardings for a pytree of arrays or ShapeDtypeStructs.

    Default (``min_size=None``): everything replicated. With ``min_size``, a leaf of rank ≥ 2 with at least that
    many elements has its largest axis that divides evenly split over ``axis``; other leaves are replicated.
    The rule depends on shapes only, so optimizer moments get the sharding of their parameter.
    """
    num_shards = mesh.shape[axis]
    return jax.tree.map(
        lambda leaf: NamedSharding(mesh, _leaf_spec(tuple(leaf.shape), num_shards, min_size, axis)), params_shape
    )
