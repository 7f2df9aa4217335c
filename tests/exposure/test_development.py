"""The Mack development model and its fast marching, judged by closed forms and small models
written here.

The marcher's arrival times are set against the distance to a plane or a sphere over a uniform
speed and against the piecewise-linear time through two layers.

Mack's rate is typed again below from the published formula; the depths a flat front reaches are
integrals of 1 / R done by scipy's quadrature; the front beside a step edge is Fermat's least
time through two media, minimised numerically.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import quad
from scipy.optimize import brentq, minimize_scalar

from graylitho_cad.errors import CalibrationError
from graylitho_cad.exposure.forward.development import MackDevelopment, fit_mack
from graylitho_cad.exposure.forward.fast_marching import travel_time

PROCESS = {"r_max": 0.1, "r_min": 0.0005, "n": 5.0, "m_th": 0.3, "bleach": 2.0, "time": 60.0,
           "thickness": 10.0}


def mack(e, *, r_max, r_min, n, m_th, bleach, z=0.0, absorption=0.0, **_):
    """Mack's rate (µm/s) of resist whose inhibitor is exp(−bleach · e · exp(−α z))."""
    m = math.exp(-bleach * e * math.exp(-absorption * z))
    a = (n + 1) / (n - 1) * (1 - m_th) ** n
    return r_max * (a + 1) * (1 - m) ** n / (a + (1 - m) ** n) + r_min


@pytest.mark.parametrize("e", [0.0, 0.3, 0.6, 0.95])
def test_uniform_exposure_develops_rate_times_time(e):
    model = MackDevelopment(**PROCESS)
    depth = model.develop(np.full((6, 9), e), 0.5)
    expected = min(mack(e, **PROCESS) * PROCESS["time"], PROCESS["thickness"])
    assert np.allclose(depth, expected, rtol=1e-6, atol=1e-9)
    assert model.local_depth(np.array(e)) == pytest.approx(expected, rel=1e-12)


def test_absorption_against_the_integral_of_the_slowness():
    process = {**PROCESS, "absorption": 0.1}
    model = MackDevelopment(**process)

    def reached(d):
        return quad(lambda z: 1 / mack(0.7, z=z, **process), 0, d)[0] - process["time"]

    truth = brentq(reached, 1e-6, process["thickness"])
    errors = [abs(model.develop(np.full((3, 3), 0.7), 1.0, dz=dz)[1, 1] - truth)
              for dz in (0.4, 0.1)]
    assert errors[1] < 2e-3 and errors[1] < errors[0]
    assert model.local_depth(np.array([0.7]))[0] == pytest.approx(truth, abs=1e-4)


def test_lateral_development_beside_a_step_edge():
    """A fast half (e = 0.9) beside a slow half (0.6): the slow side is eaten sideways."""
    model = MackDevelopment(**PROCESS)
    pixel, t = 0.25, PROCESS["time"]
    exposure = np.full((4, 80), 0.6)
    exposure[:, :40] = 0.9
    depth = model.develop(exposure, pixel, dz=0.05)[2]
    fast, slow = mack(0.9, **PROCESS), mack(0.6, **PROCESS)

    def arrival(x, z):  # down the fast side to z', then straight through the slow side
        def through(zp):
            return zp / fast + math.hypot(x, z - zp) / slow
        best = minimize_scalar(through, bounds=(0, z), method="bounded").fun
        return min(z / slow, best, through(0.0), through(z))

    x = (np.arange(80) - 39.5) * pixel
    for i in range(42, 60):
        truth = brentq(lambda z, x=x[i]: arrival(x, z) - t, 1e-9, PROCESS["thickness"])
        assert depth[i] == pytest.approx(truth, abs=0.03), (x[i], depth[i], truth)
    assert depth[42] > slow * t + 0.5  # half a micrometre deeper than the pixel alone
    assert np.allclose(depth[:38], fast * t, atol=1e-6)
    assert np.allclose(model.local_depth(exposure[2, 40:]), slow * t)


