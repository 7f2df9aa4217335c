"""The live view answers its own page only, over real sockets on 127.0.0.1: the session's token,
its own Host and Origin; a client that hangs up prints nothing; half-sent requests time out
while new requests are served; a bad edit in ``watch`` is one sentence with the file and line
and the view goes on; no string in the data can end or change the page's script."""

from __future__ import annotations

import json
import os
import re
import socket
import struct
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from graylitho_cad.cli.live import LiveView
from graylitho_cad.io.view import view_data, view_html

PAYLOADS = ["<!--<script", "</script><script>alert(1)</script>", "<!--", "-->", "]]>",
            "</SCRIPT >", "<script>", "\u2028\u2029", "&lt;", "<\\/script>", "'\"`", "<!-- -->"]


def request(port: int, path: str, *, host: str | None = None, origin: str | None = None,
            timeout: float = 10.0) -> tuple[int, bytes]:
    """A GET over a fresh socket; the status and the body (written here, not urllib: the
    headers are exactly these)."""
    lines = [f"GET {path} HTTP/1.1", f"Host: {f'127.0.0.1:{port}' if host is None else host}",
             "Connection: close"]
    if origin:
        lines.append(f"Origin: {origin}")
    with socket.create_connection(("127.0.0.1", port), timeout=timeout) as s:
        s.sendall(("\r\n".join(lines) + "\r\n\r\n").encode())
        data = b""
        while chunk := s.recv(65536):
            data += chunk
    head, _, body = data.partition(b"\r\n\r\n")
    return int(head.split()[1]), body


@pytest.fixture
def live():
    view = LiveView(0)
    design = np.linspace(0, 2, 12, dtype=float).reshape(3, 4)
    view.publish(view_data(pixel=0.5, max_depth=2, polarity="resist", g_max=255,
                           design=design, facts=[("name", PAYLOADS[0])], title=PAYLOADS[1]))
    yield view
    view.close()


def token_of(view: LiveView) -> str:
    match = re.fullmatch(r"http://127\.0\.0\.1:(\d+)/([A-Za-z0-9_-]{20,})/", view.url)
    assert match and int(match[1]) == view.port
    return match[2]


def test_the_page_state_and_data_answer_with_the_token_and_own_host(live):
    port, token = live.port, token_of(live)
    for path in ("/", "/state", "/data.json"):
        status, body = request(port, f"/{token}{path}")
        assert status == 200, path
    assert json.loads(request(port, f"/{token}/state")[1])["version"] == 1
    assert request(port, f"/{token}/", host=f"localhost:{port}")[0] == 200
    assert request(port, f"/{token}/state", origin=f"http://127.0.0.1:{port}")[0] == 200
    assert request(port, f"/{token}/state", host=f"LOCALHOST:{port}",
                   origin=f"http://localhost:{port}")[0] == 200


@pytest.mark.parametrize("path", ["/", "/state", "/data.json", "/x/state", "/TOKEN/state"])
def test_without_the_token_nothing_is_answered(live, path):
    status, body = request(live.port, path.replace("TOKEN", token_of(live)[:-1]))
    assert status == 403 and b"maps" not in body


@pytest.mark.parametrize("host", ["evil.example:{port}", "evil.example", "127.0.0.1",
                                  "127.0.0.1:1", "localhost.evil.example:{port}", "",
                                  "[::1]:{port}", "0.0.0.0:{port}"])
def test_another_host_is_refused(live, host):
    """DNS rebinding: a foreign name that resolves to 127.0.0.1 still says its own name."""
    status, body = request(live.port, f"/{token_of(live)}/data.json",
                           host=host.format(port=live.port))
    assert status in (400, 403) and b"maps" not in body


@pytest.mark.parametrize("origin", ["http://evil.example", "http://evil.example:{port}",
                                    "null", "https://127.0.0.1:{port}",
                                    "http://127.0.0.1:{port}.evil.example"])
def test_another_origin_is_refused(live, origin):
    status, body = request(live.port, f"/{token_of(live)}/data.json",
                           origin=origin.format(port=live.port))
    assert status == 403 and b"maps" not in body


def test_tokens_differ_between_sessions():
    a, b = LiveView(0), LiveView(0)
    try:
        assert token_of(a) != token_of(b)
    finally:
        a.close()
        b.close()


