"""Every picture type, rendered on small inputs, checked for layout facts by this test's own
measurements: each text inside the picture, no two texts overlapping, both axes labelled (in
µm where they are lengths), a legend entry for every drawn series.

matplotlib figures are measured with their renderer's text extents; the previews (composed with
Pillow) by the boxes Pillow gives for each text they draw."""

from __future__ import annotations

import itertools
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

pytest.importorskip("matplotlib")


def overlapping(boxes, *, slack: float = 0.5) -> list[tuple[str, str]]:
    """Pairs of texts whose boxes (x0, y0, x1, y1) overlap by more than ``slack`` pixels."""
    out = []
    for (a, p), (b, q) in itertools.combinations(boxes, 2):
        if (min(p[2], q[2]) - max(p[0], q[0]) > slack
                and min(p[3], q[3]) - max(p[1], q[1]) > slack):
            out.append((a, b))
    return out


def figure_texts(fig) -> list[tuple[str, tuple[float, float, float, float]]]:
    """(text, box in pixels) of every text a drawn matplotlib figure shows: the tick labels
    within each axis's view, axis labels, titles, texts, legends and the figure's title."""
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    out, seen = [], set()

    def add(text) -> None:
        if text is not None and id(text) not in seen and text.get_visible() and \
                text.get_text().strip():
            seen.add(id(text))
            extent = text.get_window_extent(renderer)
            out.append((text.get_text(), (extent.x0, extent.y0, extent.x1, extent.y1)))

    for ax in fig.axes:
        if not ax.get_visible():
            continue
        if ax.axison:
            for axis in (ax.xaxis, ax.yaxis):
                lo, hi = sorted(axis.get_view_interval())
                pad = 1e-9 * (hi - lo)
                for tick in axis.get_major_ticks():
                    if lo - pad <= tick.get_loc() <= hi + pad:
                        for label in (tick.label1, tick.label2):
                            add(label)
                add(axis.label)
                add(axis.get_offset_text())
        for title in (ax.title, ax._left_title, ax._right_title):
            add(title)
        for text in ax.texts:
            add(text)
        legend = ax.get_legend()
        if legend is not None:
            for text in legend.get_texts():
                add(text)
    add(fig._suptitle)
    for text in fig.texts:
        add(text)
    return out


def check_figure(fig, *, length_axes: str = "xy") -> None:
    """The layout facts of a matplotlib figure."""
    width, height = fig.canvas.get_width_height()
    texts = figure_texts(fig)
    assert texts
    for text, (x0, y0, x1, y1) in texts:
        assert x0 >= -0.5 and y0 >= -0.5 and x1 <= width + 0.5 and y1 <= height + 0.5, \
            f"{text!r} is cut at the figure's edge"
    assert not overlapping(texts), overlapping(texts)
    for ax in fig.axes:
        if not ax.axison or ax.get_label() == "<colorbar>":
            continue
        assert ax.get_xlabel() and ax.get_ylabel(), f"unlabelled axis in {ax.get_title()!r}"
        drawn = [a for a in [*ax.get_lines(), *ax.patches, *ax.collections, *ax.containers]
                 if not str(a.get_label()).startswith("_")]
        legend = ax.get_legend()
        if drawn:
            assert legend is not None, f"no legend in {ax.get_title()!r}"
            named = {t.get_text() for t in legend.get_texts()}
            assert {str(a.get_label()) for a in drawn} <= named
    labels = " ".join(ax.get_xlabel() + " " + ax.get_ylabel() for ax in fig.axes)
    assert "um" not in labels.replace("µm", "")  # lengths written µm, never um
    if length_axes:
        assert "µm" in labels


def check_page(image, boxes) -> None:
    """The layout facts of a preview composed with Pillow."""
    from graylitho_cad.io.preview import micro

    width, height = image.size
    assert boxes
    for text, (x0, y0, x1, y1) in boxes:
        assert x0 >= 0 and y0 >= 0 and x1 <= width and y1 <= height, f"{text!r} is cut"
    assert not overlapping(boxes), overlapping(boxes)
    texts = [t for t, _ in boxes]
    assert f"x ({micro()})" in texts and f"y ({micro()})" in texts


def test_the_render_preview(tmp_path):
    from graylitho_cad.io.preview import preview_page

    depth = np.tile(np.linspace(0, 1.1, 400), (200, 1))
    table = (np.arange(256), np.arange(256) * 25 / 255)
    image, boxes = preview_page(np.zeros(depth.shape, np.uint8), pixel=0.5, g_max=255,
                                level_table=table, depth=depth, max_depth=15, reach=25,
                                calibration={"kind": "fitted", "name": "a curve with a long "
                                             "name", "illustrative": True},
                                title="a title long enough to wrap: " + "word " * 60,
                                quantity="predicted depth of the corrected mask")
    check_page(image, boxes)
    texts = [t for t, _ in boxes]
    assert any("reach 25 µm (beyond the bar)" in t for t in texts)
    assert "predicted depth of the corrected mask (µm)" in texts


def test_the_chip_preview_labels_only_what_fits():
    from graylitho_cad.io.preview import preview_page

    image = np.zeros((120, 400), np.uint8)
    cells = [(10 + 40 * k, 40, 114 + 2 * k) for k in range(9)]
    for x, _, g in cells:
        image[40:80, 2 * x - 20:2 * x + 20] = g
    g = np.arange(256)
    labels = [(x, 40, f"gray {level}", 20.0) for x, _, level in cells]
    labels += [(100.0, 45.0, "wide enough label", 200.0), (100.0, 45.0, "on top of it", 200.0)]
    page, boxes = preview_page(image, pixel=0.5, g_max=255, level_table=(g, g),
                               quantity="gray level", unit="", colour_top=130, labels=labels)
    check_page(page, boxes)
    texts = [t for t, _ in boxes]
    assert not any(t.startswith("gray 1") for t in texts)  # 20 µm cells: too narrow
    assert "wide enough label" in texts and "on top of it" not in texts