def test_a_chip_fits_the_rate_parameters():
    hidden = {**PROCESS, "r_max": 0.08, "r_min": 0.001, "n": 4.0, "m_th": 0.45}
    e = np.linspace(0.05, 0.8, 16)
    depth = np.array([min(mack(v, **hidden) * hidden["time"], hidden["thickness"]) for v in e])
    fitted = fit_mack(e, depth, bleach=2.0, time=60.0, thickness=10.0)
    assert fitted.local_depth(e) == pytest.approx(depth, abs=1e-4)
    assert (fitted.r_max, fitted.r_min, fitted.n, fitted.m_th) == pytest.approx(
        (0.08, 0.001, 4.0, 0.45), rel=1e-2)


@pytest.mark.parametrize("values, message", [
    ({**PROCESS, "n": 1.0}, r"development: n=1\.0 must be > 1"),
    ({**PROCESS, "m_th": 1.2}, r"development: m_th=1\.2 must be in \[0, 1\)"),
    ({**PROCESS, "time": float("nan")}, r"development: time=nan must be > 0 s"),
    ({**PROCESS, "speed": 2}, r"development: unknown key 'speed'"),
    ({"kind": "mack", "r_max": 0.1}, r"development: 'bleach' is missing"),
    ({**PROCESS, "kind": "dill"}, r"development: kind='dill' is not a development model"),
])
def test_bad_parameters_are_one_sentence(values, message):
    with pytest.raises(CalibrationError, match=message):
        MackDevelopment.from_dict(values)


def test_a_grid_too_large_is_refused_before_any_work():
    model = MackDevelopment(**PROCESS)
    with pytest.raises(CalibrationError, match=r"exceed 60,000,000 grid nodes; give a larger dz"):
        model.develop(np.zeros((1080, 1920)), 0.5, dz=0.01)


@pytest.mark.slow
def test_a_mask_through_the_forward_model_and_the_front():
    """A mask's levels through the linear gray response and a 1.5 µm Gaussian, developed by the
    front: far from the edges of a uniform block, the flat-front depth R(e) · t; beside a step
    between two levels, deeper than the local model on the slow side."""
    from graylitho_cad.exposure.calibration.calibrations import load_calibration
    from graylitho_cad.exposure.forward.development import predict_developed
    from graylitho_cad.exposure.forward.model import ForwardModel
    from graylitho_cad.exposure.psf.spread import parse_psf

    model = ForwardModel(load_calibration("linear", max_depth=5.0), 0.5,
                         psf=parse_psf("gaussian 1.5 um"))
    gray = np.full((40, 80), 153, dtype=np.uint8)  # e = 0.6
    gray[:, :40] = 230  # e = 230 / 255
    development = MackDevelopment(**PROCESS)
    depth = predict_developed(model, gray, development, dz=0.1)
    t = PROCESS["time"]
    assert depth[20, 70] == pytest.approx(mack(153 / 255, **PROCESS) * t, abs=0.02)
    assert depth[20, 10] == pytest.approx(mack(230 / 255, **PROCESS) * t, abs=0.02)
    local = development.local_depth(model.blur(model.exposure(gray)))
    assert np.all(depth[20, 40:60] >= local[20, 40:60] - 0.02)
    assert np.max(depth[20, 40:60] - local[20, 40:60]) > 0.1


def _grid(shape, spacing):
    """Node coordinates, one array per axis, node 0 at the origin."""
    return np.meshgrid(*[np.arange(n) * h for n, h in zip(shape, spacing)], indexing="ij")


@pytest.mark.parametrize("axis", [0, 1, 2])
@pytest.mark.parametrize("order", [1, 2])
def test_a_plane_front_in_uniform_speed_arrives_at_distance_over_speed(axis, order):
    shape, spacing, v = (14, 9, 11), (0.2, 0.5, 0.35), 0.7
    x = _grid(shape, spacing)[axis]
    offset = 1.234  # between two nodes
    t = travel_time(x - offset, np.full(shape, v), spacing, order=order)
    assert np.allclose(t, (x - offset) / v, rtol=1e-12, atol=1e-12)  # signed: before, after


