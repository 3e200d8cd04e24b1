"""The HTTP API of `t2lm serve`: a FastAPI app over one loaded model and a `MotionStore`.

    from t2lm_jax.serve.app import create_app
    app = create_app()                        # the bundled demo model, a temporary store
    # POST /api/generate {"sentences": [{"text": "a person walks forward", "frames": 80}], "seed": 0}
    #   -> {"id": ..., "frames": 80, "segments": [...], "boundaries": [...], "files": [...]}

Routes (their schemas at /docs and /openapi.json):
  POST /api/generate                   sentences (text, frames) with seed, method and sampling -> a new motion:
                                       the motion and the files `t2lm generate` writes for the same request,
                                       bit for bit
  GET  /api/motions/{id}               what POST returned for that motion
  GET  /api/motions/{id}/{file}        one of its files (`store.SERVED_FILES`)
  POST /api/motions/{id}/edit          one of replace / insert / delete / move (sentences from 1) -> a new
                                       motion: what `t2lm edit` writes for the same edit (`edit.edit_folder`)
  GET  /api/health                     {"status": "ok", "model": the model's fingerprint}
  GET  /api/model                      what the model knows (`t2lm info --model --json`)
  GET  /, GET /api/view/{id}           the studio page and its viewer's data (`page`)
  /api/live...                         live mode: a session, its sentences, its frames as events (`live_routes`)

Every refused request is a 4xx answer {"error": "<one line naming the field>"}: a request that does not fit the
schema (422, the field's path as in "sentences[2].frames"), a value the model or the CLI's checks refuse
(400: the `T2LMError`'s line), an unknown motion or file (404), a body over `MAX_BODY_BYTES` (413). Anything
else is a bug: a 500 {"error": ...} without a traceback, logged as one line.

The model is loaded once and kept; generation and edits run in the server's thread pool one at a time (a lock
around the model), so each request's result is what the same request alone gives, and the memory a request
takes is bounded by the caps (`max_frames` frames and `max_sentences` sentences per request, texts of
`MAX_TEXT_CHARACTERS`).
"""

from __future__ import annotations

import logging
import math
import os
import re
import threading
from pathlib import Path
from typing import Annotated, Any, Callable, Literal, Optional, Sequence, Union

from fastapi import FastAPI, HTTPException, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse, Response
from fastapi.routing import APIRoute
from pydantic import AfterValidator, BaseModel, ConfigDict, Field, StrictBool, StrictInt, StrictStr, field_validator
from starlette.exceptions import HTTPException as StarletteHTTPException

from t2lm_jax.errors import T2LMError, first_line
from t2lm_jax.serve.store import SERVED_FILES, MotionStore, StoredMotion

MAX_TEXT_CHARACTERS = 500
MAX_BODY_BYTES = 1 << 20
MAX_SEED = 2**63 - 1
METHODS = ("concat", "independent", "blend", "transition")
LOGGER = logging.getLogger("t2lm_jax.serve")


def _text(value: str) -> str:
    if not value.strip():
        raise ValueError("empty text (only spaces)")
    return value


Text = Annotated[StrictStr, Field(min_length=1, max_length=MAX_TEXT_CHARACTERS), AfterValidator(_text)]
Frames = Annotated[StrictInt, Field(ge=1, le=10**9, description="Frames at 20 fps, within the model's trained "
                                    "range (GET /api/model: lengths)")]
Seed = Annotated[StrictInt, Field(ge=0, le=MAX_SEED)]
Number = Annotated[float, Field(strict=True, allow_inf_nan=False)]
Formats = Optional[list[StrictStr]]


class Sentence(BaseModel):
    """One sentence of the stream and its length in frames (20 fps)."""

    model_config = ConfigDict(extra="forbid")
    text: Text
    frames: Frames


class GenerateRequest(BaseModel):
    """What `t2lm generate` takes: the sentences in order, the seed, how the codes become one motion and how
    they are sampled, and the files to write (default npy, gif, bvh, html)."""

    model_config = ConfigDict(extra="forbid")
    sentences: Annotated[list[Sentence], Field(min_length=1)]
    seed: Seed = 0
    method: Literal[METHODS] = "concat"
    blend_frames: Optional[Annotated[StrictInt, Field(ge=0, le=10**6)]] = Field(
        None, description="method blend only: frames of each cross-fade (default 8)")
    temperature: Number = 1.0
    top_k: Annotated[StrictInt, Field(le=2**31 - 1)] = 0
    top_p: Number = 1.0
    greedy: StrictBool = False
    strict: StrictBool = Field(False, description="refuse a sentence outside what the model learned")
    formats: Formats = Field(None, description="some of npy, gif, mp4, bvh, html (default npy, gif, bvh, html)")


