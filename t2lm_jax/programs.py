"""A store of serialized inference programs: a second `t2lm generate` calls the programs the first one traced
(the text encoder, the code sampler, the decoder, features to joints) instead of tracing them again.

    from t2lm_jax.programs import call, enable_program_store
    enable_program_store()                                  # `t2lm` does this; library code decides for itself
    codes = call("sampler.sample", _sample, (cfg, params, text, lengths, rng, sampling, steps),
                 static_argnums=(0, 5, 6))                  # without a store: _sample(*args), as always

A program is a function of arrays (`fn(*args)`, its static arguments named as `jax.jit` names them) exported
with `jax.export` for the shapes and dtypes of one call: the parameters are arguments of the exported program,
not constants in it, so an entry holds a program, never weights. Its entry is found again by a key naming the
program, the pytree structure, shapes and dtypes of its arguments, the repr of its static arguments (and of what
the function closes over, `closed_over`), the jax and jaxlib versions, the backend platform and device kind,
the model's fingerprint (`for_model(...)` around the calls, or `fingerprint=`) and the SHA-256 of the
source of the t2lm_jax modules the function's module refers to, transitively (`source_digest`): an entry made by
other code, another JAX, another machine or another model has another key and is never read; the program is
exported again under its own. The exported program runs through `jax.jit`, so the persistent compilation cache
(`t2lm_jax.compilation_cache`) still skips XLA's compilation; what the store skips is tracing and lowering.
`output_shapes` does the same for `jax.eval_shape` (the shapes of a model's parameters, which a model folder's
tensors are checked against): the shape tree is stored as JSON under the same kind of key.

The store is the folder ``programs`` inside the compilation cache folder (`compilation_cache.default_cache_dir`:
``$T2LM_JAX_CACHE``, else ``$XDG_CACHE_HOME/t2lm_jax/jax_compilation``; ``T2LM_JAX_CACHE=off`` turns both off).
Entries are `compilation_cache.CheckedFileCache` entries: a header naming the key and the SHA-256 of the bytes,
written whole (temporary file, then rename). A damaged entry (random bytes, cut short, or bytes that pass the
check but do not deserialize) is one warning line naming the file; the program is traced again and the entry
written anew. A folder that cannot be written is used read-only (one line); one that cannot be made is not used
(one line). ``T2LM_PROGRAMS=off`` turns the store alone off. Until `enable_program_store` is called nothing
changes: `call(..., fn, args)` is `fn(*args)`.
"""

from __future__ import annotations

import contextlib
import contextvars
import functools
import hashlib
import inspect
import json
import os
import re
import sys
from pathlib import Path
from typing import Any, Callable, Sequence

from t2lm_jax.compilation_cache import OFF, CheckedFileCache, _write_problem, default_cache_dir
from t2lm_jax.errors import first_line, warn_line

FOLDER_NAME = "programs"
PROGRAMS_ENV = "T2LM_PROGRAMS"  # "off" (or 0, false, no): the store alone off, the compilation cache kept
FORMAT = "t2lm_jax.programs/1"  # part of every key: a change of what an entry holds gives new keys
NOT_EXPORTABLE = b"not exportable\n"  # the entry of a program `jax.export` refuses: it runs as plain jit

_MODEL_FINGERPRINT: contextvars.ContextVar[str] = contextvars.ContextVar("t2lm_program_model", default="")


def _warn(message: str) -> None:
    """`message` as a RuntimeWarning of one line (no source line printed under it: the message names the file)."""
    warn_line(message, __name__)


# ----------------------------------------------------------------------------------------------------------
# what a key is made of


@functools.lru_cache(maxsize=1)
def environment() -> dict[str, str]:
    """The jax and jaxlib versions, the backend platform and the device kind: what an exported program is
    valid for."""
    import jax
    import jaxlib

    device = jax.devices()[0]
    return {"jax": jax.__version__, "jaxlib": jaxlib.__version__, "platform": device.platform,
            "device_kind": device.device_kind}


def _module_references(module) -> set[str]:
    """The t2lm_jax modules `module`'s namespace refers to: modules imported into it and the modules of the
    functions and classes imported into it (not a package's submodules: the import system adds those to its
    namespace as they are imported anywhere, so they would make the set depend on what else was imported)."""
    names = set()
    package = module.__name__ + "." if hasattr(module, "__path__") else None
    for value in vars(module).values():
        if package and inspect.ismodule(value) and value.__name__.startswith(package):
            continue
        name = value.__name__ if inspect.ismodule(value) else getattr(value, "__module__", None)
        if isinstance(name, str) and name.split(".")[0] == "t2lm_jax" and name in sys.modules:
            names.add(name)
    return names


