"""Smoothers for a drawn path: the paper's alpha-beta filter and better ones (paper III.C).

Every smoother takes samples ``values`` of shape ``(n, k)`` (pixels, optionally with the palm size
as a third column) at strictly increasing times ``t_s`` ``(n,)`` and returns ``(n, k)``.

* :func:`alpha_beta` is the paper's filter, a causal constant-velocity tracker (Kalata 1984)::

      x_pred = x + dt v            r = z - x_pred
      x      = x_pred + alpha r    v = v + (beta / dt) r

  with ``alpha = 0.7`` (the paper's "filtration coefficient") and ``beta`` derived from it by the
  Benedict-Bordner relation ``beta = alpha^2 / (2 - alpha)`` (0.377 for 0.7), the optimal pair for
  a constant-velocity target (Benedict & Bordner 1962). The state starts at the first sample with
  zero velocity; ``dt`` is each actual sample interval, so dropped frames are handled.
* :func:`one_euro` is the One Euro filter (Casiez, Roussel & Vogel, CHI 2012): a first-order
  low-pass whose cut-off rises with speed. Causal, so usable live.
* :func:`savgol` is a Savitzky-Golay filter on a uniform time grid (cubic, window from the
  cut-off by Schafer's rule ``f_c = (p + 1) / (3.2 N - 4.6) f_s``), sampled back at ``t_s``.
* :func:`spline` is a cubic smoothing spline per coordinate with ``lam = f_s / (2 pi f_c)^4``
  (solved for all columns at once by Reinsch's banded algorithm, :func:`smoothing_spline_values`:
  the minimiser ``scipy`` ``make_smoothing_spline`` finds, without its per-sample Python loop),
  which puts the -6 dB point of its equivalent low-pass at ``f_c`` (the penalised objective ``sum (y - g)^2 + lam int g''^2`` has the frequency response
  ``1 / (1 + lam w^4 / f_s)``). Zero phase: no lag, so it does not cut corners like a causal filter.
* :func:`corner` finds sharp turns (heading change over a short arc above a threshold), fits the
  smoothing spline to each stretch between them separately, and puts each corner where the
  tangent lines of its two neighbouring stretches meet, so squares and triangles keep their corners.
* :func:`arc` (the default) is Gaussian smoothing along the path's arc length instead of time, so
  it does the same to a shape however fast it is drawn. The arc length is measured on a copy
  smoothed lightly in time (6 Hz smoothing spline), so frame jitter does not lengthen the path; the samples are re-read on a 1 px grid of that arc length, extended past each
  end by point reflection about the end (``2 a - u``, which continues a straight approach as a
  straight line), convolved with a Gaussian of ``sigma_px`` of arc length, and read back at the
  samples' arc lengths. Properties: zero phase (no lag); both ends stay where the lightly smoothed
  path ends (the reflected extension makes the end its own average); the kernel is non-negative, so
  away from the ends every output point is a weighted mean of drawn points and cannot overshoot the
  drawn extent (a spline's kernel has negative lobes and rings past fast corners). The cost is
  rounding: a sharp 90-degree corner moves inwards by about ``0.56 sigma``, a circle of radius ``R``
  shrinks by about ``sigma^2 / (2 R)``.
"""

from __future__ import annotations

import itertools

import numpy as np
import numpy.typing as npt
from scipy.linalg import solveh_banded
from scipy.ndimage import gaussian_filter1d
from scipy.signal import savgol_filter

from swarmpaint.errors import InputDataError

Array = npt.NDArray[np.float64]

MAX_GRID_SAMPLES = 1_000_000
"""Most points of :func:`savgol`'s uniform grid: over 9 hours of drawing at 30 samples a second.
A path with a long gap between fast samples would need more (a 10^5 s gap took 2.4 GB)."""


def benedict_bordner_beta(alpha: float) -> float:
    """The ``beta`` that goes with ``alpha`` for a constant-velocity target: ``alpha^2/(2-alpha)``."""
    return alpha * alpha / (2.0 - alpha)


