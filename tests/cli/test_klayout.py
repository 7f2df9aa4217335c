"""KLayout beside the browser: a ``.lyp`` beside every GDSII/OASIS mask that KLayout reads (each
layer named by gray level and depth, coloured on the depth ramp), and ``watch --klayout`` sending
klive's one JSON line per save, checked against a listener of this test's own."""

from __future__ import annotations

import json
import os
import socket
import threading
import time

import pytest

from graylitho_cad.cli import main

lay = pytest.importorskip("klayout.lay")

RECIPE = """\
canvas: {size: [40, 20], pixel: 0.5}
max_depth: 4
polarity: resist
shapes:
  - type: lens_array
    at: [20, 10]
    lens: {diameter: 7, sag: SAG}
    pitch: [8, 8]
    count: [4, 2]
"""


def layers_in_klayout(mask, lyp) -> list[tuple[str, str, int]]:
    """(name, source, fill colour) of every layer KLayout shows once it loads ``lyp``."""
    view = lay.LayoutView()
    view.load_layout(str(mask), True)
    view.load_layer_props(str(lyp))
    out, it = [], view.begin_layers()
    while not it.at_end():
        node = it.current()
        out.append((node.name, node.source, node.fill_color & 0xFFFFFF))
        it.next()
    return out


@pytest.mark.parametrize("suffix, flat", [(".gds", False), (".oas", True)])
def test_klayout_reads_the_layer_properties_beside_a_mask(tmp_path, suffix, flat):
    recipe = tmp_path / "r.yaml"
    recipe.write_text(RECIPE.replace("SAG", "2"))
    mask = tmp_path / f"m{suffix}"
    assert main(["render", str(recipe), "-o", str(mask), "-q", *(["--flat"] if flat else [])]) \
        == 0
    lyp = tmp_path / "m.lyp"
    sidecar = json.loads((tmp_path / f"m{suffix}.json").read_text())
    key = "oasis" if suffix == ".oas" else "gds"
    assert sidecar[key]["layer_properties"] == "m.lyp"
    shown = layers_in_klayout(mask, lyp)
    # The layers the layout itself holds, read by KLayout (layer = gray level): one per level
    # the mask uses, each named in the .lyp.
    import klayout.db as kdb

    layout = kdb.Layout()
    layout.read(str(mask))
    layers = sorted(info.layer for info in layout.layer_infos()
                    if not layout.top_cell().bbox_per_layer(layout.layer(info)).empty())
    assert len(layers) > 1
    assert [source for _, source, _ in shown] == [f"{layer}/0@1" for layer in layers]
    # The linear calibration: level g of 255 develops g/255 of max_depth (4 µm).
    for (name, _, _), layer in zip(shown, layers):
        assert name == f"gray {layer}: {4 * layer / 255:.4g} µm deep"
    # Deeper layers are brighter (the depth ramp runs from dark violet to bright yellow).
    brightness = [sum((c >> s) & 0xFF for s in (0, 8, 16)) for _, _, c in shown]
    assert brightness[-1] > brightness[0]
    assert shown[-1][2] == 0xFDE725  # the deepest layer: the ramp's last colour


def test_the_layer_properties_are_refused_like_any_output(tmp_path, capsys):
    recipe = tmp_path / "r.yaml"
    recipe.write_text(RECIPE.replace("SAG", "2"))
    (tmp_path / "m.lyp").write_text("mine")
    assert main(["render", str(recipe), "-o", str(tmp_path / "m.gds")]) == 2
    assert "m.lyp" in capsys.readouterr().err
    assert (tmp_path / "m.lyp").read_text() == "mine" and not (tmp_path / "m.gds").exists()


class Listener:
    """A stand-in for KLayout's klive plugin on 127.0.0.1: records each line it is sent and
    answers as klive does."""

    def __init__(self) -> None:
        self.server = socket.create_server(("127.0.0.1", 0))
        self.port = self.server.getsockname()[1]
        self.messages: list[dict] = []
        self.thread = threading.Thread(target=self._serve, daemon=True)
        self.thread.start()

    def _serve(self) -> None:
        while True:
            try:
                conn, _ = self.server.accept()
            except OSError:
                return
            with conn:
                data = b""
                while not data.endswith(b"\n"):
                    chunk = conn.recv(4096)
                    if not chunk:
                        break
                    data += chunk
                self.messages.append(json.loads(data.decode()))
                conn.sendall(b"loaded\n")

    def close(self) -> None:
        self.server.close()


def save(path, text, stamp):
    tmp = path.with_suffix(".tmp")
    tmp.write_text(text)
    stamp[0] += 1_000_000_000
    os.utime(tmp, ns=(stamp[0], stamp[0]))
    os.replace(tmp, path)


def test_watch_klayout_sends_one_reload_per_save(tmp_path, monkeypatch, capsys):
    listener = Listener()
    monkeypatch.setenv("GRAYLITHO_KLIVE_PORT", str(listener.port))
    recipe, mask = tmp_path / "r.yaml", tmp_path / "m.gds"
    stamp = [time.time_ns()]
    save(recipe, RECIPE.replace("SAG", "2"), stamp)
    done = []
    thread = threading.Thread(target=lambda: done.append(main(
        ["watch", str(recipe), "-o", str(mask), "--klayout", "--max-renders", "3",
         "--interval", "0.01"])), daemon=True)
    thread.start()
    try:
        for count, sag in ((1, "2.5"), (2, "3")):
            deadline = time.monotonic() + 60
            while len(listener.messages) < count and time.monotonic() < deadline:
                time.sleep(0.01)
            assert len(listener.messages) == count
            save(recipe, RECIPE.replace("SAG", sag), stamp)
        thread.join(timeout=60)
    finally:
        listener.close()
    assert done == [0]
    assert listener.messages == [{"gds": str(mask.absolute()), "keep_position": True}] * 3
    assert "warning" not in capsys.readouterr().err


def test_watch_klayout_without_klayout_warns_once(tmp_path, monkeypatch, capsys):
    probe = socket.create_server(("127.0.0.1", 0))
    port = probe.getsockname()[1]
    probe.close()  # a port nothing listens on
    monkeypatch.setenv("GRAYLITHO_KLIVE_PORT", str(port))
    recipe, mask = tmp_path / "r.yaml", tmp_path / "m.oas"
    recipe.write_text(RECIPE.replace("SAG", "2"))
    assert main(["watch", str(recipe), "-o", str(mask), "--klayout", "--max-renders", "1"]) == 0
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("graylitho: warning: no KLayout answered on "
                                               f"127.0.0.1 port {port}")
    assert mask.exists()


def test_watch_klayout_needs_a_layout(tmp_path, capsys):
    recipe = tmp_path / "r.yaml"
    recipe.write_text(RECIPE.replace("SAG", "2"))
    assert main(["watch", str(recipe), "-o", str(tmp_path / "m.tif"), "--klayout"]) == 2
    assert "--klayout shows a GDSII or OASIS mask" in capsys.readouterr().err
