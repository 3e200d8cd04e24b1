"""Live mode of `t2lm serve`: one `LiveSession` per client, its frames streamed as server-sent events.

    POST /api/live                      {"seed"?: 0} -> {"session": id, "fps": 20, "starts_at_frame": ...}
    POST /api/live/{id}/say             {"text": ..., "frames": N} -> {"number": n, "starts_at_frame": f}
    GET  /api/live/{id}/stream          text/event-stream: "start" (the skeleton: `viewer.skeleton_data`), then
                                        "sentence" (a sentence's first frame is in the next chunk: number,
                                        text, start, frames, idle, colour) and "frames" (start, count,
                                        positions: millimetres as integers, frame-major, like the viewer's
                                        data block; sentence: the sentence number of every frame) events,
                                        paced at real time (`FPS`) with `LEAD_SECONDS` of lead; ?frames=N
                                        ends the stream (and the session) after N frames
    DELETE /api/live/{id}               ends a session

A session ends when its stream's client disconnects (or the stream ends), when it is deleted, or when no
stream has been attached for `idle_seconds`; its generator loop stops with it (at most the chunk being made
finishes). At most `max_sessions` sessions at once: one more is answered 429 {"error": ...}. A session has one
stream at a time (a second one: 409). The model is called under the server's model lock, one chunk at a
time, so live sessions and generate / edit requests take turns.
"""

from __future__ import annotations

import asyncio
import json
import secrets
import threading
import time
from typing import Optional

from fastapi import FastAPI, HTTPException, Request
from fastapi.responses import StreamingResponse
from pydantic import BaseModel, ConfigDict, Field, StrictInt, StrictStr
from starlette.concurrency import run_in_threadpool

from t2lm_jax.errors import T2LMError

FPS = 20
LEAD_SECONDS = 1.0
CHUNK_FRAMES = 20
MAX_SESSIONS = 8
IDLE_SECONDS = 60.0


class LiveSay(BaseModel):
    """A sentence for a live session: its text and length in frames (20 fps)."""

    model_config = ConfigDict(extra="forbid")
    text: StrictStr = Field(max_length=500)
    frames: StrictInt = Field(ge=1, le=10**9)


class LiveOpen(BaseModel):
    """A new live session: the seed of its sampler keys."""

    model_config = ConfigDict(extra="forbid")
    seed: StrictInt = Field(0, ge=0, le=2**63 - 1)


def sse(event: str, data: dict) -> bytes:
    """One server-sent event: `event` and `data` as one line of JSON."""
    return f"event: {event}\ndata: {json.dumps(data, separators=(',', ':'))}\n\n".encode("utf-8")


class LiveClient:
    """One live session of the server: the `LiveSession`, when it was last used, whether a stream is attached
    and whether it has ended."""

    def __init__(self, session_id: str, session):
        self.id = session_id
        self.session = session
        self.touched = time.monotonic()
        self.streaming = False
        self.ended = False


class LiveRegistry:
    """The live sessions of one server: at most `max_sessions`, each removed after `idle_seconds` without a
    stream. Thread-safe."""

    def __init__(self, state, max_sessions: int = MAX_SESSIONS, idle_seconds: float = IDLE_SECONDS):
        self.state = state
        self.max_sessions = max_sessions
        self.idle_seconds = idle_seconds
        self.lead_seconds = LEAD_SECONDS
        self._lock = threading.Lock()
        self._clients: dict[str, LiveClient] = {}

    def sweep(self) -> None:
        """Ends the sessions without a stream for idle_seconds."""
        now = time.monotonic()
        with self._lock:
            for client in list(self._clients.values()):
                if not client.streaming and now - client.touched > self.idle_seconds:
                    self._end(client)

    def _end(self, client: LiveClient) -> None:
        client.ended = True
        self._clients.pop(client.id, None)

    def end(self, client: LiveClient) -> None:
        with self._lock:
            self._end(client)

    def count(self) -> int:
        with self._lock:
            return len(self._clients)

    def open(self, seed: int) -> LiveClient:
        from t2lm_jax.live import LiveSession

        self.sweep()
        with self._lock:
            if len(self._clients) >= self.max_sessions:
                raise HTTPException(429, f"live: {len(self._clients)} live sessions open, this server's cap "
                                         f"(max_live_sessions {self.max_sessions}); close one or retry later")
            session = LiveSession(self.state.generator, seed=seed)
            client = LiveClient(secrets.token_urlsafe(16), session)
            self._clients[client.id] = client
            return client

    def get(self, session_id: str) -> LiveClient:
        self.sweep()
        with self._lock:
            client = self._clients.get(session_id)
        if client is None:
            shown = repr(session_id[:40]) + ("..." if len(session_id) > 40 else "")
            raise HTTPException(404, f"live session {shown}: no such session (never opened, or ended: a session "
                                     f"ends when its stream's client leaves or after {self.idle_seconds:g} s "
                                     f"without a stream)")
        client.touched = time.monotonic()
        return client

    def produce(self, client: LiveClient, frames: int):
        """The session's next `frames` frames, made under the server's model lock."""
        with self.state.lock:
            return client.session.next_frames(frames)