def alpha_beta(values: Array, t_s: Array, alpha: float, beta: float | None = None) -> Array:
    """The paper's alpha-beta filter; ``beta`` defaults to :func:`benedict_bordner_beta`."""
    b = benedict_bordner_beta(alpha) if beta is None else beta
    dt = np.diff(t_s)
    out = np.empty_like(values)
    x = values[0].astype(np.float64)
    v = np.zeros_like(x)
    out[0] = x
    for i in range(1, len(values)):
        x_pred = x + dt[i - 1] * v
        r = values[i] - x_pred
        x = x_pred + alpha * r
        v = v + (b / dt[i - 1]) * r
        out[i] = x
    return out


def _smoothing_factor(dt_s: float, cutoff_hz: float) -> float:
    tau = 1.0 / (2.0 * np.pi * cutoff_hz)
    return 1.0 / (1.0 + tau / dt_s)


def one_euro(
    values: Array, t_s: Array, min_cutoff_hz: float, beta: float, d_cutoff_hz: float = 1.0
) -> Array:
    """One Euro filter; the speed that raises the cut-off is the norm over the first two columns."""
    out = np.empty_like(values)
    x = values[0].astype(np.float64)
    dx = np.zeros_like(x)
    out[0] = x
    for i in range(1, len(values)):
        dt = float(t_s[i] - t_s[i - 1])
        a_d = _smoothing_factor(dt, d_cutoff_hz)
        dx = dx + a_d * ((values[i] - x) / dt - dx)
        cutoff = min_cutoff_hz + beta * float(np.hypot(dx[0], dx[1]))
        x = x + _smoothing_factor(dt, cutoff) * (values[i] - x)
        out[i] = x
    return out


def sample_rate_hz(t_s: Array) -> float:
    """The typical sample rate: one over the median sample interval."""
    return 1.0 / float(np.median(np.diff(t_s)))


def savgol(values: Array, t_s: Array, cutoff_hz: float, polyorder: int = 3) -> Array:
    """Savitzky-Golay smoothing on a uniform grid at the median rate, sampled back at ``t_s``."""
    fs = sample_rate_hz(t_s)
    points = (t_s[-1] - t_s[0]) * fs
    if points > MAX_GRID_SAMPLES:
        gap = int(np.argmax(np.diff(t_s)))
        raise InputDataError(
            f"the drawn path spans {t_s[-1] - t_s[0]:.3g} s at {fs:.3g} samples a second (its "
            f"longest gap: {t_s[gap + 1] - t_s[gap]:.3g} s after t = {t_s[gap]:.3g} s), "
            f"{points:.3g} grid points for savgol, more than {MAX_GRID_SAMPLES:.0e}: split the "
            "path at the gap or use another method"
        )
    grid = np.arange(t_s[0], t_s[-1] + 0.5 / fs, 1.0 / fs)
    window = round(((polyorder + 1) * fs / cutoff_hz + 4.6) / 3.2) | 1
    window = min(window, grid.size if grid.size % 2 else grid.size - 1)
    uniform = np.column_stack([np.interp(grid, t_s, col) for col in values.T])
    if window <= polyorder:
        return values.astype(np.float64)
    smoothed = savgol_filter(uniform, window, polyorder, axis=0, mode="interp")
    return np.column_stack([np.interp(t_s, grid, col) for col in smoothed.T])


