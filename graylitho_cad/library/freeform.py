"""Free-form micro-optics: random diffusers and surfaces given as expressions of x, y, r, θ
(heights of the relief, µm)."""

from __future__ import annotations

import functools
import math
from collections.abc import Callable
from typing import TYPE_CHECKING, Annotated, Any

import numpy as np
from pydantic import Field

from ..errors import ShapeError
from .form import ColumnForm, half_size, rect
from .lenses import Index, _Values
from .mesh import TriMesh, heightfield
from .registry import Length, Length0, Params, shape
from .solids import Size2
from .surfaces import spline_block

if TYPE_CHECKING:
    from build123d import Part


# --- diffuser ------------------------------------------------------------------------------------

#: Cosine modes of a diffuser's random surface.
DIFFUSER_MODES = 256


def diffuser_modes(*, seed: int, correlation_length: float,
                   count: int = DIFFUSER_MODES) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(kx, ky, phase) of the diffuser's cosines, from the seed alone.

    Wave vectors are Gaussian with standard deviation √2 / ℓ per component, so that the
    surface's autocorrelation is exp(−d² / ℓ²); phases uniform in [0, 2π). The numbers come
    from PCG64's raw 64-bit stream (stable across numpy versions and machines) through
    Box-Muller, not from numpy's distribution methods.
    """
    raw = np.random.PCG64(seed).random_raw(3 * count)
    u = (raw >> np.uint64(11)).astype(np.float64) * 2.0 ** -53
    u1, u2, u3 = u[:count], u[count:2 * count], u[2 * count:]
    radius = np.sqrt(-2.0 * np.log1p(-u1)) * math.sqrt(2.0) / correlation_length
    return radius * np.cos(2 * np.pi * u2), radius * np.sin(2 * np.pi * u2), 2 * np.pi * u3


def diffuser_height(x: np.ndarray, y: np.ndarray, *, rms: float, correlation_length: float,
                    seed: int, offset: float | None = None,
                    modes: int = DIFFUSER_MODES) -> np.ndarray:
    """offset + rms · √(2 / M) Σ cos(kx_i x + ky_i y + φ_i), x and y from the footprint's
    centre, µm."""
    kx, ky, phase = diffuser_modes(seed=seed, correlation_length=correlation_length,
                                   count=modes)
    x, y = np.broadcast_arrays(np.asarray(x, np.float64), np.asarray(y, np.float64))
    out = np.zeros(x.shape)
    flat_x, flat_y, flat = x.ravel(), y.ravel(), out.reshape(-1)
    chunk = max(1, 4_000_000 // len(kx))
    for i in range(0, flat.size, chunk):
        arg = flat_x[i:i + chunk, None] * kx + flat_y[i:i + chunk, None] * ky + phase
        flat[i:i + chunk] = np.cos(arg).sum(axis=1)
    return _diffuser_offset(rms, offset) + rms * math.sqrt(2 / len(kx)) * out


def diffuser_grid_height(xs: np.ndarray, ys: np.ndarray, *, rms: float,
                         correlation_length: float, seed: int, offset: float | None = None,
                         modes: int = DIFFUSER_MODES,
                         turn: tuple[float, float] | None = None) -> np.ndarray:
    """:func:`diffuser_height` on the grid of columns ``xs`` and rows ``ys`` (µm from the
    footprint's centre), shape (len(ys), len(xs)), to rounding: cos(kx x + ky y + φ) =
    cos(kx x) cos(ky y + φ) − sin(kx x) sin(ky y + φ), so a grid point costs products, not
    cosines. The modes are summed one after the other, so each value is the same whatever
    grid holds its row and column.

    ``turn``: (cos, sin) of the diffuser's rotation, the grid being in the unturned frame
    (each wave vector turns with it).
    """
    kx, ky, phase = diffuser_modes(seed=seed, correlation_length=correlation_length,
                                   count=modes)
    if turn is not None:
        c, s = turn
        kx, ky = c * kx - s * ky, s * kx + c * ky
    xs, ys = np.asarray(xs, np.float64).ravel(), np.asarray(ys, np.float64).ravel()
    row = np.multiply.outer(ys, ky) + phase
    cos_r, sin_r = np.cos(row).T.copy(), np.sin(row).T.copy()
    out = np.zeros((len(ys), len(xs)))
    for j in range(0, len(xs), _GRID_COLUMNS):  # blocks of columns bound the factors' memory
        col = np.multiply.outer(xs[j:j + _GRID_COLUMNS], kx)
        cos_c, sin_c = np.cos(col).T.copy(), np.sin(col).T.copy()
        block = out[:, j:j + _GRID_COLUMNS]
        term = np.empty_like(block)
        for m in range(len(kx)):
            np.multiply(cos_r[m][:, None], cos_c[m], out=term)
            block += term
            np.multiply(sin_r[m][:, None], sin_c[m], out=term)
            block -= term
    return _diffuser_offset(rms, offset) + rms * math.sqrt(2 / len(kx)) * out


#: Columns of the grid whose cosine factors :func:`diffuser_grid_height` holds at once.
_GRID_COLUMNS = 512


def _diffuser_extreme(p, step: float, pick) -> float:
    """``pick`` (np.min or np.max) of the surface on the grid of ``step``, in blocks of rows."""
    xs, ys = _diffuser_grid(p.size, p.correlation_length, step)
    return float(pick([pick(diffuser_grid_height(
        xs, ys[k:k + 256], rms=p.rms, correlation_length=p.correlation_length, seed=p.seed,
        offset=p.offset, modes=p.modes)) for k in range(0, len(ys), 256)]))


def _diffuser_offset(rms: float, offset: float | None) -> float:
    return 4 * rms if offset is None else offset


def _diffuser_grid(size, correlation_length: float, step: float):
    sx, sy = size
    xs = np.linspace(-sx / 2, sx / 2, max(2, math.ceil(sx / step) + 1))
    ys = np.linspace(-sy / 2, sy / 2, max(2, math.ceil(sy / step) + 1))
    return xs, ys


def _diffuser_curvature(rms: float, correlation_length: float, seed: int, size,
                        modes: int) -> float:
    """Largest second derivative of the surface, 1/µm, sampled every ℓ / 8 (times 1.25)."""
    kx, ky, phase = diffuser_modes(seed=seed, correlation_length=correlation_length,
                                   count=modes)
    xs, ys = _diffuser_grid(size, correlation_length, correlation_length / 8)
    x, y = (a.ravel() for a in np.meshgrid(xs, ys, indexing="ij"))
    worst = 0.0
    for i in range(0, len(x), 8192):
        c = np.cos(x[i:i + 8192, None] * kx + y[i:i + 8192, None] * ky + phase)
        hxx, hyy, hxy = (c * kx * kx).sum(1), (c * ky * ky).sum(1), (c * kx * ky).sum(1)
        eig = np.abs((hxx + hyy) / 2) + np.sqrt(((hxx - hyy) / 2) ** 2 + hxy ** 2)
        worst = max(worst, float(eig.max()))
    return 1.25 * rms * math.sqrt(2 / len(kx)) * worst


#: Most correlation cells times modes of a diffuser: finding its lowest and highest points
#: samples 320 points a cell, each a sum over the modes (about 2.5 µs a cell and mode on a busy
#: 2-core machine: the bound is about a minute of validation).
MAX_DIFFUSER_WORK = 2e7


def _check_diffuser(p: Params) -> str | None:
    cells = p.size[0] * p.size[1] / p.correlation_length ** 2
    if cells > 4e6:
        return (f"a {p.size[0]:g} x {p.size[1]:g} µm diffuser of correlation_length="
                f"{p.correlation_length:g} µm holds over 4·10⁶ correlation cells; use a larger "
                f"correlation_length or tile a smaller one with array")
    if cells * p.modes > MAX_DIFFUSER_WORK:
        return (f"a {p.size[0]:g} x {p.size[1]:g} µm diffuser of correlation_length="
                f"{p.correlation_length:g} µm holds {cells:.3g} correlation cells; with "
                f"{p.modes} modes that is {cells * p.modes:.3g} cell-modes, more than the "
                f"{MAX_DIFFUSER_WORK:.3g} checked in reasonable time (about "
                f"{cells * p.modes * 2.5e-6:.0f} s): use a larger correlation_length, fewer "
                f"modes, or tile a smaller one with array")
    low = _diffuser_extreme(p, p.correlation_length / 8, np.min)
    if low < 0:
        return (f"the surface dips {-low:.3g} µm below z = 0 with offset="
                f"{_diffuser_offset(p.rms, p.offset):g} µm; raise offset")
    return None


def _diffuser_top(p) -> float:
    return _diffuser_top_of(tuple(p.size), p.rms, p.correlation_length, p.seed, p.offset,
                            p.modes)


@functools.lru_cache(maxsize=64)
def _diffuser_top_of(size, rms, correlation_length, seed, offset, modes) -> float:
    """The top, once per diffuser (the budget and the scene both ask)."""
    return _diffuser_extreme(_Values(size=size, rms=rms, correlation_length=correlation_length,
                                     seed=seed, offset=offset, modes=modes),
                             correlation_length / 16, np.max)


def diffuser_mesh(*, size, rms: float, correlation_length: float, seed: int = 0,
                  offset: float | None = None, modes: int = DIFFUSER_MODES,
                  tolerance: float) -> TriMesh:
    """Closed mesh of the diffuser on a square grid: a cell split along its diagonal errs by at
    most κ h² / 4 (κ the largest second derivative), h the largest step within the
    tolerance."""
    kappa = _diffuser_curvature(rms, correlation_length, seed, size, modes)
    step = min(math.sqrt(4 * tolerance / kappa), correlation_length / 4)
    xs, ys = _diffuser_grid(size, correlation_length, step)
    if len(xs) * len(ys) > 10_000_000:
        raise ShapeError(f"the diffuser needs {len(xs) * len(ys):.3g} grid nodes within "
                         f"tolerance={tolerance:g} µm; use a coarser tolerance or a smaller one")
    heights = diffuser_height(xs[:, None], ys[None, :], rms=rms,
                              correlation_length=correlation_length, seed=seed, offset=offset,
                              modes=modes)
    return heightfield(xs, ys, heights)


def _inside_only(inside, u, v, fn):
    """``fn(u, v)`` where ``inside`` holds, NaN elsewhere (``fn`` sees only those points)."""
    inside, u, v = np.broadcast_arrays(inside, u, v)
    out = np.full(inside.shape, np.nan)
    if inside.any():
        out[inside] = fn(u[inside], v[inside])
    return out


def _grid_axes(u, v):
    """(columns, rows) when the points are the rows and columns of a grid (u along the last
    axis only, v along the first only), else None."""
    if np.ndim(u) != 2 or np.ndim(v) != 2:
        return None
    u, v = np.asarray(u), np.asarray(v)
    if (u.shape[0] > 1 and not np.array_equal(u, np.broadcast_to(u[:1], u.shape))) or \
            (v.shape[1] > 1 and not np.array_equal(v, np.broadcast_to(v[:, :1], v.shape))):
        return None
    return u[0], v[:, 0]


def _diffuser_columns(p, u, v):
    """The diffuser's cosines inside its footprint: on rows and columns (an unturned diffuser)
    as products of row and column factors, else point by point."""
    sx, sy = p.size
    axes = _grid_axes(u, v)
    if axes is None:
        return _inside_only(rect(u, v, sx / 2, sy / 2), u, v, lambda a, b: diffuser_height(
            a, b, rms=p.rms, correlation_length=p.correlation_length, seed=p.seed,
            offset=p.offset, modes=p.modes))
    cols, rows = axes
    out = np.full((len(rows), len(cols)), np.nan)
    j = np.flatnonzero(np.abs(cols) <= sx / 2)
    i = np.flatnonzero(np.abs(rows) <= sy / 2)
    if len(i) and len(j):
        out[i[0]:i[-1] + 1, j[0]:j[-1] + 1] = diffuser_grid_height(
            cols[j[0]:j[-1] + 1], rows[i[0]:i[-1] + 1], rms=p.rms,
            correlation_length=p.correlation_length, seed=p.seed, offset=p.offset,
            modes=p.modes)
    out = np.where((np.abs(rows) <= sy / 2)[:, None] & (np.abs(cols) <= sx / 2), out, np.nan)
    return np.broadcast_to(out, np.broadcast_shapes(np.shape(u), np.shape(v)))


def _diffuser_turned_grid(p, dx, dy, c, s):
    """The top of the diffuser turned by (c, s) on the grid of columns ``dx`` and rows ``dy``
    (µm from its centre, in the unturned frame): the same cosines, with turned wave vectors,
    as row and column factors; NaN outside the turned footprint."""
    sx, sy = p.size
    ddx, ddy = np.broadcast_arrays(dx[None, :], dy[:, None])
    u, v = c * ddx + s * ddy, -s * ddx + c * ddy
    inside = rect(u, v, sx / 2, sy / 2)
    out = np.full(inside.shape, np.nan)
    i, j = np.flatnonzero(inside.any(axis=1)), np.flatnonzero(inside.any(axis=0))
    if len(i):
        rows, cols = slice(i[0], i[-1] + 1), slice(j[0], j[-1] + 1)
        out[rows, cols] = diffuser_grid_height(
            dx[cols], dy[rows], rms=p.rms, correlation_length=p.correlation_length,
            seed=p.seed, offset=p.offset, modes=p.modes, turn=(c, s))
    return np.where(inside, out, np.nan)


@shape(check=_check_diffuser, mesher=diffuser_mesh,
       form=ColumnForm(half_size, _diffuser_top, _diffuser_columns, _diffuser_turned_grid))
def diffuser(*, size: Size2, rms: Length, correlation_length: Length,
             seed: Annotated[int, Field(ge=0)] = 0, offset: Length0 | None = None,
             modes: Annotated[int, Field(ge=1, le=4096)] = DIFFUSER_MODES) -> Part:
    """Diffuser: a seeded random surface, offset + rms · √(2 / M) Σ cos(k_i · (x, y) + φ_i) over
    M cosines, Gaussian autocorrelation exp(−d² / ℓ²); the same seed gives the same surface
    on every machine.

    size : [sx, sy], > 0
        Footprint, µm.
    rms : float, > 0
        RMS height about the mean, µm.
    correlation_length : float, > 0
        ℓ, µm: the distance at which the autocorrelation falls to 1/e.
    seed : int, >= 0
        Seed of the random surface.
    offset : float, >= 0
        Mean height, µm; default 4 · rms. The surface must stay above z = 0.
    modes : int, >= 1 and <= 4096
        Number M of cosines; more look more random and cost more to mesh.
    """
    xs, ys = _diffuser_grid(size, correlation_length, correlation_length / 6)
    heights = diffuser_height(xs[:, None], ys[None, :], rms=rms,
                              correlation_length=correlation_length, seed=seed, offset=offset,
                              modes=modes)
    return spline_block(xs, ys, heights)




# --- free-form surface ---------------------------------------------------------------------------

#: Variables of a surface expression: x, y from the footprint's centre (µm), r = √(x² + y²) and
#: θ = atan2(y, x) (radians).
SURFACE_VARIABLES = ("x", "y", "r", "theta")
#: Grid nodes of the sampling that estimates a surface's curvature.
_SURFACE_PROBE = 401


def _surface_fn(p):
    from .expression import parse

    given = p.height if p.height is not None else p.phase
    scale = 1.0 if p.height is not None else p.wavelength / (p.refractive_index - 1)
    if callable(given):  # a Python function of x and y (µm, numpy arrays), from the API
        def height(x, y):
            x, y = np.broadcast_arrays(np.asarray(x, np.float64), np.asarray(y, np.float64))
            try:
                values = given(x, y)
            except Exception as error:  # the caller's function: any failure is its own
                raise ShapeError(f"the function {_name(given)} failed: {error}") from None
            return scale * np.broadcast_to(np.asarray(values, np.float64), x.shape)
        return height
    f = parse(given, variables=SURFACE_VARIABLES)

    def height(x, y):
        x, y = np.broadcast_arrays(np.asarray(x, np.float64), np.asarray(y, np.float64))
        return scale * np.broadcast_to(f(x=x, y=y, r=np.hypot(x, y), theta=np.arctan2(y, x)),
                                       x.shape)
    return height


def checked_surface(fn):
    """``fn`` (a surface's heights of x, y) that refuses, at every point it is asked for, a
    value that is not a finite number or is below z = 0: the points that render are checked,
    not only the probe grid of the validation (between its points a NaN would be a hole)."""
    def heights(x, y):
        h = fn(x, y)
        bad = ~np.isfinite(h) | (h < 0)
        if bad.any():
            k = np.unravel_index(int(np.argmax(bad)), np.shape(h))
            hx, hy = np.broadcast_arrays(np.asarray(x, np.float64), np.asarray(y, np.float64))
            where = f"x={hx[k]:.6g}, y={hy[k]:.6g} µm from its centre"
            if not np.isfinite(h[k]):
                raise ShapeError(f"the surface's expression is not a finite number at {where}, "
                                 f"between the points it was checked at")
            raise ShapeError(f"the surface dips to {h[k]:.4g} µm at {where}, below z = 0, "
                             f"between the points it was checked at; add a constant")
        return h
    return heights


def _name(function) -> str:
    return getattr(function, "__qualname__", None) or repr(function)


#: A surface expression (text), or in Python a function of x and y (µm arrays) to heights.
Expression = str | Callable[..., Any]


def _surface_grid(size, n: int):
    sx, sy = size
    return np.linspace(-sx / 2, sx / 2, n), np.linspace(-sy / 2, sy / 2, n)


def _check_surface(p: Params) -> str | None:
    if (p.height is None) == (p.phase is None):
        return "give exactly one of height or phase"
    if p.phase is not None and (p.wavelength is None or p.refractive_index is None):
        return "phase (in waves) needs wavelength and refractive_index"
    if p.height is not None and (p.wavelength is not None or p.refractive_index is not None):
        return "wavelength and refractive_index go with phase, not with height"
    name = "height" if p.height is not None else "phase"
    try:
        fn = _surface_fn(p)
    except ShapeError as error:
        return f"{name}: {error}"
    xs, ys = _surface_grid(p.size, _SURFACE_PROBE)
    h = fn(xs[:, None], ys[None, :])
    bad = ~np.isfinite(h)
    if bad.any():
        i, j = np.argwhere(bad)[0]
        return (f"{name}: the expression is not a finite number at x={xs[i]:.4g}, "
                f"y={ys[j]:.4g} µm")
    if h.min() < 0:
        i, j = np.unravel_index(int(np.argmin(h)), h.shape)
        return (f"{name}: the surface dips to {h[i, j]:.4g} µm at x={xs[i]:.4g}, y={ys[j]:.4g} "
                f"µm, below z = 0; add a constant")
    return None


def _surface_top(p) -> float:
    xs, ys = _surface_grid(p.size, _SURFACE_PROBE)
    return float(_surface_fn(p)(xs[:, None], ys[None, :]).max())


def surface_mesh(*, size, height: str | None = None, phase: str | None = None,
                 wavelength: float | None = None, refractive_index: float | None = None,
                 tolerance: float) -> TriMesh:
    """Closed mesh of the surface on a square grid: the step keeps κ h² / 4 within the
    tolerance, κ the largest second difference on a probe grid (times 1.5)."""
    fn = _surface_fn(_Values(height=height, phase=phase, wavelength=wavelength,
                             refractive_index=refractive_index))
    xs, ys = _surface_grid(size, _SURFACE_PROBE)
    h = fn(xs[:, None], ys[None, :])
    dx, dy = xs[1] - xs[0], ys[1] - ys[0]
    curvature = max(float(np.abs(np.diff(h, 2, axis=0)).max(initial=0.0)) / dx ** 2,
                    float(np.abs(np.diff(h, 2, axis=1)).max(initial=0.0)) / dy ** 2, 1e-12)
    step = math.sqrt(4 * tolerance / (1.5 * curvature))
    n = [max(2, math.ceil(s / step) + 1) for s in size]
    if n[0] * n[1] > 10_000_000:
        raise ShapeError(f"the surface needs {n[0] * n[1]:.3g} grid nodes within tolerance="
                         f"{tolerance:g} µm; use a coarser tolerance or a smoother surface")
    gx = np.linspace(-size[0] / 2, size[0] / 2, n[0])
    gy = np.linspace(-size[1] / 2, size[1] / 2, n[1])
    return heightfield(gx, gy, checked_surface(fn)(gx[:, None], gy[None, :]))


def _surface_columns(p, u, v):
    sx, sy = p.size
    return _inside_only(rect(u, v, sx / 2, sy / 2), u, v, checked_surface(_surface_fn(p)))


@shape(check=_check_surface, mesher=surface_mesh,
       form=ColumnForm(half_size, _surface_top, _surface_columns))
def surface(*, size: Size2, height: Expression | None = None, phase: Expression | None = None,
            wavelength: Length | None = None, refractive_index: Index | None = None) -> Part:
    """Free-form surface over a rectangle: the height (µm), or a phase in waves turned into
    height λ / (n − 1) per wave, given as an expression in x, y (µm from the footprint's centre),
    r and theta (radians counter-clockwise from +x).

    size : [sx, sy], > 0
        Footprint, µm.
    height : text
        Expression of the height, µm: numbers, + - * / **, parentheses, comparisons, sin cos
        tan exp log sqrt abs min max where(c, a, b), pi, x y r theta; >= 0 over the footprint.
        In Python also a function of x and y (numpy arrays, µm) returning heights.
    phase : text
        Expression of the phase in waves instead of height, with wavelength and
        refractive_index.
    wavelength : float, > 0
        Design wavelength λ, µm, of a phase.
    refractive_index : float, > 1
        Refractive index n of the element at the wavelength, of a phase.
    """
    fn = _surface_fn(_Values(height=height, phase=phase, wavelength=wavelength,
                             refractive_index=refractive_index))
    xs, ys = _surface_grid(size, 65)
    return spline_block(xs, ys, fn(xs[:, None], ys[None, :]))
