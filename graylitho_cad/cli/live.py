"""The live view of ``graylitho watch --view``: the HTML view served on 127.0.0.1 (loopback
only), updated in place after every render.

The page (``/``) is the same self-contained view ``graylitho view`` writes; served over HTTP it
asks ``/state`` a few times a second for the render's version (and the last error) and, when the
version changes, fetches ``/data.json`` and redraws with the pan, zoom and camera where the user
left them.
"""

from __future__ import annotations

import json
import threading
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer

HOST = "127.0.0.1"


class LiveView:
    """The current view data and a loopback HTTP server that hands it out."""

    def __init__(self, port: int = 0) -> None:
        self.lock = threading.Lock()
        self.version = 0
        self.data: dict | None = None
        self.error: str | None = None
        live = self

        class Handler(BaseHTTPRequestHandler):
            def do_GET(self):  # noqa: N802 (the http.server name)
                path = self.path.split("?")[0]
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
                self.send_response(status)
                self.send_header("Content-Type", kind)
                self.send_header("Content-Length", str(len(body)))
                self.send_header("Cache-Control", "no-store")
                self.end_headers()
                self.wfile.write(body)

            def log_message(self, *args) -> None:  # quiet: the watch prints its own lines
                pass

        self.server = ThreadingHTTPServer((HOST, port), Handler)
        self.server.daemon_threads = True
        self.thread = threading.Thread(target=self.server.serve_forever, daemon=True)
        self.thread.start()

    @property
    def url(self) -> str:
        return f"http://{HOST}:{self.server.server_address[1]}/"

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