def smoothing_spline_values(values: Array, t_s: Array, lam: float) -> Array:
    """Values ``(n, k)`` at ``t_s`` of the cubic smoothing spline of each column of ``values``.

    The spline ``g`` minimises ``sum (y_i - g(t_i))^2 + lam int g''^2``: a natural cubic spline
    with knots at ``t_s`` (at least 3 strictly increasing times). Reinsch's algorithm (Reinsch
    1967; Green & Silverman 1994, section 2.3) gives its values ``g = y - lam Q gamma`` from one
    banded solve ``(R + lam Q^T Q) gamma = Q^T y``, where ``Q`` ``(n, n-2)`` takes second divided
    differences and ``R`` ``(n-2, n-2)`` is the tridiagonal Gram matrix of the second
    derivatives. ``R + lam Q^T Q`` is symmetric positive definite with two bands either side, so
    every column is solved together in O(n), with no per-sample Python work.
    """
    y = np.asarray(values, dtype=np.float64)
    h = np.diff(t_s)
    a, c = 1.0 / h[:-1], 1.0 / h[1:]  # Q's column j: a_j, b_j, c_j at rows j, j+1, j+2
    b = -(a + c)
    bands = np.zeros((3, len(t_s) - 2))  # upper form for solveh_banded: superdiagonals first
    bands[2] = (h[:-1] + h[1:]) / 3.0 + lam * (a * a + b * b + c * c)
    bands[1, 1:] = h[1:-1] / 6.0 + lam * (b[:-1] * a[1:] + c[:-1] * b[1:])
    bands[0, 2:] = lam * c[:-2] * a[2:]
    q_t_y = a[:, None] * y[:-2] + b[:, None] * y[1:-1] + c[:, None] * y[2:]
    gamma = solveh_banded(bands, q_t_y)
    q_gamma = np.zeros_like(y)
    q_gamma[:-2] += a[:, None] * gamma
    q_gamma[1:-1] += b[:, None] * gamma
    q_gamma[2:] += c[:, None] * gamma
    out: Array = y - lam * q_gamma
    return out


def spline(values: Array, t_s: Array, cutoff_hz: float) -> Array:
    """Cubic smoothing spline per column with the penalty set by the cut-off frequency."""
    if len(t_s) < 5:
        return values.astype(np.float64)
    lam = sample_rate_hz(t_s) / (2.0 * np.pi * cutoff_hz) ** 4
    return smoothing_spline_values(values, np.asarray(t_s, dtype=np.float64), lam)


def arc_length(points: Array) -> Array:
    """Cumulative distance along a polyline ``(n, k)``: ``(n,)`` starting at 0."""
    return np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(points, axis=0), axis=1))])


def corner_reach_px(points: Array) -> float:
    """Arc length either side of a point over which its turn is measured: 10 % of the path's extent."""
    extent = np.ptp(points[:, :2], axis=0)
    return max(2.0, 0.1 * float(np.hypot(extent[0], extent[1])))


def turn_angles_rad(points: Array, reach: float) -> Array:
    """Heading change ``(n,)`` at each point between the chords to the points ``reach`` back and ahead.

    Distances are arc lengths along ``points`` ``(n, 2)``; points closer than ``reach`` to an end
    get 0.
    """
    s = arc_length(points)
    keep = np.concatenate([[True], np.diff(s) > 0])
    here = points

    def at(arc: Array) -> Array:
        return np.column_stack([np.interp(arc, s[keep], points[keep, k]) for k in range(2)])

    back, ahead = here - at(s - reach), at(s + reach) - here
    cross = back[:, 0] * ahead[:, 1] - back[:, 1] * ahead[:, 0]
    dot = np.einsum("ij,ij->i", back, ahead)
    inside = (s >= reach) & (s <= s[-1] - reach)
    return np.where(inside, np.abs(np.arctan2(cross, dot)), 0.0)


DETECT_CUTOFF_HZ = 3.0
"""Cut-off of the light smoothing before corner detection: below the 8-12 Hz tremor band."""


def find_corners(
    points: Array, t_s: Array, min_turn_rad: float, cutoff_hz: float = DETECT_CUTOFF_HZ
) -> Array:
    """Sample indices ``(c,)`` of sharp turns: the largest turn angle of each run above the threshold.

    The turn is measured (:func:`turn_angles_rad`) on a spline-smoothed copy, so tremor and jitter
    do not make corners; maxima closer than twice the reach along the path are merged.
    """
    smoothed = spline(points[:, :2], t_s, cutoff_hz)
    reach = corner_reach_px(points)
    turn = turn_angles_rad(smoothed, reach)
    s = arc_length(smoothed)
    order = np.argsort(-turn)
    blocked = np.zeros(len(s), dtype=bool)  # within twice the reach of a corner already taken
    corners: list[int] = []
    for i in order[turn[order] > min_turn_rad].tolist():
        if not blocked[i]:
            corners.append(i)
            lo = np.searchsorted(s, s[i] - 2.0 * reach, side="left")
            hi = np.searchsorted(s, s[i] + 2.0 * reach, side="right")
            blocked[lo:hi] = True
    return np.sort(np.asarray(corners, dtype=np.intp))


