"""The live view of ``graylitho watch --view``: the HTML view served on 127.0.0.1 (loopback
only), updated in place after every render.

The page (``/TOKEN/``) is the same self-contained view ``graylitho view`` writes; served over
HTTP it asks ``/TOKEN/state`` a few times a second for the render's version (and the last error)
and, when the version changes, fetches ``/TOKEN/data.json`` and redraws with the pan, zoom and
camera where the user left them.

Only the page's own requests are answered:

- ``TOKEN`` is a random string made for each session and printed in the URL: a request without
  it is refused (403), so a page of another site cannot guess where the design is;
- the ``Host`` header must be ``127.0.0.1:PORT`` or ``localhost:PORT`` and an ``Origin`` header,
  when sent, ``http://`` one of these (DNS rebinding: a foreign name that resolves to 127.0.0.1
  carries its own name in both);
- a client has :data:`TIMEOUT` seconds to send each part of its request, and
  :data:`WORKERS` threads serve the connections, newest first (a flood of half-sent requests
  waits for its timeouts while a new request is served); at most :data:`PENDING` connections
  wait, the oldest closed beyond;
- a client that hangs up is no error (nothing is printed).
"""

from __future__ import annotations

import collections
import contextlib
import json
import secrets
import threading
from http.server import BaseHTTPRequestHandler, HTTPServer

HOST = "127.0.0.1"
#: Seconds a client has for each read or write of a request.
TIMEOUT = 2.0
#: Threads that serve connections.
WORKERS = 8
#: Connections accepted and waiting for a thread; beyond, the oldest is closed.
PENDING = 256


class _PooledServer(HTTPServer):
    """An HTTP server whose connections are served by a fixed pool of threads, newest first."""

    request_queue_size = 128
    allow_reuse_address = True

    def __init__(self, address, handler) -> None:
        super().__init__(address, handler)
        self._pending: collections.deque = collections.deque()
        self._ready = threading.Condition()
        self._closing = False
        self._workers = [threading.Thread(target=self._work, daemon=True)
                         for _ in range(WORKERS)]
        for worker in self._workers:
            worker.start()

    def process_request(self, request, client_address) -> None:
        with self._ready:
            if len(self._pending) >= PENDING:
                old, _ = self._pending.popleft()
                self.shutdown_request(old)
            self._pending.append((request, client_address))
            self._ready.notify()

    def _work(self) -> None:
        while True:
            with self._ready:
                while not self._pending and not self._closing:
                    self._ready.wait()
                if self._closing:
                    return
                request, client_address = self._pending.pop()
            try:
                self.finish_request(request, client_address)
            except Exception:  # noqa: BLE001 (a client that hung up or sent garbage)
                pass
            finally:
                self.shutdown_request(request)

    def handle_error(self, request, client_address) -> None:  # quiet: no traceback
        pass

    def server_close(self) -> None:
        with self._ready:
            self._closing = True
            pending = list(self._pending)
            self._pending.clear()
            self._ready.notify_all()
        for request, _ in pending:
            self.shutdown_request(request)
        super().server_close()


class LiveView:
    """The current view data and a loopback HTTP server that hands it out."""

    def __init__(self, port: int = 0) -> None:
        self.lock = threading.Lock()
        self.version = 0
        self.data: dict | None = None
        self.error: str | None = None
        self.token = secrets.token_urlsafe(18)
        live = self

        class Handler(BaseHTTPRequestHandler):
            timeout = TIMEOUT

            def do_GET(self):  # noqa: N802 (the http.server name)
                if not live._own(self.headers):
                    return self._send(403, b"forbidden", "text/plain")
                prefix = f"/{live.token}/"
                path = self.path.split("?")[0]
                if not path.startswith(prefix):
                    return self._send(403, b"forbidden", "text/plain")
                path = "/" + path[len(prefix):]
                with live.lock:
                    data, version, error = live.data, live.version, live.error
                if data is None:
                    return self._send(503, b"no render yet", "text/plain")
                if path == "/":
                    from ..io.view import view_html

                    return self._send(200, view_html(data), "text/html; charset=utf-8")
                if path == "/data.json":
                    return self._send(200, json.dumps(data).encode(), "application/json")
                if path == "/state":
                    body = json.dumps({"version": version, "error": error}).encode()
                    return self._send(200, body, "application/json")
                return self._send(404, b"not found", "text/plain")

            def _send(self, status: int, body: bytes, kind: str) -> None:
                with contextlib.suppress(OSError):  # the client hung up
                    self.send_response(status)
                    self.send_header("Content-Type", kind)
                    self.send_header("Content-Length", str(len(body)))
                    self.send_header("Cache-Control", "no-store")
                    self.send_header("X-Content-Type-Options", "nosniff")
                    self.send_header("Referrer-Policy", "no-referrer")
                    self.end_headers()
                    self.wfile.write(body)

            def log_message(self, *args) -> None:  # quiet: the watch prints its own lines
                pass

        self.server = _PooledServer((HOST, port), Handler)
        self.port = self.server.server_address[1]
        self.thread = threading.Thread(target=self.server.serve_forever, daemon=True)
        self.thread.start()

    def _own(self, headers) -> bool:
        """Whether a request's Host (and Origin, if any) name this server itself."""
        hosts = {f"{HOST}:{self.port}", f"localhost:{self.port}"}
        if (headers.get("Host") or "").strip().lower() not in hosts:
            return False
        origin = headers.get("Origin")
        return origin is None or origin.strip().lower() in {f"http://{h}" for h in hosts}

    @property
    def url(self) -> str:
        return f"http://{HOST}:{self.port}/{self.token}/"

    def publish(self, data: dict) -> None:
        """A new render: the page picks it up at its next poll."""
        with self.lock:
            self.version += 1
            self.data = {**data, "version": self.version}
            self.error = None

    def fail(self, message: str) -> None:
        """A render that failed: the page shows the message over the last good render."""
        with self.lock:
            self.error = message

    def close(self) -> None:
        self.server.shutdown()
        self.server.server_close()
