"""`t2lm serve`: the model behind a local HTTP server (FastAPI on uvicorn; the `serve` extra).

`app.create_app` builds the API (its routes and error answers are described there), `store.MotionStore` keeps
the motions it makes, and `serve` runs an app on a host and port until Ctrl-C or SIGTERM:

    from t2lm_jax.serve import serve
    from t2lm_jax.serve.app import create_app
    serve(create_app(), "127.0.0.1", 8000)

This package's modules import fastapi and uvicorn only where they need them, so the package itself can be
imported without the extra.
"""

from __future__ import annotations

import contextlib
import ipaddress
import signal
import socket
import threading
from typing import Callable, Sequence

from t2lm_jax.errors import T2LMError

SERVE_EXTRA_HINT = 'pip install -e ".[serve]"'


def missing_serve_extra() -> str | None:
    """The name of the first package of the serve extra that cannot be imported (fastapi, uvicorn), or None."""
    for name in ("fastapi", "uvicorn"):
        try:
            __import__(name)
        except ImportError:
            return name
    return None


def is_loopback(host: str) -> bool:
    """Whether `host` names this machine only (localhost, 127.0.0.0/8, ::1): a server bound there is not
    reachable from the network."""
    if host.strip().lower() == "localhost":
        return True
    try:
        return ipaddress.ip_address(host.strip().strip("[]")).is_loopback
    except ValueError:
        return False


def url_of(host: str, port: int) -> str:
    """http://HOST:PORT (an IPv6 address in brackets)."""
    host = host.strip().strip("[]")
    return f"http://[{host}]:{port}" if ":" in host else f"http://{host}:{port}"


def listening_socket(host: str, port: int) -> socket.socket:
    """A TCP socket bound to host:port (what uvicorn then serves on); T2LMError naming --host or --port when
    the address cannot be resolved or taken."""
    try:
        infos = socket.getaddrinfo(host.strip().strip("[]"), port, type=socket.SOCK_STREAM, flags=socket.AI_PASSIVE)
    except (socket.gaierror, UnicodeError) as error:
        raise T2LMError(f"--host={host}: not an address to listen on ({getattr(error, 'strerror', None) or error})") \
            from None
    family, kind, protocol, _, address = min(infos, key=lambda info: info[0] != socket.AF_INET)  # IPv4 first
    sock = socket.socket(family, kind, protocol)
    try:
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        if family == socket.AF_INET6:
            with contextlib.suppress(OSError):
                sock.setsockopt(socket.IPPROTO_IPV6, socket.IPV6_V6ONLY, 1)
        sock.bind(address)
    except OSError as error:
        sock.close()
        raise T2LMError(f"--port={port}: cannot listen on {url_of(host, port)} ({error.strerror or error})") from None
    sock.set_inheritable(True)
    return sock


def serve(app, host: str, port: int, on_ready: Callable[[str], None] = print,
          on_stop: Callable[[str], None] = print, sock: socket.socket | None = None) -> int | None:
    """Runs `app` on uvicorn at host:port (on `sock` when given: a `listening_socket` bound there, closed
    here) until SIGINT or SIGTERM (a second Ctrl-C stops at once, without waiting for requests in progress).
    `on_ready` gets the URL once the socket is bound, `on_stop` one line when the server has stopped. Returns
    the number of the signal that stopped it (None if none did).

    uvicorn handles the stop signals itself: the block runs inside `interrupts.handled_by_caller()`, so the
    CLI's stop watchdog leaves the shutdown to it, and the signal is not raised again once uvicorn is done."""
    import uvicorn

    from t2lm_jax.interrupts import handled_by_caller

    sock = listening_socket(host, port) if sock is None else sock
    config = uvicorn.Config(app, log_level="warning", access_log=False, loop="asyncio", lifespan="on",
                            timeout_graceful_shutdown=5)
    server = _server_class()(config)
    try:
        on_ready(url_of(host, port))
        with handled_by_caller():
            server.run(sockets=[sock])
    finally:
        sock.close()
    if server.stopped_by is not None:
        on_stop(f"stopped by {signal.Signals(server.stopped_by).name}")
    return server.stopped_by


@contextlib.contextmanager
def serving_in_thread(app, timeout: float = 60.0):
    """`app` served by uvicorn on a free loopback port in a background thread (for tests and benches): yields
    its base URL once GET /api/health answers, and stops the server when the block ends."""
    import time
    import urllib.request

    import uvicorn

    sock = listening_socket("127.0.0.1", 0)
    base = url_of("127.0.0.1", sock.getsockname()[1])
    server = uvicorn.Server(uvicorn.Config(app, log_level="warning", access_log=False, loop="asyncio",
                                           lifespan="on"))
    thread = threading.Thread(target=server.run, kwargs={"sockets": [sock]}, daemon=True)
    thread.start()
    try:
        deadline = time.monotonic() + timeout
        while True:
            try:
                with urllib.request.urlopen(base + "/api/health", timeout=2) as answer:
                    if answer.status == 200:
                        break
            except OSError:
                if time.monotonic() > deadline:
                    raise
                time.sleep(0.1)
        yield base
    finally:
        server.should_exit = True
        thread.join(timeout=20)
        sock.close()


def _server_class():
    import uvicorn

    class Server(uvicorn.Server):
        """uvicorn's server, its stop signals recorded (`stopped_by`) and not raised again after the shutdown."""

        stopped_by: int | None = None

        @contextlib.contextmanager
        def capture_signals(self):
            if threading.current_thread() is not threading.main_thread():
                yield
                return

            def stop(number, frame):
                if self.stopped_by is None:
                    self.stopped_by = number
                self.handle_exit(number, frame)

            previous = {number: signal.signal(number, stop) for number in (signal.SIGINT, signal.SIGTERM)}
            try:
                yield
            finally:
                for number, handler in previous.items():
                    signal.signal(number, handler)

    return Server



__all__: Sequence[str] = ("serve", "serving_in_thread", "missing_serve_extra", "is_loopback", "url_of", "listening_socket",
                          "SERVE_EXTRA_HINT")