def _end_line(piece: Array, reach: float, at_end: bool) -> tuple[Array, Array]:
    """A point and direction of the line fitted to the stretch of ``piece`` within ``reach`` of one end."""
    xy = piece[::-1, :2] if at_end else piece[:, :2]
    near = xy[arc_length(xy) <= reach]
    if len(near) < 2:
        near = xy[:2]
    centre = near.mean(axis=0)
    _, _, vt = np.linalg.svd(near - centre, full_matrices=False)  # not the (m, m) U
    return centre, vt[0]


def _corner_point(before: Array, after: Array, reach: float) -> Array:
    """Where the lines fitted to the end of ``before`` and the start of ``after`` meet."""
    fallback: Array = 0.5 * (before[-1] + after[0])
    if len(before) < 3 or len(after) < 3:
        return fallback
    p0, d0 = _end_line(before, 2.0 * reach, at_end=True)
    p1, d1 = _end_line(after, 2.0 * reach, at_end=False)
    det = d0[0] * d1[1] - d0[1] * d1[0]
    if abs(det) < np.sin(np.deg2rad(10.0)):
        return fallback
    diff = p1 - p0
    meet: Array = p0 + ((diff[0] * d1[1] - diff[1] * d1[0]) / det) * d0
    if np.linalg.norm(meet - fallback[:2]) > 2.0 * reach:
        return fallback
    out: Array = fallback.copy()
    out[:2] = meet
    return out


def corner(values: Array, t_s: Array, cutoff_hz: float, min_turn_rad: float) -> Array:
    """Corner-preserving smoothing: smoothing spline per stretch between detected sharp turns."""
    corners = find_corners(values, t_s, min_turn_rad)
    if corners.size == 0:
        return spline(values, t_s, cutoff_hz)
    bounds = np.concatenate([[0], corners, [len(values) - 1]])
    out = np.empty_like(values, dtype=np.float64)
    pieces = []
    for a, b in itertools.pairwise(bounds):
        piece = spline(values[a : b + 1], t_s[a : b + 1], cutoff_hz)
        out[a : b + 1] = piece
        pieces.append(piece)
    reach = corner_reach_px(values)
    for j, c in enumerate(corners):
        out[c] = _corner_point(pieces[j], pieces[j + 1], reach)
    return out


ARC_GRID_PX = 1.0
"""Arc-length step of the grid on which :func:`arc` convolves [px]."""

ARC_PARAM_CUTOFF_HZ = 6.0
"""Cut-off of the light smoothing whose arc length :func:`arc` smooths along: it removes the frame
jitter that would lengthen the path, but is high enough not to round a square drawn in 2 s (a
lower cut-off would make fast corners sharper than slow ones)."""


def arc(
    values: Array, t_s: Array, sigma_px: float, param_cutoff_hz: float = ARC_PARAM_CUTOFF_HZ
) -> Array:
    """Gaussian smoothing along arc length (module docstring); arc measured on the first 2 columns."""
    x = values.astype(np.float64)
    light = spline(x, t_s, param_cutoff_hz)
    s = arc_length(light[:, :2])
    if s[-1] < ARC_GRID_PX or sigma_px <= 0.0:  # shorter than one grid step: nothing to smooth
        return light
    keep = np.concatenate([[True], np.diff(s) > 0])
    n = int(np.ceil(s[-1] / ARC_GRID_PX)) + 1
    grid = np.linspace(0.0, s[-1], n)
    u = np.column_stack([np.interp(grid, s[keep], col) for col in x[keep].T])
    u[0], u[-1] = light[0], light[-1]
    sigma = sigma_px / (grid[1] - grid[0])
    pad = min(n - 1, int(np.ceil(4.0 * sigma)))
    ext = np.concatenate([2.0 * u[0] - u[pad:0:-1], u, 2.0 * u[-1] - u[-2 : -pad - 2 : -1]])
    smoothed = gaussian_filter1d(ext, sigma, axis=0, mode="nearest")[pad : pad + n]
    return np.column_stack([np.interp(s, grid, col) for col in smoothed.T])
