"""A model of a person tracing a shape in the air in front of a webcam (paper IV.A, Table I).

The operator traces a 1 m pattern of the flight zone (square 1 m x 1 m, circle 1 m across,
triangle 1 m base and 1 m high, all in the vertical x-z plane centred 1 m above the floor) with
the index fingertip, or a free curve (:func:`free_curve`: a smooth random curve in the same 1 m
box, for the shape assist, which must leave such a curve alone); the camera samples the fingertip landmark at 30 fps on a 640 x 480 screen
(Eq. 1 maps it to the 2 m zone: 1 px = 3.1 mm in x, 4.2 mm in z). With the hand about 0.6 m from a
60-degree webcam, 1 px is about 1 mm of fingertip motion. What the model adds to the true shape,
with its default and source (:class:`HandModel`):

* uneven speed: the traversal takes Table I's hand time (square 15.5 s, circle 13.5 s, triangle
  12.0 s; a free curve at the mean speed of those three); speed swings +-30 % at 0.2-0.5 Hz and drops to 30 % at corners (people slow down where
  the path bends: the two-thirds power law, Lacquaniti, Terzuolo & Viviani 1983);
* slow drift: the hand wanders from the line it means to follow without tangible feedback (the
  paper's own explanation of the hand-vs-mouse gap) as an Ornstein-Uhlenbeck process per axis,
  time constant 1.5 s, 14 px standard deviation; chosen so the paper's pipeline on this model gives
  Table I's hand errors (mean 4-6 cm, max 13-19 cm);
* physiological tremor: 8-12 Hz band-limited noise, 1.5 px RMS per axis (postural tremor of the
  outstretched arm and finger is 8-12 Hz with about 0.5-2 mm amplitude: Elble & Koller, Tremor, 1990;
  McAuley & Marsden, Brain 2000);
* landmark jitter: white noise, 1.5 px per axis (MediaPipe's fingertip landmark wobbles by about
  1-2 px from frame to frame on a still hand at 640 x 480), and glitches: 1 % of frames misplaced by
  12 px (a brief mis-fit of the landmark model);
* dropped frames: each frame lost with probability 3 %, and tracking lost for 3-10 frames 0.1
  times a second (motion blur, the hand leaving the detector's confidence), plus +-2 ms timestamp
  jitter.

Everything is drawn from one ``numpy`` generator, so a seed reproduces a trial exactly.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum

import numpy as np
import numpy.typing as npt
from scipy.interpolate import CubicSpline
from scipy.signal import butter, lfilter, sosfiltfilt

from swarmpaint.config import Config
from swarmpaint.study.scoring import pattern_polyline
from swarmpaint.trajectory.processing import arc_length, world_to_screen
from swarmpaint.trajectory.shapes import distances_to_polyline as distances_to_polyline

Array = npt.NDArray[np.float64]


class TraceShape(StrEnum):
    """The three patterns of the tracing task (Table I) and a free curve."""

    SQUARE = "square"
    CIRCLE = "circle"
    TRIANGLE = "triangle"
    FREE = "free"


TABLE_I_SHAPES = (TraceShape.SQUARE, TraceShape.CIRCLE, TraceShape.TRIANGLE)
"""The patterns the paper measured; :attr:`HandModel.draw_time_s` holds their times."""
FREE_CURVE_POINTS = 6
"""Random points the free curve passes through, left to right."""


@dataclass(frozen=True)
class HandModel:
    """Parameters of the simulated hand (module docstring gives the sources); pixels of 640 x 480."""

    fps_hz: float = 30.0
    size_m: float = 1.0
    center_m: tuple[float, float, float] = (0.0, 0.0, 1.0)
    speed_swing: float = 0.3
    speed_swing_hz: tuple[float, float] = (0.2, 0.5)
    corner_slowdown: float = 0.7
    corner_reach_m: float = 0.08
    drift_px: float = 14.0
    drift_tau_s: float = 1.5
    tremor_px: float = 1.5
    tremor_band_hz: tuple[float, float] = (8.0, 12.0)
    jitter_px: float = 1.5
    glitch_rate: float = 0.01
    glitch_px: float = 12.0
    drop_rate: float = 0.03
    loss_rate_hz: float = 0.1
    loss_frames: tuple[int, int] = (3, 10)
    timestamp_jitter_s: float = 0.002
    draw_time_s: tuple[float, float, float] = (15.50, 13.47, 12.04)
    """Time to trace the square, circle and triangle [s]; Table I, hand. A free curve is drawn at
    the mean speed of those three (:func:`draw_time_s`)."""


MOUSE_MODEL = HandModel(
    drift_px=9.0,
    drift_tau_s=0.8,
    corner_slowdown=0.5,
    tremor_px=0.0,
    jitter_px=0.3,
    glitch_rate=0.0,
    drop_rate=0.0,
    loss_rate_hz=0.0,
    timestamp_jitter_s=0.0,
    draw_time_s=(5.52, 4.89, 4.50),
)
"""The paper's baseline, a mouse: Table I's mouse times, no tremor, jitter or lost frames, less drift
(calibrated to Table I's mouse errors, mean 2-4 cm); sub-pixel jitter stands for the pointer's
quantisation."""


FAST_HAND_MODEL = HandModel(draw_time_s=(4.43, 3.85, 3.44))
"""A hand drawing 3.5 times faster than Table I's participants (a square in 4.4 s, the speed of the
drawing tests and of a hurried operator): the same tremor, jitter, drift and lost frames. At this
speed a smoother that works in time at a fixed cut-off sees the corners as high frequencies."""

INPUT_MODELS: dict[str, HandModel] = {
    "hand": HandModel(),
    "fast": FAST_HAND_MODEL,
    "mouse": MOUSE_MODEL,
}
"""The drawing inputs of ``swarmpaint bench tracing --input``."""


@dataclass(frozen=True)
class Trace:
    """One simulated attempt: what the camera saw and the shape that was meant."""

    shape: TraceShape
    t_s: Array
    """Frame times (n,) [s], strictly increasing, dropped frames missing."""
    points_px: Array
    """Fingertip on the screen (n, 2) [px]."""
    true_polyline_m: Array
    """The true shape (m, 3) [m; world frame]; a closed one has its first vertex repeated at the
    end, the free curve is open."""


def shape_polyline(shape: TraceShape, size_m: float, center_m: Array) -> Array:
    """A pattern of Table I as a closed polyline ``(m, 3)`` in the x-z plane, clockwise from the
    top: the study's ground truth (the free curve is random: :func:`free_curve`)."""
    if shape is TraceShape.FREE:
        raise ValueError("the free curve is random: draw it with free_curve(rng, ...)")
    return pattern_polyline(shape.value, size_m, center_m)


