"""`t2lm serve` over HTTP on the bundled demo model: live-mode latency and delivery rate for 1 and 8 sessions,
the same with the real-time pacing lifted (the server's capacity), and POST /api/generate wall time.

    nice -n 10 python3 experiments/bench/serve_live.py [--sessions 1 8] [--frames 260] [--say-after 2]

The app (`serve.app.create_app`) runs in this process on uvicorn, in a background thread, on a free port of
127.0.0.1; the clients are threads of the same process, each with its own `httpx.Client`, talking HTTP over
loopback. A warm-up (untimed) makes one motion and plays one live session past a sentence first, so the
decoder windows and sampler lengths are compiled.

Live, per session (all sessions at once, started together): POST /api/live, then GET /api/live/{id}/stream
?frames=F read event by event; once `--say-after` seconds have passed since the stream's "start" event, the
same thread POSTs /api/live/{id}/say (a sentence of 60-80 frames) and goes on reading. Measured:
  - say -> sentence event s / say -> first frame s: wall time from the say POST returning to the arrival of
    that sentence's "sentence" event and of the first "frames" event holding one of its frames;
  - latency frames: the sentence's start frame (the say answer's starts_at_frame) minus the frames the client
    had received when it sent the say POST;
  - frames/s per session: frames received / (last frames event - "start" event); total: the sum over the
    sessions; x real time divides by 20 fps;
  - lead s: as each frames event arrives, (frames received before it) / 20 - (time since the "start"
    event): how far ahead of a real-time playback begun at "start" the client's buffer is at its low point
    (just before a chunk refills it; negative: such a playback would have stalled that long); min and median
    over the events from 2 s after "start" on (the first chunks fill the lead).
Unpaced: the same with the registry's lead_seconds set to 1e9, so every stream is sent as fast as the server
makes it (the model lock shared by all sessions): what the server can produce, not what a live client gets.
Generate: POST /api/generate with 3 sentences (70 + 60 + 80 frames, default formats npy, gif, bvh, html, as
the studio page sends), wall time from sending to the answer; alone (3 requests one after another) and 8
clients at once (each its own request; the model lock serves them one at a time).
Writes experiments/results/serve_live.md.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import sys
import threading
import time
from pathlib import Path

import httpx

FPS = 20
SENTENCES = [("a person waves with the right hand.", 60), ("a person jumps up and down.", 64),
             ("a person walks forward.", 80), ("a person kicks with the left leg.", 68),
             ("a person raises both arms.", 72), ("a person squats down and stands up.", 76),
             ("a person turns around.", 60), ("a person runs forward.", 80)]
GENERATE = [{"text": "a person walks forward", "frames": 70}, {"text": "a person waves with the right hand",
                                                               "frames": 60},
            {"text": "a person jumps in place", "frames": 80}]


def events(response):
    """(event, data) of a server-sent event stream, as each event arrives."""
    name, data = None, []
    for line in response.iter_lines():
        if line.startswith("event: "):
            name = line[len("event: "):]
        elif line.startswith("data: "):
            data.append(line[len("data: "):])
        elif line == "" and name is not None:
            yield name, json.loads("".join(data))
            name, data = None, []


def live_client(base: str, index: int, frames: int, say_after: float, barrier: threading.Barrier) -> dict:
    """One live session: opens it, streams `frames` frames, says one sentence `say_after` s into the stream."""
    text, length = SENTENCES[index % len(SENTENCES)]
    result = {"received": 0, "leads": [], "said": None}
    with httpx.Client(base_url=base, timeout=120) as client:
        session = client.post("/api/live", json={"seed": index}).json()["session"]
        barrier.wait()
        with client.stream("GET", f"/api/live/{session}/stream", params={"frames": frames}) as response:
            response.raise_for_status()
            said = number = None
            for name, data in events(response):
                now = time.perf_counter()
                if name == "start":
                    result["start"] = now
                elif name == "sentence" and number is not None and data["number"] == number:
                    result["sentence_s"] = now - said
                elif name == "frames":
                    since = now - result["start"]
                    result["leads"].append((since, result["received"] / FPS - since))
                    result["received"] += data["count"]
                    result["last"] = now
                    if number is not None and "first_frame_s" not in result and number in data["sentence"]:
                        result["first_frame_s"] = now - said
                    if number is None and since >= say_after:
                        received = result["received"]
                        answer = client.post(f"/api/live/{session}/say", json={"text": text, "frames": length})
                        answer.raise_for_status()
                        said = time.perf_counter()
                        answer = answer.json()
                        number = answer["number"]
                        result.update(say_post_s=said - now, latency_frames=answer["starts_at_frame"] - received,
                                      said_at_frame=received, starts_at=answer["starts_at_frame"])
        return result


def run_live(base: str, sessions: int, frames: int, say_after: float) -> dict:
    """All `sessions` live clients at once; the measurements (module doc)."""
    barrier = threading.Barrier(sessions)
    results: list = [None] * sessions
    errors: list = []

    def work(index):
        try:
            results[index] = live_client(base, index, frames, say_after, barrier)
        except Exception as error:  # reported, not hidden
            errors.append(f"session {index}: {type(error).__name__}: {error}")
            barrier.abort()

    threads = [threading.Thread(target=work, args=(i,)) for i in range(sessions)]
    began = time.perf_counter()
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    wall = time.perf_counter() - began
    if errors:
        raise RuntimeError("; ".join(errors))
    rates = [r["received"] / (r["last"] - r["start"]) for r in results]
    steady = [lead for r in results for since, lead in r["leads"] if since >= 2.0]
    every = [lead for r in results for _, lead in r["leads"]]
    pick = lambda key: [r[key] for r in results if key in r]  # noqa: E731
    return {"sessions": sessions, "wall_s": wall, "frames": sum(r["received"] for r in results),
            "rate_each_median": statistics.median(rates), "rate_each_min": min(rates), "rate_total": sum(rates),
            "sentence_s": pick("sentence_s"), "first_frame_s": pick("first_frame_s"),
            "latency_frames": pick("latency_frames"), "say_post_s": pick("say_post_s"),
            "lead_min": min(steady) if steady else min(every), "lead_median": statistics.median(steady or every),
            "lead_min_all": min(every)}


def time_generate(base: str, clients: int) -> list[float]:
    """Wall times of `clients` POST /api/generate requests sent at once (3 sentences each)."""
    barrier = threading.Barrier(clients)
    times: list = [None] * clients

    def work(index):
        with httpx.Client(base_url=base, timeout=600) as client:
            barrier.wait()
            began = time.perf_counter()
            answer = client.post("/api/generate", json={"sentences": GENERATE, "seed": index})
            times[index] = time.perf_counter() - began
            answer.raise_for_status()

    threads = [threading.Thread(target=work, args=(i,)) for i in range(clients)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    return times


def spread(values, digits: int = 2) -> str:
    if not values:
        return "-"
    low, mid, high = min(values), statistics.median(values), max(values)
    return f"{mid:.{digits}f} ({low:.{digits}f}-{high:.{digits}f})" if len(values) > 1 else f"{mid:.{digits}f}"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sessions", type=int, nargs="+", default=[1, 8])
    parser.add_argument("--frames", type=int, default=260, help="frames each live stream sends")
    parser.add_argument("--say-after", type=float, default=2.0, help="seconds into the stream of the say POST")
    parser.add_argument("--out", default="experiments/results/serve_live.md")
    args = parser.parse_args(argv)

    from t2lm_jax.generate import Generator
    from t2lm_jax.serve import serving_in_thread
    from t2lm_jax.serve.app import create_app

    began = time.perf_counter()
    generator = Generator.load()
    app = create_app(generator, max_motions=64)
    with serving_in_thread(app) as base:
        return _measure(args, generator, app, base, began)


def _measure(args, generator, app, base: str, began: float) -> int:
    """The measurements against the running server at `base`; writes the report."""
    import jax

    registry = app.state.live
    time_generate(base, 1)
    registry.lead_seconds = 1e9
    run_live(base, max(args.sessions), 200, 0.0)  # every sentence length used below, compiled
    registry.lead_seconds = 1.0
    run_live(base, 1, 160, 0.3)
    warm = time.perf_counter() - began
    print(f"warm-up {warm:.1f} s", flush=True)

    live = []
    for sessions in args.sessions:
        live.append(("real time (1 s lead)", run_live(base, sessions, args.frames, args.say_after)))
        print(live[-1], flush=True)
    registry.lead_seconds = 1e9
    for sessions in args.sessions:
        live.append(("unpaced", run_live(base, sessions, args.frames, 0.0)))
        print(live[-1], flush=True)
    registry.lead_seconds = 1.0
    alone = [time_generate(base, 1)[0] for _ in range(3)]
    together = time_generate(base, 8)
    print("generate", alone, together, flush=True)

    model = generator.model
    lines = [
        "# `t2lm serve`: live-mode latency and delivery, and /api/generate wall time", "",
        f"Command: `nice -n 10 python3 experiments/bench/serve_live.py` ({' '.join(sys.argv[1:]) or 'defaults'}: "
        f"sessions {' and '.join(map(str, args.sessions))}, {args.frames} frames per stream, say after "
        f"{args.say_after:g} s)", "",
        f"Machine: {platform.processor() or platform.machine()}, {os.cpu_count()} CPUs, JAX {jax.__version__} on "
        f"{jax.default_backend()} ({jax.devices()[0].device_kind}); shared with a background training job, so "
        f"times are upper bounds. Server and clients in one process: uvicorn on 127.0.0.1 in a thread, each "
        f"client a thread with its own httpx client (HTTP over loopback). Model: the bundled demo model "
        f"(4 frames per code step, decoder receptive field {model.decoder.receptive_field} code steps). Warm-up "
        f"(load, compile; untimed): {warm:.1f} s.", "",
        "## Live mode", "",
        "| pacing | sessions | frames | say -> sentence event s | say -> first frame s | latency frames | "
        "say POST s | frames/s each (median, min) | frames/s total | x real time total | lead s min / median |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for pacing, row in live:
        lead = f"{row['lead_min']:.2f} / {row['lead_median']:.2f}" if pacing != "unpaced" else "-"
        frames_range = (f"{min(row['latency_frames'])}-{max(row['latency_frames'])}"
                        if row["latency_frames"] else "-")
        lines.append(f"| {pacing} | {row['sessions']} | {row['frames']} | {spread(row['sentence_s'])} | "
                     f"{spread(row['first_frame_s'])} | {frames_range} | {spread(row['say_post_s'], 3)} | "
                     f"{row['rate_each_median']:.1f}, {row['rate_each_min']:.1f} | {row['rate_total']:.0f} | "
                     f"{row['rate_total'] / FPS:.1f} | {lead} |")
    lines += [
        "", "Times in cells: median (min-max) over the sessions. Unpaced streams end within about a second, "
        "before the lead is measured (from 2 s on): no lead shown; their latency frames count frames the server "
        "had made but the client not yet read.", "",
        "## POST /api/generate (3 sentences, 210 frames, formats npy, gif, bvh, html)", "",
        "| clients at once | wall s median (min-max) |", "|---|---|",
        f"| 1 (3 requests in turn) | {spread(alone)} |", f"| 8 | {spread(together)} |", "",
    ]
    Path(args.out).write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