def _sentence_event(client: LiveClient, number: int) -> dict:
    from t2lm_jax.render.scene import SEGMENT_COLOURS

    sentence = client.session.sentence(number)
    return {"number": sentence.number, "text": sentence.text, "start": sentence.start, "frames": sentence.frames,
            "idle": sentence.idle, "colour": SEGMENT_COLOURS[sentence.number % len(SEGMENT_COLOURS)]}


async def _events(registry: LiveRegistry, client: LiveClient, request: Request, limit: Optional[int]):
    """The stream of a session: start, then sentence and frames events paced at real time; ends the session
    when the client leaves or `limit` frames were sent."""
    import numpy as np

    from t2lm_jax.render.stick import _skeleton
    from t2lm_jax.render.viewer import millimetres, skeleton_data

    loop = asyncio.get_running_loop()
    try:
        skeleton = _skeleton(np.zeros((1, client.session.joints_num, 3)), None)
        yield sse("start", {"session": client.id, **skeleton_data(skeleton, FPS)})
        sent, began = 0, loop.time()
        while (limit is None or sent < limit) and not client.ended:
            if await request.is_disconnected():
                break
            ahead = sent / FPS - (loop.time() - began)
            if ahead < 0:  # behind (a slow chunk): the schedule restarts now, no burst to catch up
                began, ahead = loop.time() - sent / FPS, 0.0
            if ahead > registry.lead_seconds:
                await asyncio.sleep(min(0.25, ahead - registry.lead_seconds))
                continue
            count = CHUNK_FRAMES if limit is None else min(CHUNK_FRAMES, limit - sent)
            try:
                chunk = await run_in_threadpool(registry.produce, client, count)
            except T2LMError as error:
                yield sse("error", {"error": " ".join(str(error).split())})
                break
            for _, number in chunk.starts:
                yield sse("sentence", _sentence_event(client, number))
            yield sse("frames", {"start": chunk.start, "count": chunk.num_frames,
                                 "positions": millimetres(chunk.joints),
                                 "sentence": chunk.sentence.astype(int).tolist()})
            sent += chunk.num_frames
            client.touched = time.monotonic()
    finally:
        client.streaming = False
        registry.end(client)


def add_live_routes(app: FastAPI, state) -> LiveRegistry:
    """Adds the live routes (module doc) to `app` over `state` (app.py's `ServerState`); returns the registry
    (also `app.state.live`: its max_sessions, idle_seconds and lead_seconds may be changed)."""
    registry = LiveRegistry(state)
    app.state.live = registry

    @app.post("/api/live")
    def live_open(request: Optional[LiveOpen] = None) -> dict:
        """Opens a live session (idle motion until sentences are said); its frames come from the stream."""
        from t2lm_jax.generate import check_seed

        seed = check_seed(0 if request is None else request.seed, "seed")
        client = registry.open(seed)
        return {"session": client.id, "fps": FPS, "starts_at_frame": client.session.next_start_frame()}

    @app.post("/api/live/{session_id}/say")
    def live_say(session_id: str, request: LiveSay) -> dict:
        """Queues a sentence: it starts as soon as the frames already fixed have played (starts_at_frame)."""
        from t2lm_jax.generate import Prompt

        client = registry.get(session_id)
        if not request.text.strip():
            raise T2LMError("text: empty (only spaces)")
        state.generator.frames([Prompt(request.text, request.frames)], where=["frames"])  # names the field
        number = client.session.submit(request.text, request.frames)
        return {"number": number, "starts_at_frame": client.session.sentence(number).start}

    @app.get("/api/live/{session_id}/stream", response_class=StreamingResponse)
    def live_stream(session_id: str, request: Request, frames: Optional[int] = None) -> StreamingResponse:
        """The session's frames as server-sent events, at real time; the session ends with the stream."""
        client = registry.get(session_id)
        if frames is not None and frames < 1:
            raise T2LMError(f"frames: must be >= 1 (got {frames})")
        with registry._lock:
            if client.ended:
                raise HTTPException(404, f"live session {session_id}: ended")
            if client.streaming:
                raise HTTPException(409, f"live session {session_id}: already has a stream (one per session)")
            client.streaming = True
        return StreamingResponse(_events(registry, client, request, frames), media_type="text/event-stream",
                                 headers={"Cache-Control": "no-store", "X-Accel-Buffering": "no"})

    @app.delete("/api/live/{session_id}")
    def live_close(session_id: str) -> dict:
        """Ends a live session (its stream stops)."""
        registry.end(registry.get(session_id))
        return {"ended": session_id}

    return registry


__all__ = ["add_live_routes", "LiveRegistry", "sse", "MAX_SESSIONS", "IDLE_SECONDS", "LEAD_SECONDS", "FPS"]