def _in_xz_plane(xz: Array, center_m: Array) -> Array:
    out = np.zeros((len(xz), 3))
    out[:, 0], out[:, 2] = xz[:, 0], xz[:, 1]
    return out + center_m


def free_curve(rng: np.random.Generator, size_m: float, center_m: Array) -> Array:
    """A random smooth open curve ``(m, 3)`` in the x-z plane, inside the ``size_m`` square.

    A natural cubic spline, in chord-length parameter, through :data:`FREE_CURVE_POINTS` points:
    their x evenly spaced from the left edge to the right with a random jitter of a quarter step,
    their z uniform over the height, then stretched to fill the box. So it wanders up and down
    across the box (a wave, bends of random sharpness, no corner), as a person draws a path of
    their own.
    """
    h = size_m / 2.0
    k = FREE_CURVE_POINTS
    x = np.linspace(-h, h, k) + rng.uniform(-0.25, 0.25, k) * (size_m / (k - 1))
    knots = np.column_stack([np.clip(x, -h, h), rng.uniform(-h, h, k)])
    u = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(knots, axis=0), axis=1))])
    xz = CubicSpline(u, knots, bc_type="natural")(np.linspace(0.0, u[-1], 2001))
    lo, hi = xz.min(axis=0), xz.max(axis=0)
    return _in_xz_plane(-h + size_m * (xz - lo) / (hi - lo), center_m)


def true_shape(shape: TraceShape, model: HandModel, rng: np.random.Generator) -> Array:
    """The shape the person means to trace ``(m, 3)`` (a fresh free curve from ``rng``)."""
    center = np.asarray(model.center_m, dtype=np.float64)
    if shape is TraceShape.FREE:
        return free_curve(rng, model.size_m, center)
    return shape_polyline(shape, model.size_m, center)


def draw_time_s(shape: TraceShape, polyline_m: Array, model: HandModel) -> float:
    """How long tracing ``polyline_m`` takes [s]: Table I's time for its three patterns, and a
    free curve's length at the mean speed of those three."""
    if shape is not TraceShape.FREE:
        return model.draw_time_s[TABLE_I_SHAPES.index(shape)]
    center = np.asarray(model.center_m, dtype=np.float64)
    speeds = [
        arc_length(shape_polyline(s, model.size_m, center))[-1] / t_s
        for s, t_s in zip(TABLE_I_SHAPES, model.draw_time_s, strict=True)
    ]
    return float(arc_length(polyline_m)[-1] / np.mean(speeds))