def test_the_preview_with_fields_names_them():
    from graylitho_cad.io.preview import preview_page

    depth = np.zeros((80, 160))
    g = np.arange(256)
    page, boxes = preview_page(np.zeros((80, 160), np.uint8), pixel=0.5, g_max=255,
                               level_table=(g, g / 25.5), depth=depth, max_depth=10,
                               fields=[(0.0, 0.0, 40.0, 40.0), (38.0, 0.0, 80.0, 40.0)])
    check_page(page, boxes)
    assert {"1", "2"} <= {t for t, _ in boxes}


def curve_fit(tmp_path):
    from graylitho_cad.exposure.calibration.calibrations import FittedCalibration
    from graylitho_cad.exposure.calibration.contrast import fit_curve, read_curve

    csv = tmp_path / "curve.csv"
    gray = np.arange(0, 256, 15)
    depth = np.clip((gray - 30) / 200, 0, 1) ** 1.3 * 12
    csv.write_text("gray,depth_um,std_um\n" + "".join(
        f"{g},{d:.4f},0.05\n" for g, d in zip(gray, depth)))
    fit = fit_curve(read_curve(csv), model="pchip", name="curve")
    return fit, FittedCalibration(fit)


def test_the_calibration_plot_and_the_old_curve(tmp_path):
    from graylitho_cad.io.calibration_plot import render_plot

    fit, calibration = curve_fit(tmp_path)
    gray = np.linspace(0, 255, 50)
    fig = render_plot(fit, calibration, old=("old", gray, gray / 255 * 10))
    check_figure(fig, length_axes="y")
    names = [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
    assert "old curve: old" in names and any(n.startswith("below threshold") for n in names)


def test_the_compare_and_response_plots():
    from graylitho_cad.io.profile_plot import render_profile_plot, render_response_plot

    u = np.linspace(0, 100, 201)
    design = np.where((u > 30) & (u < 70), -5.0, 0.0)
    check_figure(render_profile_plot(u, design, u, design + 0.1, np.full_like(u, 0.1),
                                     predicted=design * 0.9, title="scan vs design: RMS 0.1 um"))
    check_figure(render_response_plot([1, 2, 3], [1.1, 1.9, 3.2], xlabel="designed height, um",
                                      ylabel="measured height, um", title="response"))
    check_figure(render_response_plot([10, 100, 200], [1.0, 6.0, 11.0], xlabel="gray level",
                                      ylabel="depth, um", identity=False,
                                      curve=(np.arange(256), np.arange(256) / 20)),
                 length_axes="y")


def optics_result(focus: bool):
    z = np.linspace(10, 60, 40)
    return SimpleNamespace(
        report={"focal_length_um": 35.0 if focus else None,
                "orders": {"-1": 0.1, "0": 0.2, "1": 0.6} if focus else {}},
        axial_z=z, axial_peak=np.exp(-((z - 35) / 5) ** 2),
        focal_plane=np.outer(np.hanning(16), np.hanning(16)) if focus else None,
        focal_extent=(-4.0, 4.0, -4.0, 4.0) if focus else None)


@pytest.mark.parametrize("focus", [True, False])
def test_the_optics_plot(focus):
    from graylitho_cad.io.optics_plot import render_optics_plot

    fig = render_optics_plot({"design": optics_result(focus), "predicted": optics_result(focus)},
                             title="lens.yaml: wavelength 0.633 um, n 1.5")
    check_figure(fig, length_axes="x")
    titles = [ax.get_title() for ax in fig.axes]
    assert ("diffraction orders" in titles) == focus  # no empty panel
    assert any("focal-plane" in t for t in titles) == focus


def test_the_render_profile_plot():
    from graylitho_cad.io.preview import profile_figure

    depth = np.tile(np.linspace(0, 8, 80), (20, 1))
    check_figure(profile_figure(depth, line=(0.0, 5.0, 40.0, 5.0), pixel=0.5, max_depth=10.0,
                                predicted=depth * 0.9, title="r.yaml"), length_axes="xy")


def test_the_wafer_map():
    from graylitho_cad.design.wafer import Wafer
    from graylitho_cad.pipeline.wafer import wafer_figure

    wafer = Wafer(diameter=2000.0, die=Path("die.yaml"), pitch=(100.0, 80.0), exclusion=200.0,
                  offset=(0.0, 0.0), source=Path("w.yaml"))
    sites = wafer.sites((60.0, 40.0))
    fig = wafer_figure(wafer, sites, (60.0, 40.0))
    check_figure(fig)
    assert f"{len(sites)} sites" in fig.get_suptitle()
    names = [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
    assert "notch (bottom)" in names
    big = Wafer(diameter=2000.0, die=Path("die.yaml"), pitch=(400.0, 300.0), exclusion=100.0,
                offset=(0.0, 0.0))
    fig = wafer_figure(big, big.sites((380.0, 280.0)), (380.0, 280.0))
    check_figure(fig)
    labelled = {t.get_text() for t in fig.axes[0].texts}
    assert {f"{int(r)},{int(c)}" for r, c, _, _ in big.sites((380.0, 280.0))} == labelled
