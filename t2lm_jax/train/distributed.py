"""Training across processes on JAX's distributed runtime: start-up, who writes, which batch rows are whose.

One process per host (or per GPU group) runs the same program; `jax.distributed.initialize` connects them,
after which `jax.devices()` lists every process's devices and the one-axis training mesh
(`t2lm_jax.train.mesh.make_mesh`) spans them all. Every jitted step then runs on all processes at once (XLA's
collectives: NCCL on GPUs, ICI on TPUs, Gloo between CPU processes), each process feeding its own rows of the
global batch (`local_rows`). The global batch is the same whatever the process count: every process draws the
whole batch's random numbers from (seed, step) and builds only its rows.

Writing: checkpoints are written by all processes together (Orbax coordinates them; the primary process writes
the metadata); the workdir lock, config.json, metrics.jsonl, TensorBoard events, progress bars and console lines
come from process 0 only (`is_primary`).
"""

from __future__ import annotations

import logging
import os

import jax
import numpy as np

from t2lm_jax.errors import T2LMError

logger = logging.getLogger("t2lm_jax.train")

# Environment variables by which a cluster launcher announces a multi-process job that
# `jax.distributed.initialize()` configures itself from (JAX's own cluster detection).
_CLUSTER_SIGNS = (
    ("SLURM_NTASKS", "Slurm"),
    ("OMPI_COMM_WORLD_SIZE", "Open MPI"),
    ("PMI_SIZE", "MPICH / Intel MPI"),
)


def detected_cluster() -> str | None:
    """The name of the multi-process launcher this process was started by (Slurm with more than one task, Open
    MPI, MPICH, a multi-host Cloud TPU slice), or None."""
    for variable, name in _CLUSTER_SIGNS:
        value = os.environ.get(variable, "")
        if value.isdigit() and int(value) > 1:
            return name
    hosts = os.environ.get("TPU_WORKER_HOSTNAMES", "")
    if "," in hosts:
        return "Cloud TPU slice"
    return None


def initialize(coordinator_address: str | None = None, num_processes: int | None = None,
               process_id: int | None = None) -> int:
    """Connects this process to the others; returns the process count (1: nothing was done).

    With all three arguments: `jax.distributed.initialize(coordinator_address, num_processes, process_id)`
    (process 0 serves the coordinator at HOST:PORT). With none: on a cluster `detected_cluster` recognises,
    `jax.distributed.initialize()` (JAX reads the launcher's environment); otherwise one process. Call it before
    anything touches the devices. T2LMError for a partial or invalid set of values.
    """
    given = {"--coordinator_address": coordinator_address, "--num_processes": num_processes,
             "--process_id": process_id}
    if all(value is None for value in given.values()):
        cluster = detected_cluster()
        if cluster is None:
            return 1
        logger.info("multi-process job started by %s: jax.distributed.initialize() from its environment", cluster)
        jax.distributed.initialize()
        return jax.process_count()
    missing = [flag for flag, value in given.items() if value is None]
    if missing:
        raise T2LMError(f"{', '.join(missing)} missing: a multi-process run needs --coordinator_address, "
                        f"--num_processes and --process_id together")
    host, _, port = str(coordinator_address).rpartition(":")
    if not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise T2LMError(f"--coordinator_address={coordinator_address!r}: expected HOST:PORT (process 0 listens "
                        f"there)")
    if isinstance(num_processes, bool) or int(num_processes) < 1:
        raise T2LMError(f"--num_processes={num_processes!r} must be a positive integer")
    if isinstance(process_id, bool) or not 0 <= int(process_id) < int(num_processes):
        raise T2LMError(f"--process_id={process_id!r} must be in 0..{int(num_processes) - 1} "
                        f"(--num_processes={num_processes})")
    if int(num_processes) == 1:
        return 1
    jax.distributed.initialize(coordinator_address, int(num_processes), int(process_id))
    return jax.process_count()


def is_primary() -> bool:
    """Whether this is process 0: the one that writes logs, metrics and the workdir's own files."""
    return jax.process_index() == 0


def local_rows(sharding: jax.sharding.Sharding, batch_size: int) -> slice:
    """The rows of a global batch of `batch_size` (leading axis split by `sharding`) that this process's
    devices hold: one contiguous range, in device order. All rows in a single process."""
    indices = sharding.addressable_devices_indices_map((batch_size,))
    starts = sorted({(index[0].start or 0, batch_size if index[0].stop is None else index[0].stop)
                     for index in indices.values()})
    first, last = starts[0][0], starts[-1][1]
    covered = sum(stop - start for start, stop in starts)
    if covered != last - first:
        raise T2LMError(f"this process's devices hold rows {starts} of the batch: not one contiguous range; the "
                        f"mesh must list each process's devices together (jax.devices() order)")
    return slice(first, last)


def any_process(flag: bool) -> bool:
    """True when `flag` is true on any process (a collective: every process must call it at the same point)."""
    if jax.process_count() == 1:
        return bool(flag)
    from jax.experimental import multihost_utils

    return bool(np.any(multihost_utils.process_allgather(np.int32(bool(flag)))))


def sync(name: str) -> None:
    """Waits until every process reaches this point (no-op in one process)."""
    if jax.process_count() > 1:
        from jax.experimental import multihost_utils

        multihost_utils.sync_global_devices(name)


def free_local_port() -> int:
    """A TCP port on localhost that nothing listens on now (for a local coordinator)."""
    import socket

    with socket.socket() as sock:
        sock.bind(("localhost", 0))
        return sock.getsockname()[1]


def launch_local(args: list[str], processes: int, devices_per_process: int, timeout: float | None = None,
                 cwd: str | os.PathLike | None = None) -> list[str]:
    """Runs `t2lm ARGS` as `processes` processes on this machine, each with `devices_per_process` CPU devices,
    connected through a coordinator on a free localhost port (one process: no coordinator); waits for all and
    returns their stderr texts, process 0 first. T2LMError naming the process and the end of its stderr when
    one fails. For trying multi-process runs (and testing them) without a cluster."""
    import subprocess
    import sys

    env = dict(os.environ, XLA_FLAGS=f"--xla_force_host_platform_device_count={devices_per_process}",
               JAX_PLATFORMS="cpu")
    port = free_local_port()
    flags = [[]] if processes == 1 else [
        [f"--coordinator_address=localhost:{port}", f"--num_processes={processes}", f"--process_id={index}"]
        for index in range(processes)]
    running = [subprocess.Popen([sys.executable, "-m", "t2lm_jax.cli", *args, *extra], cwd=cwd, env=env,
                                stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True) for extra in flags]
    errors = []
    try:
        for index, proc in enumerate(running):
            _, err = proc.communicate(timeout=timeout)
            errors.append(err)
            if proc.returncode:
                raise T2LMError(f"process {index} of {processes} exited with {proc.returncode}: "
                                f"{err.strip()[-2000:]}")
    finally:
        for proc in running:
            if proc.poll() is None:
                proc.kill()
    return errors