def test_a_client_that_hangs_up_prints_nothing(live, capfd):
    token = token_of(live)
    big = np.random.default_rng(0).random((600, 600))
    live.publish(view_data(pixel=0.5, max_depth=1, polarity="resist", g_max=255, design=big))
    for _ in range(20):
        s = socket.create_connection(("127.0.0.1", live.port), timeout=5)
        s.sendall(f"GET /{token}/data.json HTTP/1.1\r\nHost: 127.0.0.1:{live.port}\r\n\r\n"
                  .encode())
        s.setsockopt(socket.SOL_SOCKET, socket.SO_LINGER, struct.pack("ii", 1, 0))
        s.close()  # reset at once, with the answer unread
    time.sleep(0.5)
    assert request(live.port, f"/{token}/state")[0] == 200  # still serving
    captured = capfd.readouterr()
    assert "Traceback" not in captured.err and "BrokenPipe" not in captured.err
    assert "Error" not in captured.err


def test_half_sent_requests_do_not_keep_new_ones_out(live):
    """200 clients that send half a request line and wait: a new request is answered within a
    few seconds, and the stalled ones are closed by the timeout."""
    stalled = []
    try:
        for _ in range(200):
            s = socket.create_connection(("127.0.0.1", live.port), timeout=5)
            s.sendall(b"GET /")
            stalled.append(s)
        start = time.monotonic()
        status, _ = request(live.port, f"/{token_of(live)}/state", timeout=20)
        took = time.monotonic() - start
        assert status == 200 and took < 8, took
        # The newest stalled connections are served next and closed at their timeout.
        closed = 0
        for s in stalled[-8:]:
            s.settimeout(10)
            try:
                closed += s.recv(100) == b""
            except ConnectionResetError:
                closed += 1
        assert closed == 8
    finally:
        for s in stalled:
            s.close()


def data_script(page: str) -> str:
    """The text of the data element as an HTML tokenizer reads it: from the start tag to the
    first ``</script`` (any case)."""
    start = page.index('<script id="graylitho-data" type="application/json">')
    start = page.index(">", start) + 1
    end = page.lower().index("</script", start)
    return page[start:end]


@pytest.mark.parametrize("payload", PAYLOADS)
def test_no_string_can_end_or_change_the_pages_script(payload):
    design = np.zeros((2, 3))
    data = view_data(pixel=1, max_depth=1, polarity="resist", g_max=255, design=design,
                     facts=[(payload, payload)], title=payload)
    page = view_html(data).decode("utf-8")
    text = data_script(page)
    # No "<" at all inside: the tokenizer cannot leave the script data state, whatever the
    # payload ("<!--" followed by "<script" would otherwise swallow the page's own script).
    assert "<" not in text and ">" not in text
    assert json.loads(text) == json.loads(json.dumps(data))
    assert page.lower().count("<script") == 2 and page.lower().count("</script") == 2


RECIPE = """\
canvas: {size: [20, 10], pixel: 0.5}
max_depth: 3
shapes:
  - type: surface
    at: [10, 5]
    size: [8, 6]
    height: "EXPR"
"""


def state_of(port: int, token: str) -> dict:
    status, body = request(port, f"/{token}/state")
    return json.loads(body) if status == 200 else {"version": 0, "error": None}


def test_watch_survives_a_bad_edit_and_keeps_serving(tmp_path):
    root = Path(__file__).resolve().parents[2]
    recipe = tmp_path / "r.yaml"
    recipe.write_text(RECIPE.replace("EXPR", "1 + 0.5 * sin(x)"))
    watch = subprocess.Popen(
        [sys.executable, "-m", "graylitho_cad.cli", "watch", str(recipe), "-o",
         str(tmp_path / "m.tif"), "--view", "--interval", "0.05"],
        cwd=tmp_path, env={**os.environ, "PYTHONPATH": str(root)}, stdout=subprocess.PIPE,
        stderr=subprocess.PIPE, text=True)
    try:
        first = watch.stdout.readline()
        url = first.split()[2]
        port, token = re.fullmatch(r"http://127\.0\.0\.1:(\d+)/(.+)/", url).groups()
        deadline = time.monotonic() + 60
        while state_of(int(port), token)["version"] < 1:
            assert time.monotonic() < deadline
            time.sleep(0.1)
        time.sleep(0.2)
        recipe.write_text(RECIPE.replace("EXPR", "(" * 300 + "x" + ")" * 300))
        line = watch.stderr.readline()
        assert line.startswith("graylitho: error: ") and "r.yaml" in line and "line" in line
        assert "nests more than" in line and "Traceback" not in line
        assert len(line) < 400
        state = state_of(int(port), token)
        assert state["version"] == 1 and "nests more than" in state["error"]
        recipe.write_text(RECIPE.replace("EXPR", "2 + 0 * x"))
        deadline = time.monotonic() + 60
        while state_of(int(port), token)["version"] < 2:
            assert time.monotonic() < deadline and watch.poll() is None
            time.sleep(0.1)
        assert state_of(int(port), token)["error"] is None
    finally:
        watch.terminate()
        _, err = watch.communicate(timeout=30)
    assert "Traceback" not in err