def test_a_sphere_in_uniform_speed_converges_to_the_distance_over_speed():
    """T = (r − r₀) / v outside (and inside, negative); the error shrinks as the grid refines."""
    v, r0 = 2.0, 1.0
    rms, worst = [], []
    for h in (0.5, 0.25, 0.125):
        x = np.arange(-4, 4 + h / 2, h)
        z, y, x = np.meshgrid(x, 0.8 * x, x, indexing="ij")
        r = np.sqrt(x ** 2 + y ** 2 + z ** 2)
        error = travel_time(r - r0, np.full(r.shape, v), (h, 0.8 * h, h)) - (r - r0) / v
        rms.append(float(np.sqrt(np.mean(error ** 2))))
        worst.append(float(np.abs(error).max()))
        assert worst[-1] < 0.25 * h  # within half a node's time (h / v = 0.5 h)
    assert rms[1] < 0.6 * rms[0] and rms[2] < 0.6 * rms[1]
    assert worst[2] < worst[1] < worst[0]


@pytest.mark.parametrize("axis", [0, 2])
def test_two_layers_give_a_piecewise_linear_time(axis):
    """A plane front through a slow layer then a fast one: T = z / v₁ to the interface (half
    way between two nodes), then z₁ / v₁ + (z − z₁) / v₂; the slope below is exactly 1 / v₂."""
    h, v1, v2 = 0.1, 0.5, 2.0
    shape = [3, 4, 3]
    shape[axis] = 60
    spacing = [0.3, 0.3, 0.3]
    spacing[axis] = h
    z = _grid(shape, spacing)[axis] - 0.05  # the front starts half way between nodes 0 and 1
    z1 = 2.0  # half way between nodes 20 and 21
    speed = np.where(z < z1, v1, v2)
    t = travel_time(z, speed, tuple(spacing))
    truth = np.where(z < z1, z / v1, z1 / v1 + (z - z1) / v2)
    error = np.abs(t - truth)
    assert error.max() < 0.2 * h * (1 / v1 - 1 / v2)  # only where the stencil spans the step
    assert np.all(error[z < z1] < 1e-12) and np.all(error[z > z1 + 10 * h] < 1e-4)
    below = np.diff(t, axis=axis)[np.delete(z, 0, axis=axis) > z1 + 20 * h]
    assert np.allclose(below, h / v2, rtol=1e-6)


def test_nodes_of_no_speed_are_never_reached():
    speed = np.ones((12, 12))
    speed[:, 6] = 0.0  # a wall
    y = _grid((12, 12), (1.0, 1.0))[0]
    t = travel_time(y - 5.5, speed, 1.0)  # the front runs along the wall, never across it
    assert np.all(np.isinf(t[:, 6]))
    speed = np.ones((12, 12))
    speed[:, 6] = 0.0
    x = _grid((12, 12), (1.0, 1.0))[1]
    t = travel_time(x - 2.5, speed, 1.0)
    assert np.all(np.isinf(t[:, 6:])) and np.allclose(t[:, :6], x[:, :6] - 2.5)


@pytest.mark.parametrize("phi, speed, spacing, order, message", [
    (np.zeros((2, 2, 2, 2)), np.ones((2, 2, 2, 2)), 1.0, 2, r"must be a non-empty 1-, 2- or 3-D"),
    (np.zeros((3, 4)), np.ones((4, 3)), 1.0, 2, r"speed of shape \(4, 3\) must have the shape"),
    (np.zeros((3, 4)), np.ones((3, 4)), (1.0,), 2, r"must be one length > 0 per axis \(2\)"),
    (np.zeros((3, 4)), np.ones((3, 4)), (1.0, -1.0), 2, r"must be one length > 0 per axis"),
    (np.zeros((3, 4)), np.ones((3, 4)), 1.0, 3, r"order=3 must be 1 or 2"),
    (np.full((3, 4), np.nan), np.ones((3, 4)), 1.0, 2, r"phi and speed must be finite"),
])
def test_bad_marching_input_is_one_sentence(phi, speed, spacing, order, message):
    with pytest.raises(CalibrationError, match="fast marching: .*" + message):
        travel_time(phi, speed, spacing, order=order)


def test_the_front_needs_no_package_beyond_the_dependencies(monkeypatch):
    """scikit-fmm made unimportable: the front is still marched (by the package's own solver)."""
    import sys

    monkeypatch.setitem(sys.modules, "skfmm", None)
    model = MackDevelopment(**PROCESS)
    depth = model.develop(np.full((3, 4), 0.5), 0.5)
    assert np.allclose(depth, mack(0.5, **PROCESS) * PROCESS["time"], rtol=1e-6)
