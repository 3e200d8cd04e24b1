"""Where the text-to-code train step's time goes: one profiled update (jax.profiler, perfetto trace), its XLA ops
grouped by the model operation they come from (forward or backward, by XLA's op_name metadata).

    python3 experiments/bench/t2m_step_profile.py [--config paper] [--batch 64] [--out FILE]

The update is t2m_step.build_step's (random data, the stage's loss with corruption and dropout); it runs once
to compile and once more before the profiled step. Op times are the durations the profiler records for each XLA
op (on 2 threads ops can overlap, so their sum may exceed the step's wall time). Writes a markdown table
(default experiments/results/t2m_step_profile.md).
"""

from __future__ import annotations

import argparse
import collections
import gzip
import json
import re
import tempfile
import time
from pathlib import Path

import jax
from t2m_step import build_step

OP_LINE = re.compile(r"%([\w.-]+) = \S+ [a-z-]+\(")
OP_NAME = re.compile(r'op_name="([^"]+)"')


def op_sources(hlo_text: str) -> dict[str, str]:
    """XLA op name -> "forward|backward <module>/<operation>" of the compiled program's text."""
    sources = {}
    for line in hlo_text.splitlines():
        op, name = OP_LINE.search(line), OP_NAME.search(line)
        if op and name:
            parts = name.group(1).split("/")
            backward = any(part.startswith("transpose") for part in parts)
            sources[op.group(1)] = ("backward " if backward else "forward ") + "/".join(parts[-2:])
    return sources


def kind(source: str) -> str:
    """A coarse class of an operation: matmul, dropout, layer norm, GELU, attention softmax, optimizer, other."""
    if "dot_general" in source:
        return "matmul"
    for word, label in (("dropout", "dropout"), ("_uniform", "dropout"), ("ln_", "layer norm"),
                        ("erf", "GELU"), ("attn.attend", "attention softmax"), ("update", "optimizer")):
        if word in source:
            return label
    return "other"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--config", default="paper", choices=["paper", "tiny", "demo"])
    parser.add_argument("--batch", type=int, default=64)
    parser.add_argument("--out", default="experiments/results/t2m_step_profile.md")
    args = parser.parse_args()
    update, state, batch, cfg, config, mesh = build_step(args.config, args.batch)
    compiled = update.lower(state, batch).compile()
    cost = compiled.cost_analysis()
    cost = cost[0] if isinstance(cost, (list, tuple)) else cost
    sources = op_sources(compiled.as_text())
    for _ in range(2):
        state, metrics = update(state, batch)
        jax.block_until_ready(metrics)
    with tempfile.TemporaryDirectory() as folder:
        start = time.perf_counter()
        jax.profiler.start_trace(folder, create_perfetto_trace=True)
        state, metrics = update(state, batch)
        jax.block_until_ready(metrics)
        jax.profiler.stop_trace()
        wall = time.perf_counter() - start
        trace = json.load(gzip.open(next(Path(folder).rglob("perfetto_trace.json.gz"))))
    events = trace["traceEvents"] if isinstance(trace, dict) else trace
    by_source, by_kind = collections.Counter(), collections.Counter()
    for event in events:
        if event.get("ph") == "X" and event["name"] in sources:
            by_source[sources[event["name"]]] += event["dur"] / 1e6
            by_kind[kind(sources[event["name"]])] += event["dur"] / 1e6
    total = sum(by_kind.values())
    lines = ["# Where the text-to-code train step's time goes", "",
             f"`python3 experiments/bench/t2m_step_profile.py --config {args.config} --batch {args.batch}`: one "
             f"profiled update of the {args.config} config (width {cfg.width}, batch {args.batch} x "
             f"{config.data.max_frames // 4} code steps, {float(cost['flops']) / 1e12:.3f} TFLOP by XLA's count) on "
             f"{jax.devices()[0].platform} x{mesh.size}, {jax.__version__}; wall {wall:.2f} s under the profiler, "
             f"XLA op time {total:.2f} s (ops overlap on 2 threads).", "",
             "| class | op seconds | share |", "|---|---:|---:|"]
    lines += [f"| {name} | {seconds:.3f} | {100 * seconds / total:.1f} % |" for name, seconds in by_kind.most_common()]
    lines += ["", "The 30 largest operations:", "", "| operation | op seconds | share |", "|---|---:|---:|"]
    lines += [f"| {name} | {seconds:.3f} | {100 * seconds / total:.1f} % |"
              for name, seconds in by_source.most_common(30)]
    others = [(name, seconds) for name, seconds in by_source.most_common() if kind(name) == "other"][:10]
    lines += ["", "The largest of the class 'other':", "", "| operation | op seconds |", "|---|---:|"]
    lines += [f"| {name} | {seconds:.3f} |" for name, seconds in others]
    Path(args.out).write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