@functools.lru_cache(maxsize=64)
def source_digest(module_name: str) -> str:
    """SHA-256 (hex) over the source files of `module_name` and of every t2lm_jax module it refers to,
    transitively (`_module_references`), in name order: an edit of any of them gives a new digest."""
    seen, pending = set(), [module_name]
    while pending:
        name = pending.pop()
        if name in seen or name not in sys.modules:
            continue
        seen.add(name)
        pending.extend(_module_references(sys.modules[name]) - seen)
    digest = hashlib.sha256()
    for name in sorted(seen):
        path = getattr(sys.modules[name], "__file__", None)
        digest.update(name.encode() + b"\0")
        if path:
            digest.update(Path(path).read_bytes())
    return digest.hexdigest()


def _defining_module(fn: Callable) -> str:
    """The module of `fn` (through `jax.jit`'s and functools' wrappers)."""
    while True:
        inner = getattr(fn, "__wrapped__", None) or getattr(fn, "func", None)
        if inner is None or inner is fn:
            return getattr(fn, "__module__", None) or ""
        fn = inner


def _abstract(leaf):
    """The ShapeDtypeStruct of one argument leaf (shape, dtype and weak type as `jax.jit` sees them)."""
    import jax

    if isinstance(leaf, jax.ShapeDtypeStruct):
        return leaf
    aval = jax.typeof(leaf)
    return jax.ShapeDtypeStruct(aval.shape, aval.dtype, weak_type=aval.weak_type)


def _split(args: Sequence, static_argnums: Sequence[int]):
    """(static values by position, dynamic arguments) of a call."""
    static = {index % len(args): args[index] for index in static_argnums}
    return static, tuple(value for index, value in enumerate(args) if index not in static)


def _merged(static: dict, dynamic: list) -> list:
    """The positional arguments of the call `_split` split."""
    out, rest = [], iter(dynamic)
    for index in range(len(static) + len(dynamic)):
        out.append(static[index] if index in static else next(rest))
    return out


def program_key(kind: str, name: str, fn: Callable, static: dict, closed_over: Sequence, treedef,
                specs: Sequence, fingerprint: str) -> str:
    """The key of a program's entry (see the module doc): ``<name>-<SHA-256 of its description>``."""
    description = {
        "format": FORMAT, "kind": kind, "name": name, "module": _defining_module(fn),
        "static": {str(index): repr(value) for index, value in sorted(static.items())},
        "closed_over": [repr(value) for value in closed_over],
        "inputs": str(treedef), "avals": [f"{spec.dtype}{list(spec.shape)}{'~' if spec.weak_type else ''}"
                                          for spec in specs],
        "environment": environment(), "model": fingerprint, "source": source_digest(_defining_module(fn)),
    }
    digest = hashlib.sha256(json.dumps(description, sort_keys=True).encode()).hexdigest()
    return f"{re.sub(r'[^A-Za-z0-9._-]+', '_', name)}-{digest}"


@contextlib.contextmanager
def for_model(fingerprint: str):
    """Within it, programs are keyed by `fingerprint` (a model's `T2LMModel.fingerprint`) unless a call names
    its own."""
    token = _MODEL_FINGERPRINT.set(str(fingerprint or ""))
    try:
        yield
    finally:
        _MODEL_FINGERPRINT.reset(token)


# ----------------------------------------------------------------------------------------------------------
# the store


_LAPACK_NEEDED: contextvars.ContextVar[bool] = contextvars.ContextVar("t2lm_program_lapack", default=True)


@contextlib.contextmanager
def _lapack_needed(needed: bool):
    """Lowering an exported program on the CPU registers JAX's LAPACK kernels first
    (``jax._src.export._export._ensure_backends_initialized``), which imports scipy.linalg (about 0.2 s of a
    warm run); within ``_lapack_needed(False)`` (a program that calls no LAPACK kernel) that step is left out,
    as `jax.jit` leaves it out for such a program. Other JAX versions: nothing changes."""
    try:
        from jax._src.export import _export
    except ImportError:
        yield
        return
    original = getattr(_export, "_ensure_backends_initialized", None)
    if original is not None and not getattr(original, "t2lm_lazy", False):
        def ensure_backends_initialized(platforms):
            if _LAPACK_NEEDED.get():
                original(platforms)

        ensure_backends_initialized.t2lm_lazy = True
        _export._ensure_backends_initialized = ensure_backends_initialized
    token = _LAPACK_NEEDED.set(needed)
    try:
        yield
    finally:
        _LAPACK_NEEDED.reset(token)


