"""Hand-shape features for the gesture classifier (paper section III.B).

The paper feeds its network normalized landmarks, angles between joints and pairwise landmark
distances. We compute all three in the image plane (x, y only), so hands with and without MediaPipe's
relative depth z give the same features, in a canonical palm frame:

- origin at the wrist, the palm axis (wrist to the mean of the four knuckles) pointing up;
- scale from the palm length and knuckle width combined (so neither a hand seen edge-on nor one
  pointing at the camera collapses the scale);
- mirrored so that the thumb side is always on the same side (sign of the palm polygon's area):
  left and right hands, and palm or back to the camera, are mirror images in the image plane, so
  this makes the features invariant to both.

That part is invariant to translation, scale, in-plane rotation and mirroring. In-plane rotation
must not make thumbs down look like thumbs up, so a last block of :data:`N_ORIENTATION` features
keeps the orientation relative to the image's up: the palm axis angle (cos, mirrored sin) and the
upward components of the thumb, index, middle and little finger directions.

Layout of one row (``N_FEATURES`` = 296): 42 normalized coordinates, 30 joint angles (cos, sin of
15 signed bends), 8 finger-spread angles (cos, sin of 4), 210 pairwise distances, 6 orientation.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from swarmpaint.errors import InputDataError
from swarmpaint.perception.types import N_LANDMARKS, Handedness

FloatArray = npt.NDArray[np.float64]

FEATURE_VERSION = 1
"""Bumped whenever the feature layout changes; stored in model files."""

_CHAINS = np.array(
    [[0, 1, 2, 3, 4], [0, 5, 6, 7, 8], [0, 9, 10, 11, 12], [0, 13, 14, 15, 16], [0, 17, 18, 19, 20]]
)
_PROXIMAL = np.array([[1, 2], [5, 6], [9, 10], [13, 14], [17, 18]])
_POLYGON = np.array([0, 1, 5, 9, 13, 17])
_POLYGON_NEXT = np.roll(np.arange(len(_POLYGON)), -1)
_KNUCKLES = np.array([5, 9, 13, 17])
_PAIRS = np.array(np.triu_indices(N_LANDMARKS, k=1)).T
_DIRECTIONS = np.array([[2, 4], [5, 8], [9, 12], [17, 20]])

N_ORIENTATION = 6
N_FEATURES = 2 * N_LANDMARKS + 30 + 8 + len(_PAIRS) + N_ORIENTATION
ORIENTATION = slice(N_FEATURES - N_ORIENTATION, N_FEATURES)
"""Columns that depend on the in-plane rotation; all others are rotation invariant."""


def _as_batch(landmarks: npt.ArrayLike) -> FloatArray:
    arr = np.asarray(landmarks, dtype=np.float64)
    if arr.ndim == 2:
        arr = arr[None]
    if arr.ndim != 3 or arr.shape[1] != N_LANDMARKS or arr.shape[2] not in (2, 3):
        raise InputDataError(
            f"landmarks of shape {arr.shape}: expected (21, 2|3) or (m, 21, 2|3) "
            "(21 MediaPipe hand landmarks with x, y and optionally z)"
        )
    xy = arr[..., :2]
    if not np.isfinite(xy).all():
        raise InputDataError("landmarks contain NaN or infinite x/y values; drop those hands")
    return xy


def _dot(a: FloatArray, b: FloatArray) -> FloatArray:
    """Dot product along the last axis (``np.sum(a * b, -1)`` and ``np.linalg.norm`` cost several
    times more on the one-hand arrays of a live frame)."""
    return np.asarray(np.einsum("...i,...i->...", a, b))


def _norm(v: FloatArray) -> FloatArray:
    """Euclidean length along the last axis."""
    return np.asarray(np.sqrt(_dot(v, v)))


def _unit(v: FloatArray) -> FloatArray:
    return np.asarray(v / np.maximum(_norm(v), 1e-12)[..., None])


def _cross(a: FloatArray, b: FloatArray) -> FloatArray:
    """z of the 2D cross product, along the last axis."""
    return np.asarray(a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0])


_MIN_SCALE = 1e-9


def _palm(xy: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Wrist-relative points (m, 21, 2), palm axis (m, 2) and palm scale (m,) of image points."""
    rel = xy - xy[:, :1]
    axis = rel[:, _KNUCKLES].mean(axis=1)
    length = _norm(axis)
    width = _norm(rel[:, 5] - rel[:, 17])
    return rel, axis, np.sqrt(0.5 * (length**2 + (2.0 * width) ** 2))