class EditRequest(BaseModel):
    """Exactly one of replace, insert, delete, move (sentences numbered from 1, as `t2lm edit` numbers them):
    {"replace": K, "text"?: ..., "frames"?: N}, {"insert": K, "text": ..., "frames": N}, {"delete": K},
    {"move": "K:J"} or {"move": [K, J]}; seed: the new sentence's (default derived from the motion's); formats:
    the files to write (default: those of the motion edited)."""

    model_config = ConfigDict(extra="forbid")
    replace: Optional[StrictInt] = None
    insert: Optional[StrictInt] = None
    delete: Optional[StrictInt] = None
    move: Optional[Union[StrictStr, list[StrictInt]]] = None
    text: Optional[Text] = None
    frames: Optional[Frames] = None
    seed: Optional[Seed] = None
    formats: Formats = None

    @field_validator("move", mode="before")
    @classmethod
    def _move(cls, value):
        if value is None or isinstance(value, str):
            return value
        if isinstance(value, list) and len(value) == 2 and all(
                isinstance(item, int) and not isinstance(item, bool) for item in value):
            return value
        raise ValueError("expected \"K:J\" or [K, J] (sentence numbers from 1)")


class MotionOut(BaseModel):
    """A motion of the store: its id, frames, its sentences and boundaries as segments.json records them, the
    files it has (GET /api/motions/{id}/{file}), how it was made, the edits it went through; for an edit, the
    edit done and the motion it was made from."""

    id: str
    frames: int
    segments: list[dict[str, Any]]
    boundaries: list[dict[str, Any]]
    files: list[str]
    method: str
    seed: int
    edits: list[str] = []
    edit: Optional[str] = None
    source: Optional[str] = None


def _field_path(loc: Sequence) -> str:
    """("body", "sentences", 2, "frames") -> "sentences[2].frames"."""
    parts = list(loc[1:] if loc and loc[0] in ("body", "path", "query") else loc)
    text = ""
    for part in parts:
        text += f"[{part}]" if isinstance(part, int) else (f".{part}" if text else str(part))
    return text or "body"


def validation_message(errors: Sequence[dict], content_type: str = "application/json") -> str:
    """One line for pydantic's errors of a request: the first error's field path and message, and how many
    more there are."""
    if not errors:
        return "the request does not fit its schema"
    error = errors[0]
    kind, loc = error.get("type", ""), tuple(error.get("loc", ()))
    message = str(error.get("msg", "invalid")).removeprefix("Value error, ")
    if kind == "json_invalid":
        reason = (error.get("ctx") or {}).get("error", "")
        where = f" at character {loc[1]}" if len(loc) > 1 and isinstance(loc[1], int) else ""
        line = f"body: not valid JSON{where}" + (f" ({reason})" if reason else "")
    elif kind == "missing" and len(loc) <= 1:
        line = "body: missing (send a JSON object with Content-Type: application/json)"
    elif kind == "model_attributes_type" and len(loc) <= 1:
        line = ("body: must be a JSON object" + ("" if "json" in content_type.lower() else
                                                   " sent with Content-Type: application/json"))
    elif kind == "extra_forbidden":
        line = f"{_field_path(loc)}: unknown key (not one of this request's fields: see /docs)"
    else:
        line = f"{_field_path(loc)}: {message}"
    more = len(errors) - 1
    return line + (f" (and {more} more error{'s' if more > 1 else ''})" if more else "")