def _corner_arcs(shape: TraceShape, poly: Array) -> Array:
    smooth = shape in (TraceShape.CIRCLE, TraceShape.FREE)
    return np.zeros(0) if smooth else arc_length(poly)


def _progress(
    shape: TraceShape, poly: Array, t_s: Array, model: HandModel, rng: np.random.Generator
) -> Array:
    """Arc length reached at each time ``t_s``: uneven speed, slower at corners."""
    s_total = arc_length(poly)[-1]
    s = np.linspace(0.0, s_total, 4001)
    corners = _corner_arcs(shape, poly)
    slow = np.ones_like(s)
    if corners.size:
        d = np.min(np.abs(s[:, None] - corners[None, :]), axis=1)
        slow = 1.0 - model.corner_slowdown * np.exp(-((d / model.corner_reach_m) ** 2))
    dt_ds = 1.0 / slow
    t_of_s = np.concatenate([[0.0], np.cumsum(0.5 * (dt_ds[1:] + dt_ds[:-1]) * np.diff(s))])
    w = 2.0 * np.pi * rng.uniform(*model.speed_swing_hz)
    phase = rng.uniform(0.0, 2.0 * np.pi)
    tau = t_s + model.speed_swing / w * (np.cos(phase) - np.cos(w * t_s + phase))
    return np.asarray(np.interp(tau / tau[-1], t_of_s / t_of_s[-1], s), dtype=np.float64)


def _ou(n: int, dt_s: float, tau_s: float, std: float, rng: np.random.Generator) -> Array:
    a = np.exp(-dt_s / tau_s)
    noise = rng.normal(0.0, std * np.sqrt(1.0 - a * a), (n, 2))
    noise[0] = rng.normal(0.0, std, 2)
    return np.asarray(lfilter([1.0], [1.0, -a], noise, axis=0), dtype=np.float64)


def _tremor(n: int, model: HandModel, rng: np.random.Generator) -> Array:
    sos = butter(4, model.tremor_band_hz, btype="bandpass", fs=model.fps_hz, output="sos")
    raw = sosfiltfilt(sos, rng.normal(0.0, 1.0, (n + 200, 2)), axis=0)[100:-100]
    return np.asarray(model.tremor_px * raw / raw.std(axis=0), dtype=np.float64)


def _kept_frames(n: int, model: HandModel, rng: np.random.Generator) -> npt.NDArray[np.bool_]:
    keep = rng.random(n) >= model.drop_rate
    n_losses = rng.poisson(model.loss_rate_hz * n / model.fps_hz)
    starts = rng.integers(0, n, n_losses)
    lengths = rng.integers(model.loss_frames[0], model.loss_frames[1] + 1, n_losses)
    for a, k in zip(starts, lengths, strict=True):
        keep[a : a + k] = False
    keep[0] = keep[-1] = True
    return keep


def simulate_trace(
    shape: TraceShape, cfg: Config, rng: np.random.Generator, model: HandModel | None = None
) -> Trace:
    """One simulated attempt at tracing ``shape`` (module docstring)."""
    m = model or HandModel()
    poly = true_shape(shape, m, rng)
    n = round(draw_time_s(shape, poly, m) * m.fps_hz) + 1
    t = np.arange(n) / m.fps_hz
    s = _progress(shape, poly, t, m, rng)
    s_poly = arc_length(poly)
    intended = np.column_stack([np.interp(s, s_poly, poly[:, k]) for k in range(3)])
    px, _ = world_to_screen(intended, cfg.screen, cfg.zone)
    px = px + _ou(n, 1.0 / m.fps_hz, m.drift_tau_s, m.drift_px, rng) + _tremor(n, m, rng)
    px = px + rng.normal(0.0, m.jitter_px, (n, 2))
    glitch = rng.random(n) < m.glitch_rate
    px[glitch] += rng.normal(0.0, m.glitch_px, (int(glitch.sum()), 2))
    t = t + rng.uniform(-m.timestamp_jitter_s, m.timestamp_jitter_s, n)
    keep = _kept_frames(n, m, rng)
    screen = np.array([cfg.screen.width_px, cfg.screen.height_px], dtype=np.float64)
    return Trace(shape, t[keep], np.clip(px[keep], 0.0, screen), poly)