def degenerate(landmarks: npt.ArrayLike) -> npt.NDArray[np.bool_]:
    """``(m,)`` True for the hands (m, 21, 2|3) with no palm to take features in: palm
    landmarks that coincide, which no camera gives (a damaged or hand-made file)."""
    return np.asarray(_palm(_as_batch(landmarks))[2] < _MIN_SCALE)


def canonical_frame(xy: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Palm frame of (m, 21, 2) image points: canonical points, palm axis (m, 2), mirror (m,).

    Canonical points are wrist-relative, scale-normalized, palm axis up (+y) and thumb side at
    +x. ``mirror`` is -1 where the x axis was flipped, else +1.
    """
    rel, axis, scale = _palm(xy)
    if np.any(scale < _MIN_SCALE):
        raise InputDataError("degenerate hand: all palm landmarks coincide; drop that hand")
    up = _unit(axis)
    # x along the side axis (-up_y, up_x), y along the palm axis
    x = rel[..., 1] * up[:, None, 0] - rel[..., 0] * up[:, None, 1]
    y = rel[..., 0] * up[:, None, 0] + rel[..., 1] * up[:, None, 1]
    poly = np.stack([x[:, _POLYGON], y[:, _POLYGON]], -1)
    area = _cross(poly, poly[:, _POLYGON_NEXT]).sum(axis=1)
    mirror = np.where(area < 0, -1.0, 1.0)
    local = np.stack([x * mirror[:, None], y], -1)
    return local / scale[:, None, None], up, mirror


def _angles(local: FloatArray) -> FloatArray:
    """cos, sin of the signed bends along each finger and of the spread between fingers."""
    bones = _unit(np.diff(local[:, _CHAINS], axis=2))  # (m, 5, 4, 2)
    a, b = bones[:, :, :-1], bones[:, :, 1:]
    prox = _unit(local[:, _PROXIMAL[:, 1]] - local[:, _PROXIMAL[:, 0]])
    p, q = prox[:, :-1], prox[:, 1:]
    m = local.shape[0]
    bend = np.stack([_dot(a, b), _cross(a, b)], -1).reshape(m, -1)
    spread = np.stack([_dot(p, q), _cross(p, q)], -1).reshape(m, -1)
    return np.concatenate([bend, spread], 1)


def _orientation(xy: FloatArray, up: FloatArray, mirror: FloatArray) -> FloatArray:
    """Palm-axis angle to image up (cos, mirrored sin) and upward components of four fingers."""
    dirs = _unit(xy[:, _DIRECTIONS[:, 1]] - xy[:, _DIRECTIONS[:, 0]])
    return np.concatenate([-up[:, 1:], up[:, :1] * mirror[:, None], -dirs[..., 1]], 1)


def features(landmarks: npt.ArrayLike, handedness: Handedness | None = None) -> FloatArray:
    """Feature rows (m, :data:`N_FEATURES`) of hands given as (21, k) or (m, 21, k), k = 2 or 3.

    Coordinates must be isotropic (pixels, or normalized coordinates of a square image) for exact
    results; the classifier is trained to tolerate normalized coordinates of non-square images.
    ``handedness`` is not needed: the mirror normalization covers left, right, palm and back.
    """
    del handedness
    xy = _as_batch(landmarks)
    local, up, mirror = canonical_frame(xy)
    m = xy.shape[0]
    dist = _norm(local[:, _PAIRS[:, 0]] - local[:, _PAIRS[:, 1]])
    parts = [local.reshape(m, -1), _angles(local), dist, _orientation(xy, up, mirror)]
    return np.concatenate(parts, axis=1)
