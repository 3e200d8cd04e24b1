"""Metrics writer: JSONL lines plus TensorBoard scalars (tensorboardX, no TensorFlow).

``WORKDIR/metrics.jsonl`` gets one JSON object a line: ``{"step", "wall_time", "split", <metric>: value}`` or,
for messages, ``{"step", "wall_time", "message"}``. ``WORKDIR/tensorboard/`` gets event files with tags
``split/metric``. Both are appended to across resumed runs.
"""

from __future__ import annotations

import json
import math
import os
import time
from pathlib import Path
from typing import Any, Mapping

import jax
import numpy as np

JSONL_FILE = "metrics.jsonl"
TENSORBOARD_SUBDIR = "tensorboard"


def _scalar(value: Any) -> float | None:
    value = np.asarray(jax.device_get(value))
    if value.size != 1 or not (np.issubdtype(value.dtype, np.number) or value.dtype == bool):
        return None
    return float(value.reshape(()))


class MetricsWriter:
    """Appends scalars to the JSONL log and TensorBoard; flushes the JSONL at every write and TensorBoard
    every ``flush_every`` writes or ``flush_secs`` seconds, and both on ``flush``/``close``."""

    def __init__(
        self,
        workdir: str | os.PathLike,
        tensorboard: bool = True,
        flush_every: int = 10,
        flush_secs: float = 30.0,
    ):
        self.workdir = Path(workdir)
        self.workdir.mkdir(parents=True, exist_ok=True)
        self.jsonl_path = self.workdir / JSONL_FILE
        self._jsonl = open(self.jsonl_path, "a", encoding="utf-8")
        self._tb = None
        if tensorboard:
            from tensorboardX import SummaryWriter

            self._tb = SummaryWriter(logdir=str(self.workdir / TENSORBOARD_SUBDIR), flush_secs=int(flush_secs))
        self.flush_every = max(1, int(flush_every))
        self.flush_secs = flush_secs
        self._writes = 0
        self._last_flush = time.monotonic()

    @property
    def tensorboard_dir(self) -> Path:
        return self.workdir / TENSORBOARD_SUBDIR

    def write_scalars(self, step: int, metrics: Mapping[str, Any], split: str = "train") -> dict[str, float]:
        """Writes the scalar entries of ``metrics`` (others are skipped); returns what was written."""
        step = int(step)
        wall_time = time.time()
        scalars = {}
        for key, value in metrics.items():
            scalar = _scalar(value)
            if scalar is not None:
                scalars[str(key)] = scalar
        record = {"step": step, "wall_time": wall_time, "split": split}
        # JSON has no NaN/Inf literals: store them as strings so every line stays valid JSON.
        record.update({k: (v if math.isfinite(v) else str(v)) for k, v in scalars.items()})
        self._jsonl.write(json.dumps(record) + "\n")
        self._jsonl.flush()
        if self._tb is not None:
            for key, value in scalars.items():
                self._tb.add_scalar(f"{split}/{key}", value, global_step=step, walltime=wall_time)
        self._count_write()
        return scalars

    def write_message(self, step: int, message: str) -> None:
        """A text line (e.g. "restored step N from …") in the JSONL log and as TensorBoard text."""
        wall_time = time.time()
        self._jsonl.write(json.dumps({"step": int(step), "wall_time": wall_time, "message": message}) + "\n")
        self._jsonl.flush()
        if self._tb is not None:
            self._tb.add_text("log", message, global_step=int(step), walltime=wall_time)
        self._count_write()

    def _count_write(self) -> None:
        self._writes += 1
        if self._writes % self.flush_every == 0 or time.monotonic() - self._last_flush > self.flush_secs:
            self.flush()

    def flush(self) -> None:
        self._jsonl.flush()
        os.fsync(self._jsonl.fileno())
        if self._tb is not None:
            self._tb.flush()
        self._last_flush = time.monotonic()

    def close(self) -> None:
        if self._jsonl.closed:
            return
        self.flush()
        self._jsonl.close()
        if self._tb is not None:
            self._tb.close()

    def __enter__(self) -> "MetricsWriter":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def read_jsonl(path: str | os.PathLike) -> list[dict]:
    """All records of a JSONL metrics log."""
    with open(path, encoding="utf-8") as f:
        return [json.loads(line) for line in f if line.strip()]


def read_tensorboard_scalars(logdir: str | os.PathLike) -> list[tuple[str, int, float]]:
    """(tag, step, value) of every scalar in the event files under ``logdir``, in file order.

    Parses the TFRecord framing (u64 length, u32 crc, payload, u32 crc) and the Event protobuf that ships with
    tensorboardX; CRCs are not checked.
    """
    import struct

    from tensorboardX.proto import event_pb2

    out = []
    for path in sorted(Path(logdir).rglob("events.out.tfevents.*")):
        data = path.read_bytes()
        offset = 0
        while offset + 12 <= len(data):
            (length,) = struct.unpack("<Q", data[offset : offset + 8])
            payload = data[offset + 12 : offset + 12 + length]
            offset += 12 + length + 4
            if len(payload) < length:
                break  # a record still being written
            event = event_pb2.Event()
            event.ParseFromString(payload)
            for value in event.summary.value:
                if value.WhichOneof("value") == "simple_value":
                    out.append((value.tag, int(event.step), float(value.simple_value)))
    return out