def _finite(value):
    """`value` (parsed JSON) with NaN and infinities as None: what a JSON answer can hold."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {key: _finite(item) for key, item in value.items()}
    if isinstance(value, list):
        return [_finite(item) for item in value]
    return value


def _error(status: int, message: str) -> JSONResponse:
    return JSONResponse({"error": message}, status_code=status)


def _shown(value: str, limit: int = 40) -> str:
    return repr(value) if len(value) <= limit else repr(value[:limit]) + "..."


def _one_line(message: str) -> str:
    return " ".join(str(message).split()) or "error"


class _GuardedRoute(APIRoute):
    """A route whose handler turns a T2LMError into a 400 and any other exception (a bug) into a 500
    {"error": ...} logged as one line, so that no traceback reaches the client or the console."""

    def get_route_handler(self) -> Callable:
        handler = super().get_route_handler()

        async def guarded(request: Request) -> Response:
            try:
                return await handler(request)
            except (StarletteHTTPException, RequestValidationError):
                raise
            except T2LMError as error:
                return _error(400, _one_line(str(error)))
            except Exception as error:  # a bug: one line for the client, one in the log
                return _internal_error(request, error)

        return guarded


def _internal_error(request: Request, error: BaseException) -> JSONResponse:
    counter = getattr(request.app.state, "internal_errors", None)
    if counter is not None:
        counter.append(f"{type(error).__name__}: {first_line(error)}")
    LOGGER.error("%s %s: internal error %s: %s", request.method, request.url.path, type(error).__name__,
                 first_line(error))
    return _error(500, f"internal error ({type(error).__name__}); the server's log has the details")


class BodyLimit:
    """ASGI middleware: a request body over `limit` bytes (by its Content-Length, or as it arrives) is answered
    413 {"error": ...} before the app reads it; a smaller one is read whole and handed to the app."""

    def __init__(self, app, limit: int = MAX_BODY_BYTES):
        self.app = app
        self.limit = limit

    async def __call__(self, scope, receive, send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        too_large = _error(413, f"body: over {self.limit} bytes")
        length = dict(scope.get("headers") or ()).get(b"content-length", b"")
        if length.strip().isdigit() and int(length) > self.limit:
            await too_large(scope, receive, send)
            return
        chunks, size, more = [], 0, True
        while more:
            message = await receive()
            if message["type"] != "http.request":  # the client left
                return
            chunks.append(message.get("body", b""))
            size += len(chunks[-1])
            more = message.get("more_body", False)
            if size > self.limit:
                await too_large(scope, receive, send)
                return
        body, delivered = b"".join(chunks), False

        async def replay():
            nonlocal delivered
            if not delivered:
                delivered = True
                return {"type": "http.request", "body": body, "more_body": False}
            return await receive()

        await self.app(scope, replay, send)


class ServerState:
    """What the routes share: the model's Generator, the store, the caps and the lock around the model."""

    def __init__(self, generator, store: MotionStore, max_frames: int, max_sentences: int):
        from t2lm_jax.models.describe import describe_model

        self.generator = generator
        generator.backbone  # the text backbone loaded now, not by the first requests at once
        self.store = store
        self.max_frames = max_frames
        self.max_sentences = max_sentences
        self.lock = threading.Lock()
        self.description = _finite(describe_model(generator.model))
        self.fingerprint = generator.model.fingerprint

    def answer(self, record: StoredMotion, **extra) -> dict:
        summary = _finite(record.summary)
        edits = summary.get("edits")
        return {"id": record.id, "frames": summary.get("frames"), "segments": summary.get("segments", []),
                "boundaries": summary.get("boundaries", []), "files": list(record.files),
                "method": summary.get("method"), "seed": summary.get("seed"),
                "edits": [str(edit) for edit in edits] if isinstance(edits, list) else [], **extra}

    def known(self, motion_id: str) -> StoredMotion:
        record = self.store.get(motion_id)
        if record is None:
            raise HTTPException(404, f"motion {_shown(motion_id)}: no such motion (never made by this server, or "
                                     f"removed: the store keeps the newest {self.store.max_motions})")
        return record

    # -- the work -------------------------------------------------------------------------------------------
    def generate(self, request: GenerateRequest) -> dict:
        from t2lm_jax.cli_flags import sampling_config
        from t2lm_jax.generate import Generator, Prompt, write_outputs
        from t2lm_jax.render.formats import DEFAULT_FORMATS, check_formats

        count = len(request.sentences)
        if count > self.max_sentences:
            raise T2LMError(f"sentences: {count} sentences, over this server's cap of {self.max_sentences} per "
                            f"request (max_sentences)")
        formats = check_formats(DEFAULT_FORMATS if request.formats is None else request.formats, "formats")
        sampling = sampling_config(request.temperature, request.top_k, request.top_p, request.greedy,
                                   name=lambda field: field)
        if request.blend_frames is not None and request.method != "blend":
            raise T2LMError(f"blend_frames applies to method blend only (got method {request.method})")
        blend_frames = 8 if request.blend_frames is None else request.blend_frames
        try:
            generator = Generator(self.generator.model, sampling=sampling, method=request.method,
                                  blend_frames=blend_frames, backbone=self.generator.backbone)
        except T2LMError as error:
            raise T2LMError(f"method: {error}") from None
        prompts = [Prompt(sentence.text, sentence.frames) for sentence in request.sentences]
        frames = generator.frames(prompts, [f"sentences[{i}].frames" for i in range(count)], "blend_frames")
        if sum(frames) > self.max_frames:
            raise T2LMError(f"sentences: {sum(frames)} frames in all, over this server's cap of {self.max_frames} "
                            f"frames per request (max_frames)")
        with self.lock:
            if request.strict:
                generator.check_known(prompts, [f"sentences[{i}].text" for i in range(count)], "strict")
            motion = generator.generate(prompts, seed=request.seed)
            motion_id = self.store.new_id()
            write_outputs(motion, self.store.folder_for(motion_id), formats=formats, what=f"motion {motion_id}")
            record = self.store.add(motion_id)
        return self.answer(record)

    def edit(self, motion_id: str, request: EditRequest) -> dict:
        from t2lm_jax.edit import edit_folder
        from t2lm_jax.render.formats import check_formats

        self.known(motion_id)
        operations = [name for name in ("replace", "insert", "delete", "move") if getattr(request, name) is not None]
        if len(operations) != 1:
            raise T2LMError("give exactly one of replace, insert, delete, move"
                            + (f" (got {', '.join(operations)})" if operations else ""))
        operation = operations[0]
        if operation in ("delete", "move") and (request.text is not None or request.frames is not None):
            raise T2LMError(f"{operation} takes no text / frames")
        if operation in ("delete", "move") and request.seed is not None:
            raise T2LMError(f"{operation} samples nothing: it takes no seed")
        if operation == "insert" and (request.text is None or request.frames is None):
            raise T2LMError("insert needs the new sentence's text and frames")
        if operation == "move":
            if isinstance(request.move, str):
                match = re.fullmatch(r"\s*([0-9]+)\s*:\s*([0-9]+)\s*", request.move)
                if match is None:
                    raise T2LMError(f"move: {_shown(request.move)}: expected \"K:J\" (sentence numbers from 1)")
                positions = [int(match.group(1)), int(match.group(2))]
            else:
                positions = list(request.move)
        else:
            positions = [getattr(request, operation)]
        with self.lock:  # a motion is removed only by a new one, made under this lock: it stays while edited
            record = self.known(motion_id)
            if record.summary.get("method", "concat") != "concat":
                raise T2LMError(f"motion {motion_id}: only concat motions can be edited, and this one was made by "
                                f"method {record.summary.get('method')} (its frames are not one decode of its "
                                f"codes); generate it with method concat, the default, to edit it")
            formats = check_formats(record.formats if request.formats is None else request.formats, "formats")
            new_id = self.store.new_id()
            done = edit_folder(record.folder, self.store.folder_for(new_id), operation, positions, request.text,
                               request.frames, request.seed, generator=self.generator, formats=formats,
                               where=operation, frames_where="frames", input_name=f"motion {motion_id}",
                               what=f"motion {new_id}")
            edited = self.store.add(new_id)
        return self.answer(edited, edit=done.report.describe(), source=motion_id)