class ProgramStore:
    """Exported programs by key in one folder of checked entries, and the ones this process has loaded."""

    def __init__(self, folder: str | os.PathLike, writable: bool = True):
        self.folder = Path(folder)
        self.entries = CheckedFileCache(self.folder, writable, what="program store", again="tracing it again")
        self._loaded: dict[str, Any] = {}  # key -> jitted call of the exported program, or the shape tree
        self._keys: dict[tuple, str] = {}  # (name, function, static values, ..., argument specs) -> key
        self.exported = 0  # programs traced and exported by this process (for the tests and benches)
        self.read = 0  # programs read from the folder

    def _entry(self, key: str, parse: Callable[[bytes], Any]):
        """The parsed entry of `key`, or None when it is missing or damaged (one warning line, removed)."""
        data = self.entries.get(key)
        if data is None:
            return None
        try:
            value = parse(data)
        except Exception as error:  # noqa: BLE001 - bytes that pass the checksum but are no program of this JAX
            path = self.entries.entry_path(key)
            if self.entries.writable:
                path.unlink(missing_ok=True)
            _warn(f"program store entry {path} is damaged (it does not deserialize: {first_line(error)}); tracing "
                  f"it again")
            return None
        self.read += 1
        return value

    def call(self, name: str, fn: Callable, args: Sequence, static_argnums: Sequence[int],
             closed_over: Sequence, fingerprint: str):
        import jax

        static, dynamic = _split(args, static_argnums)
        leaves, treedef = jax.tree.flatten(dynamic)
        specs = [_abstract(leaf) for leaf in leaves]
        try:  # the key of a call seen before, without describing it again (a stream's decode calls this per window)
            seen = (name, fn, tuple(static.items()), closed_over, treedef, tuple(specs), fingerprint)
            key = self._keys.get(seen)
        except TypeError:  # an unhashable static value: described every time
            seen, key = None, None
        if key is None:
            key = program_key("program", name, fn, static, closed_over, treedef, specs, fingerprint)
            if seen is not None:
                self._keys[seen] = key
        if key not in self._loaded:
            exported = self._entry(key, lambda data: data if data == NOT_EXPORTABLE else jax.export.deserialize(data))
            if exported is None:
                exported = self._export(key, fn, static, treedef, specs)
                if exported is None:  # not exportable (or a program that fails as plain jit fails: raised here)
                    out = fn(*args)
                    self.entries.put(key, NOT_EXPORTABLE)  # a later run traces it as plain jit at once
                    self._loaded[key] = None
                    return out
            if isinstance(exported, bytes):  # NOT_EXPORTABLE: traced as always
                self._loaded[key] = None
            else:
                runner = jax.jit(exported.call)
                with _lapack_needed(b"lapack" in exported.mlir_module_serialized):  # lowered on this first call
                    out = runner(*leaves)
                self._loaded[key] = runner
                return out
        runner = self._loaded[key]
        return fn(*args) if runner is None else runner(*leaves)

    def _export(self, key: str, fn: Callable, static: dict, treedef, specs):
        import jax

        def program(*leaves):
            return fn(*_merged(static, list(jax.tree.unflatten(treedef, leaves))))

        program.__name__ = program.__qualname__ = key.rpartition("-")[0].replace(".", "_")
        try:
            exported = jax.export.export(jax.jit(program))(*specs)
            data = exported.serialize()
        except Exception:  # noqa: BLE001 - export refuses some programs (custom calls without a stable form)
            return None
        self.exported += 1
        self.entries.put(key, bytes(data))
        return exported

    def shapes(self, name: str, fn: Callable, args: Sequence, static_argnums: Sequence[int], fingerprint: str):
        import jax

        static, dynamic = _split(args, static_argnums)
        leaves, treedef = jax.tree.flatten(dynamic)
        specs = [_abstract(leaf) for leaf in leaves]
        key = program_key("shapes", name, fn, static, (), treedef, specs, fingerprint)
        tree = self._loaded.get(key)
        if tree is None:
            tree = self._entry(key, lambda data: shape_tree_from_json(json.loads(data.decode("utf-8"))))
        if tree is None:
            def shapes_of(*leaves):
                return fn(*_merged(static, list(jax.tree.unflatten(treedef, leaves))))

            shapes_of.__name__ = shapes_of.__qualname__ = "shapes_of_" + key.rpartition("-")[0].replace(".", "_")
            tree = jax.eval_shape(shapes_of, *specs)
            encoded = shape_tree_to_json(tree)
            if encoded is not None:
                self.exported += 1
                self.entries.put(key, json.dumps(encoded).encode("utf-8"))
        self._loaded[key] = tree
        return tree


def shape_tree_to_json(tree):
    """A pytree of ShapeDtypeStructs in dicts (string keys), lists and tuples as JSON values, or None when it
    holds anything else."""
    import jax

    if isinstance(tree, jax.ShapeDtypeStruct):
        return {"shape": list(tree.shape), "dtype": str(tree.dtype)}
    if isinstance(tree, dict) and type(tree) is dict and all(isinstance(key, str) for key in tree):
        items = {key: shape_tree_to_json(value) for key, value in tree.items()}
        return None if any(value is None for value in items.values()) else {"dict": items}
    if type(tree) in (list, tuple):
        items = [shape_tree_to_json(value) for value in tree]
        return None if any(value is None for value in items) else {type(tree).__name__: items}
    return None


