"""Reload a layout in a running KLayout: the klive plugin's protocol, as gdsfactory's ``show()``
speaks it.

klive (a KLayout plugin, "klive" in KLayout's package manager) listens on 127.0.0.1 port 8082;
a client connects, sends one JSON line ``{"gds": "/absolute/path.gds", "keep_position": true}``
and may read one reply line; KLayout then opens the file, or reloads it keeping the view where it
is. Nothing is sent but the path: the layout is read from the disk by KLayout itself.
"""

from __future__ import annotations

import json
import os
import socket
from pathlib import Path

#: klive's port.
KLIVE_PORT = 8082
#: Seconds to connect, and to wait for klive's reply.
CONNECT_TIMEOUT, REPLY_TIMEOUT = 0.5, 0.5


def klive_port() -> int:
    """The port klive listens on: ``GRAYLITHO_KLIVE_PORT`` when set, else 8082."""
    text = os.environ.get("GRAYLITHO_KLIVE_PORT", "").strip()
    return int(text) if text.isdigit() else KLIVE_PORT


def klive_message(path: str | os.PathLike, *, keep_position: bool = True) -> bytes:
    """The one line sent for ``path``.

    >>> klive_message("/tmp/a.gds")
    b'{"gds": "/tmp/a.gds", "keep_position": true}\\n'
    """
    data = {"gds": str(Path(path).absolute()), "keep_position": keep_position}
    return (json.dumps(data) + "\n").encode("utf-8")


def show(path: str | os.PathLike, *, port: int | None = None) -> str | None:
    """Ask a running KLayout to open (or reload) ``path``; returns None when klive took it,
    else one sentence saying why not (nothing listening, the connection refused)."""
    port = klive_port() if port is None else port
    try:
        conn = socket.create_connection(("127.0.0.1", port), timeout=CONNECT_TIMEOUT)
    except OSError as error:
        return (f"no KLayout answered on 127.0.0.1 port {port} ({error.strerror or error}); "
                f"start KLayout with the klive plugin to see each save, or open "
                f"{Path(path).name} by hand")
    with conn:
        try:
            conn.sendall(klive_message(path))
            conn.settimeout(REPLY_TIMEOUT)
            conn.recv(1024)  # klive's acknowledgement; an old klive sends none
        except TimeoutError:
            pass
        except OSError as error:
            return f"KLayout on 127.0.0.1 port {port} dropped the connection ({error})"
    return None