def create_app(generator_or_model_dir=None, store: MotionStore | str | os.PathLike | None = None,
               max_motions: int = 64, max_frames: int = 6000, max_sentences: int = 64) -> FastAPI:
    """The API over a model: `generator_or_model_dir` a `Generator` (its model is used), a model folder, or
    None for the bundled demo model (loaded here, once). `store`: a `MotionStore`, a folder for one (kept), or
    None for a temporary one (removed when the app shuts down or the process exits); max_motions: the motions
    a store made here keeps. max_frames / max_sentences: the caps of one request."""
    from t2lm_jax.generate import Generator

    for name, value in (("max_motions", max_motions), ("max_frames", max_frames), ("max_sentences", max_sentences)):
        if isinstance(value, bool) or not isinstance(value, int) or value < 1:
            raise T2LMError(f"{name} must be an integer >= 1, got {value!r}")
    if isinstance(generator_or_model_dir, Generator):
        generator = Generator(generator_or_model_dir.model, backbone=generator_or_model_dir.backbone)
    else:
        generator = Generator.load(generator_or_model_dir)
    owned = not isinstance(store, MotionStore)
    if owned:
        store = MotionStore(store, max_motions=max_motions)
    state = ServerState(generator, store, max_frames, max_sentences)

    import contextlib

    @contextlib.asynccontextmanager
    async def lifespan(app: FastAPI):
        yield
        if owned:
            store.close()

    app = FastAPI(title="t2lm serve", version=_version(),
                  description="Long-term 3-D human motion from a stream of sentences (T2LM): generate, edit and "
                              "fetch motions. Every refused request answers {\"error\": \"<one line naming the "
                              "field>\"}.", lifespan=lifespan)
    app.router.route_class = _GuardedRoute
    app.add_middleware(BodyLimit, limit=MAX_BODY_BYTES)
    app.state.server = state
    app.state.internal_errors = []
    _add_error_handlers(app)
    _add_routes(app, state)
    from t2lm_jax.serve.live_routes import add_live_routes
    from t2lm_jax.serve.page import add_page_routes

    add_page_routes(app, state)
    add_live_routes(app, state)
    return app