def shape_tree_from_json(value):
    """The pytree `shape_tree_to_json` wrote; ValueError for anything else."""
    import jax
    import numpy as np

    if not isinstance(value, dict) or len(value) not in (1, 2):
        raise ValueError(f"not a shape tree node: {str(value)[:80]}")
    if "shape" in value:
        return jax.ShapeDtypeStruct(tuple(int(size) for size in value["shape"]), np.dtype(value["dtype"]))
    (kind, items), = value.items()
    if kind == "dict" and isinstance(items, dict):
        return {key: shape_tree_from_json(item) for key, item in items.items()}
    if kind in ("list", "tuple") and isinstance(items, list):
        return (list if kind == "list" else tuple)(shape_tree_from_json(item) for item in items)
    raise ValueError(f"not a shape tree node: {str(value)[:80]}")


_STORE: ProgramStore | None = None


def program_store() -> ProgramStore | None:
    """The store `enable_program_store` turned on (None while it is off)."""
    return _STORE


def enable_program_store(directory: str | os.PathLike | None = None) -> Path | None:
    """Turns the store on in `directory` (default: the folder ``programs`` of `default_cache_dir()`); returns
    the folder, or None when the cache is off or the folder cannot be made (one warning line). A folder that
    cannot be written is used read-only (one warning line)."""
    global _STORE
    try:
        import flatbuffers  # noqa: F401 - what jax.export serializes with
    except ImportError:
        _warn("the program store needs the flatbuffers package (python3 -m pip install flatbuffers); tracing "
              "without it")
        return None
    if directory is None:
        cache = default_cache_dir()
        if cache is None or os.environ.get(PROGRAMS_ENV, "on").strip().lower() in OFF:
            return None
        directory = cache / FOLDER_NAME
    folder = Path(directory).absolute()
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        _warn(f"program store folder {folder} cannot be made ({error.strerror or error}); tracing without it")
        return None
    problem = _write_problem(folder)
    if problem is not None:
        _warn(f"program store folder {folder} cannot be written ({problem.strerror or problem}); using it "
              f"read-only")
    _STORE = ProgramStore(folder, writable=problem is None)
    return folder


def disable_program_store() -> None:
    """Turns the store off: every `call` is its function's own call again."""
    global _STORE
    _STORE = None


def call(name: str, fn: Callable, args: Sequence, static_argnums: Sequence[int] = (), closed_over: Sequence = (),
         fingerprint: str | None = None):
    """`fn(*args)`; with the store on, through the exported program of this call's key (read from the store,
    else exported and written to it). static_argnums: the positions of the hashable non-array arguments (as
    `jax.jit`'s); closed_over: values `fn` closes over that change what it computes (they join the key);
    fingerprint: the model's (default: the one `for_model` set)."""
    store = _STORE
    if store is None:
        return fn(*args)
    return store.call(name, fn, tuple(args), tuple(static_argnums), tuple(closed_over),
                      _MODEL_FINGERPRINT.get() if fingerprint is None else str(fingerprint))


def output_shapes(name: str, fn: Callable, args: Sequence, static_argnums: Sequence[int] = ()):
    """`jax.eval_shape(fn, *args)` (args may be ShapeDtypeStructs) with the static arguments passed as they
    are; with the store on, the shape tree is read from the store when it holds this call's key."""
    import jax

    store = _STORE
    if store is None:
        static, dynamic = _split(tuple(args), tuple(static_argnums))
        return jax.eval_shape(lambda *values: fn(*_merged(static, list(values))), *dynamic)
    return store.shapes(name, fn, tuple(args), tuple(static_argnums), _MODEL_FINGERPRINT.get())


class StoredProgram:
    """A jitted function whose calls go through the store (`call`) while it is on: what a text encoder keeps
    as its forward pass. fingerprint: a function giving the weights' fingerprint (read on first stored call)."""

    def __init__(self, name: str, fn: Callable, closed_over: Sequence = (),
                 fingerprint: Callable[[], str] | None = None):
        self.name = name
        self.fn = fn
        self.closed_over = tuple(closed_over)
        self.fingerprint = fingerprint
        functools.update_wrapper(self, fn)

    def __call__(self, *args):
        if _STORE is None:
            return self.fn(*args)
        return call(self.name, self.fn, args, closed_over=self.closed_over,
                    fingerprint=None if self.fingerprint is None else self.fingerprint())


__all__ = ["FOLDER_NAME", "PROGRAMS_ENV", "ProgramStore", "StoredProgram", "call", "disable_program_store",
           "enable_program_store", "environment", "for_model", "output_shapes", "program_key", "program_store",
           "source_digest"]
