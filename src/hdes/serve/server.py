"""Running the app with uvicorn: in the foreground (`hdes serve`) or in a background thread
(notebooks, tests, scripts):

    with serving(create_app(hdes.Predictor())) as url:   # http://127.0.0.1:<free port>/
        ...
"""

from __future__ import annotations

import os
import socket
import threading
import time
from contextlib import contextmanager
from typing import Iterator


def _uvicorn():
    try:
        import uvicorn
    except ImportError:
        raise ImportError("hdes serve needs uvicorn: pip install 'hdes[serve]'") from None
    return uvicorn


def check_address(host: str, port: int) -> None:
    """OSError naming --host/--port and the fix unless a server can listen on host:port (tried with
    a socket closed at once; port 0 picks a free one)."""
    if not 0 <= port <= 65535:
        raise ValueError(f"--port {port}: not a port number (0-65535)")
    try:
        with socket.create_server((host, port)):
            pass
    except OSError as error:
        raise OSError(f"--host {host} --port {port}: cannot listen there ({os.strerror(error.errno) if error.errno else error}); "
                      "choose another --port (or --host)") from None


def run_server(app, host: str = "127.0.0.1", port: int = 8000) -> None:
    """Serve until Ctrl-C."""
    _uvicorn().run(app, host=host, port=port, log_level="warning")


@contextmanager
def serving(app, host: str = "127.0.0.1", port: int = 0, startup_timeout_s: float = 30.0) -> Iterator[str]:
    """Serve in a background thread; yields the base URL (port 0: a free port). Stops on exit."""
    uvicorn = _uvicorn()
    server = uvicorn.Server(uvicorn.Config(app, host=host, port=port, log_level="warning"))
    thread = threading.Thread(target=server.run, daemon=True)
    thread.start()
    deadline = time.monotonic() + startup_timeout_s
    while not server.started:
        if not thread.is_alive() or time.monotonic() > deadline:
            raise RuntimeError(f"the server did not start on {host}:{port}")
        time.sleep(0.05)
    bound_port = server.servers[0].sockets[0].getsockname()[1]
    try:
        yield f"http://{host}:{bound_port}/"
    finally:
        server.should_exit = True
        thread.join(timeout=10)