def _version() -> str:
    import t2lm_jax

    return t2lm_jax.__version__


def _add_error_handlers(app: FastAPI) -> None:
    @app.exception_handler(RequestValidationError)
    async def invalid_request(request: Request, error: RequestValidationError) -> JSONResponse:
        return _error(422, _one_line(validation_message(error.errors(), request.headers.get("content-type", ""))))

    @app.exception_handler(StarletteHTTPException)
    async def http_error(request: Request, error: StarletteHTTPException) -> JSONResponse:
        if error.status_code == 404 and error.detail == "Not Found":
            message = f"{request.method} {_shown(request.url.path, 80)}: no such route (see /docs)"
        elif error.status_code == 405:
            message = f"{request.method} {_shown(request.url.path, 80)}: method not allowed (see /docs)"
        elif error.status_code == 400 and error.detail == "There was an error parsing the body":
            message = "body: cannot be parsed (send UTF-8 JSON with Content-Type: application/json)"
        else:
            message = str(error.detail)
        return JSONResponse({"error": _one_line(message)}, status_code=error.status_code,
                            headers=getattr(error, "headers", None))

    @app.exception_handler(T2LMError)
    async def refused(request: Request, error: T2LMError) -> JSONResponse:
        return _error(400, _one_line(str(error)))

    @app.exception_handler(Exception)
    async def internal(request: Request, error: Exception) -> JSONResponse:  # the last resort
        return _internal_error(request, error)


def _add_routes(app: FastAPI, state: ServerState) -> None:
    errors = {status: {"description": description, "content": {"application/json": {"example": {"error": "..."}}}}
              for status, description in ((400, "a value refused (one line naming the field)"),
                                          (404, "no such motion or file"),
                                          (422, "the request does not fit the schema (the field's path)"))}

    @app.post("/api/generate", response_model=MotionOut, responses=errors)
    def generate(request: GenerateRequest) -> dict:
        """One continuous motion from sentences and lengths: what `t2lm generate` makes for the same request."""
        return state.generate(request)

    @app.get("/api/motions/{motion_id}", response_model=MotionOut, responses=errors)
    def motion(motion_id: str) -> dict:
        """A motion of the store, as generate or edit answered it."""
        return state.answer(state.known(motion_id))

    @app.get("/api/motions/{motion_id}/{file_name}", responses=errors,
             response_class=Response)
    def motion_file(motion_id: str, file_name: str) -> Response:
        """One file of a motion: segments.json, codes.npz, joints.npy, features.npy, motion.bvh, motion.mp4,
        motion.gif or motion.html (those its formats wrote)."""
        record = state.known(motion_id)
        if file_name not in SERVED_FILES:
            raise HTTPException(404, f"file {_shown(file_name)}: not a motion file (one of "
                                     f"{', '.join(SERVED_FILES)})")
        path = state.store.file(motion_id, file_name)
        try:
            if path is None:
                raise FileNotFoundError(file_name)
            content = Path(path).read_bytes()
        except OSError:
            raise HTTPException(404, f"motion {record.id}: no {file_name} (its formats: "
                                     f"{', '.join(record.formats) or 'none'})") from None
        return Response(content, media_type=SERVED_FILES[file_name], headers={"X-Content-Type-Options": "nosniff"})

    @app.post("/api/motions/{motion_id}/edit", response_model=MotionOut, responses=errors)
    def edit(motion_id: str, request: EditRequest) -> dict:
        """One edit of a concat motion, kept as a new motion: what `t2lm edit` makes for the same edit."""
        return state.edit(motion_id, request)

    @app.get("/api/health")
    def health() -> dict:
        """{"status": "ok", "model": the fingerprint of the model served}."""
        return {"status": "ok", "model": state.fingerprint}

    @app.get("/api/model")
    def model() -> dict:
        """What the model knows: `t2lm info --model --json`."""
        return state.description


__all__: Sequence[str] = ("create_app", "GenerateRequest", "EditRequest", "MotionOut", "validation_message",
                          "MAX_TEXT_CHARACTERS")
