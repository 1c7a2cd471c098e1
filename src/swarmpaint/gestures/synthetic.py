"""Synthetic hands: a kinematic hand model that renders labelled MediaPipe-style landmarks.

The paper (section III.B) trains its gesture network on 8000 recorded hands of five people. We
synthesize people instead, so the classifier sees far more anatomy, poses and viewpoints than a
small recording session, and add any recordings a user makes (``swarmpaint gestures train``).

What the model covers:

- **Anatomy per person** (:class:`HandPeople`): palm length 8-11.5 cm, knuckle (MCP) positions and
  palm width, palm arch, thumb base (CMC) position, phalanx lengths of all five fingers (each
  +-12 % around MediaPipe-like proportions), natural finger splay, the obliquity of the finger
  flexion axes (flexed fingers converge towards the thumb base, the little finger most), and
  personal joint-angle habits.
- **Articulation**: per finger MCP flexion and abduction, PIP and DIP flexion (correlated, as real
  fingers curl together); the thumb's metacarpal direction (abduction, opposition) with its tip
  placed by two-link inverse kinematics, so that okay/pinch tips touch and a folded thumb lies over
  the folded fingers or across the palm; half of the stretched-out thumbs bend backwards at the
  interphalangeal joint ("hitchhiker's thumb").
- **Gestures** of the docs' gesture table as finger states (:data:`RECIPES`): both ways of "three",
  spread and together "two" and "five", and many ``none`` poses (fist with the thumb across or at
  the side, thumbs down, thumb sideways, pinch, "call", horns with the thumb out, relaxed,
  half-open and claw hands, single middle/little/ring fingers, hooked index); tight and loose
  fists (index or index and middle curled loosely) for thumbs up and thumbs down.
- **Viewing**: left or right hand, palm or back to the camera, tilt out of the image plane up to
  60 degrees for command poses, 70 for ``none`` poses and 85 for thumb poses
  (:data:`_MAX_TILT_DEG`; 10 % of the views, 35 % for thumb poses, uniform over that
  cone of directions, so steep side views with the palm plane near the optical axis are common),
  any in-plane roll except for thumb poses (thumbs up: thumb within 65 degrees of image up; thumbs down / sideways: beyond 100 degrees), a pinhole camera with a
  50-80 degree field of view at 0.3-1.2 m, landscape, portrait and square images, and Gaussian
  landmark noise of 0.4-2.5 % of the palm size.

Not modelled: tracker failures (swapped or collapsed fingers), motion blur, occlusion by objects,
MediaPipe's own systematic biases. Coordinates follow MediaPipe: x, y normalized by the image
width and height (y down), z relative depth to the wrist in units of the image width.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from enum import StrEnum

import numpy as np
import numpy.typing as npt

from swarmpaint.errors import InputDataError
from swarmpaint.gestures.types import Gesture
from swarmpaint.perception.types import Handedness

FloatArray = npt.NDArray[np.float64]

IMAGE_SIZES_PX: tuple[tuple[int, int], ...] = (
    (640, 480),
    (1280, 720),
    (1920, 1080),
    (480, 640),
    (720, 1280),
    (960, 960),
)
"""(width, height) of the simulated cameras."""

_MCP_XY = np.array([[0.20, 0.94], [0.0, 1.0], [-0.17, 0.95], [-0.31, 0.85]])
_PHALANX = np.array(
    [[0.50, 0.32, 0.26], [0.56, 0.38, 0.28], [0.52, 0.34, 0.26], [0.40, 0.26, 0.22]]
)
_THUMB_CMC = np.array([0.24, 0.14, 0.03])
_THUMB_BONES = np.array([0.36, 0.32, 0.26])
_SPLAY_RAD = np.radians([9.0, 1.0, -7.0, -16.0])
_CONVERGE_RAD = np.radians([4.0, 9.0, 15.0, 21.0])
_PALM_IDS = np.array([0, 5, 9, 13, 17])
_SIDE_VIEW_SHARE = (0.1, 0.35)
"""Share of views drawn uniformly over the cone of directions, for free and for thumb poses."""
_MAX_TILT_DEG = {"command": 60.0, "none": 70.0, "thumb": 85.0}
"""Largest tilt out of the image plane: command poses other than thumbs up (an operator shows a
command towards the camera; beyond 60 degrees "two" with the thumb at the side and "three" with
the thumb out, or four and five, project to nearly the same 2D landmarks), ``none`` poses (a
steep view of a random hand must be rejected) and thumb poses (side-view thumbs up)."""


class FingerState(StrEnum):
    """How one long finger is held."""

    EXTENDED = "extended"
    FOLDED = "folded"
    HALF = "half"
    CURVED = "curved"
    HOOK = "hook"


class ThumbState(StrEnum):
    """How the thumb is held."""

    OUT = "out"
    WIDE = "wide"
    UP = "up"
    ACROSS = "across"
    SIDE = "side"
    TOUCH = "touch"
    HALF = "half"


class Orientation(StrEnum):
    """Which in-plane rolls a pose may take."""

    FREE = "free"
    THUMB_UP = "thumb_up"
    THUMB_DOWN = "thumb_down"


_FLEX_DEG: dict[FingerState, tuple[tuple[float, float], ...]] = {
    FingerState.EXTENDED: ((-10, 18), (0, 18), (0, 12)),
    FingerState.FOLDED: ((60, 95), (80, 110), (35, 75)),
    FingerState.HALF: ((25, 60), (30, 75), (15, 50)),
    FingerState.CURVED: ((30, 60), (45, 85), (20, 50)),
    FingerState.HOOK: ((-5, 25), (70, 105), (40, 75)),
}

_THUMB_DEG: dict[
    ThumbState, tuple[tuple[float, float], tuple[float, float], tuple[float, float]]
] = {
    ThumbState.OUT: ((35, 70), (-5, 25), (0.95, 1.0)),
    ThumbState.WIDE: ((55, 90), (-5, 20), (0.95, 1.0)),
    ThumbState.UP: ((45, 95), (-5, 30), (0.93, 1.0)),
    ThumbState.ACROSS: ((10, 30), (35, 65), (1.0, 1.0)),
    ThumbState.SIDE: ((5, 22), (5, 30), (1.0, 1.0)),
    ThumbState.TOUCH: ((20, 45), (25, 55), (1.0, 1.0)),
    ThumbState.HALF: ((25, 55), (20, 45), (0.6, 0.82)),
}
"""Thumb metacarpal abduction (from the palm axis towards the thumb side), opposition (towards
the palm side) in degrees, and reach of the tip as a fraction of the thumb's length."""

_HYPER_THUMBS = frozenset({ThumbState.OUT, ThumbState.WIDE, ThumbState.UP})
_HYPER_SHARE = 0.5
_HYPER_REACH = (0.88, 0.99)
"""A stretched-out thumb bends backwards at its interphalangeal joint in many people (the
"hitchhiker's thumb", up to about 50 degrees): that share of extended thumbs, with this reach."""


@dataclass(frozen=True)
class PoseRecipe:
    """One way of showing a gesture: finger states (index, middle, ring, little) and the thumb."""

    fingers: tuple[FingerState, FingerState, FingerState, FingerState]
    thumb: ThumbState
    spread: tuple[float, float] = (0.3, 1.6)
    orientation: Orientation = Orientation.FREE
    weight: float = 1.0
    name: str = ""


_E, _F, _H, _C, _K = (
    FingerState.EXTENDED,
    FingerState.FOLDED,
    FingerState.HALF,
    FingerState.CURVED,
    FingerState.HOOK,
)
_T = ThumbState
_UP, _DOWN = Orientation.THUMB_UP, Orientation.THUMB_DOWN
_TOGETHER, _SPREAD = (0.0, 0.4), (0.9, 2.0)

RECIPES: dict[Gesture, tuple[PoseRecipe, ...]] = {
    Gesture.ONE: (
        PoseRecipe((_E, _F, _F, _F), _T.ACROSS, name="index up, thumb over middle"),
        PoseRecipe((_E, _F, _F, _F), _T.SIDE, name="index up, thumb at the side"),
        PoseRecipe((_E, _F, _F, _F), _T.OUT, name="index up, thumb loosely out", weight=0.5),
    ),
    Gesture.TWO: (
        PoseRecipe((_E, _E, _F, _F), _T.ACROSS, _SPREAD, name="V sign"),
        PoseRecipe((_E, _E, _F, _F), _T.ACROSS, _TOGETHER, name="two fingers together"),
        PoseRecipe((_E, _E, _F, _F), _T.SIDE, name="two, thumb at the side", weight=0.5),
    ),
    Gesture.THREE: (
        PoseRecipe((_E, _E, _E, _F), _T.ACROSS, name="index, middle, ring"),
        PoseRecipe((_E, _E, _F, _F), _T.OUT, name="thumb, index, middle"),
    ),
    Gesture.FOUR: (
        PoseRecipe((_E, _E, _E, _E), _T.ACROSS, name="four, thumb across the palm"),
        PoseRecipe((_E, _E, _E, _E), _T.ACROSS, _TOGETHER, name="four together", weight=0.5),
        PoseRecipe((_E, _E, _E, _E), _T.SIDE, name="four, thumb along the palm's side"),
    ),
    Gesture.FIVE: (
        PoseRecipe((_E, _E, _E, _E), _T.OUT, _SPREAD, name="open palm, spread"),
        PoseRecipe((_E, _E, _E, _E), _T.OUT, _TOGETHER, name="open palm, together"),
    ),
    Gesture.OKAY: (PoseRecipe((_C, _E, _E, _E), _T.TOUCH, name="okay ring"),),
    Gesture.ROCK: (
        PoseRecipe((_E, _F, _F, _E), _T.ACROSS, name="horns, thumb over middle"),
        PoseRecipe((_E, _F, _F, _E), _T.SIDE, name="horns, thumb at the side", weight=0.5),
    ),
    Gesture.THUMBS_UP: (
        PoseRecipe((_F, _F, _F, _F), _T.UP, orientation=_UP, name="thumbs up"),
        PoseRecipe((_F, _F, _F, _F), _T.OUT, orientation=_UP, name="thumbs up, thumb angled"),
        PoseRecipe((_C, _F, _F, _F), _T.UP, orientation=_UP, name="thumbs up, loose index"),
        PoseRecipe(
            (_C, _C, _F, _F), _T.UP, orientation=_UP, name="thumbs up, loose fist", weight=0.5
        ),
    ),
    Gesture.NONE: (
        PoseRecipe((_F, _F, _F, _F), _T.ACROSS, name="fist", weight=2.0),
        PoseRecipe((_F, _F, _F, _F), _T.SIDE, name="fist, thumb at the side", weight=1.5),
        PoseRecipe((_F, _F, _F, _F), _T.UP, orientation=_DOWN, name="thumbs down", weight=2.0),
        PoseRecipe((_F, _F, _F, _F), _T.OUT, orientation=_DOWN, name="thumb sideways", weight=1.0),
        PoseRecipe((_C, _F, _F, _F), _T.UP, orientation=_DOWN, name="thumbs down, loose index"),
        PoseRecipe((_C, _F, _F, _F), _T.TOUCH, name="pinch", weight=1.5),
        PoseRecipe((_C, _H, _H, _H), _T.TOUCH, name="pinch, relaxed fingers"),
        PoseRecipe((_F, _F, _F, _E), _T.WIDE, name="call", weight=1.5),
        PoseRecipe((_E, _F, _F, _E), _T.WIDE, name="horns with thumb out (I love you)", weight=2.0),
        PoseRecipe((_H, _H, _H, _H), _T.HALF, name="relaxed hand", weight=2.0),
        PoseRecipe((_K, _K, _K, _K), _T.HALF, name="claw"),
        PoseRecipe((_H, _H, _H, _H), _T.ACROSS, name="half-open, thumb in"),
        PoseRecipe((_F, _E, _F, _F), _T.ACROSS, name="middle finger"),
        PoseRecipe((_F, _E, _F, _F), _T.WIDE, name="middle finger, thumb out", weight=0.5),
        PoseRecipe((_F, _F, _F, _E), _T.ACROSS, name="little finger"),
        PoseRecipe((_K, _F, _F, _F), _T.SIDE, name="hooked index"),
        PoseRecipe((_F, _E, _E, _F), _T.ACROSS, name="middle and ring", weight=0.5),
    ),
}
"""Every gesture's ways of being shown; ``weight`` is its share of the gesture's samples."""


@dataclass(frozen=True)
class HandPeople:
    """Anatomy of ``P`` synthetic people, in units of each person's palm length.

    The palm length (wrist to middle-finger knuckle) is ``palm_length_m``; every other length is a
    multiple of it.
    """

    palm_length_m: FloatArray
    """(P,) metres."""
    mcp: FloatArray
    """(P, 4, 3) knuckles of index..little in the hand frame (x thumb side, y up the palm, z palm side)."""
    phalanx: FloatArray
    """(P, 4, 3) proximal, middle, distal phalanx lengths of index..little."""
    thumb_cmc: FloatArray
    """(P, 3) thumb base (landmark 1)."""
    thumb_bones: FloatArray
    """(P, 3) thumb metacarpal, proximal and distal lengths."""
    splay_rad: FloatArray
    """(P, 4) natural abduction of index..little (positive towards the thumb)."""
    converge_rad: FloatArray
    """(P, 4) obliquity of the flexion axes of index..little: flexed fingers turn towards the
    thumb base (in a fist the little fingertip lands near the middle of the palm)."""
    flex_bias_rad: FloatArray
    """(P, 3) personal offset of MCP, PIP, DIP flexion."""

    @property
    def n(self) -> int:
        """Number of people."""
        return int(self.palm_length_m.shape[0])

    @classmethod
    def random(cls, rng: np.random.Generator, n: int) -> HandPeople:
        """``n`` people with independent anatomy."""

        def vary(base: FloatArray, rel: float) -> FloatArray:
            factor = rng.normal(1.0, rel, (n, *base.shape)).clip(1 - 2.5 * rel, 1 + 2.5 * rel)
            return np.asarray(base * factor, dtype=np.float64)

        mcp = np.zeros((n, 4, 3))
        width = rng.normal(1.0, 0.08, (n, 1)).clip(0.8, 1.2)
        mcp[..., 0] = _MCP_XY[:, 0] * width + rng.normal(0, 0.015, (n, 4))
        mcp[..., 1] = _MCP_XY[:, 1] + rng.normal(0, 0.025, (n, 4))
        arch = rng.uniform(0.0, 0.08, (n, 1))
        mcp[..., 2] = arch * np.array([0.6, 0.0, 0.3, 1.0])
        mcp[:, 1, :] = [0.0, 1.0, 0.0]
        cmc = _THUMB_CMC + rng.normal(0, [0.03, 0.03, 0.015], (n, 3))
        return cls(
            palm_length_m=rng.uniform(0.08, 0.115, n),
            mcp=mcp,
            phalanx=vary(_PHALANX, 0.06) * rng.normal(1.0, 0.06, (n, 1, 1)).clip(0.85, 1.15),
            thumb_cmc=cmc,
            thumb_bones=vary(_THUMB_BONES, 0.07),
            splay_rad=_SPLAY_RAD + rng.normal(0, np.radians(3.0), (n, 4)),
            flex_bias_rad=rng.normal(0, np.radians(4.0), (n, 3)),
            converge_rad=_CONVERGE_RAD * rng.uniform(0.4, 1.4, (n, 1))
            + rng.normal(0, np.radians(3.0), (n, 4)),
        )

    def take(self, idx: npt.NDArray[np.intp]) -> HandPeople:
        """The people at ``idx`` (repeats allowed), e.g. one row per sample."""
        return HandPeople(*(getattr(self, f)[idx] for f in self.__dataclass_fields__))


def _rot_x(a: FloatArray) -> FloatArray:
    c, s = np.cos(a), np.sin(a)
    o, z = np.ones_like(a), np.zeros_like(a)
    return np.stack([o, z, z, z, c, -s, z, s, c], -1).reshape(*a.shape, 3, 3)


def _rot_y(a: FloatArray) -> FloatArray:
    c, s = np.cos(a), np.sin(a)
    o, z = np.ones_like(a), np.zeros_like(a)
    return np.stack([c, z, s, z, o, z, -s, z, c], -1).reshape(*a.shape, 3, 3)


def _rot_z(a: FloatArray) -> FloatArray:
    c, s = np.cos(a), np.sin(a)
    o, z = np.ones_like(a), np.zeros_like(a)
    return np.stack([c, -s, z, s, c, z, z, z, o], -1).reshape(*a.shape, 3, 3)


def _rodrigues(axis: FloatArray, angle: FloatArray) -> FloatArray:
    """(n,3,3) rotations by ``angle`` (n,) about unit ``axis`` (n,3)."""
    k = np.zeros((axis.shape[0], 3, 3))
    k[:, 0, 1], k[:, 0, 2], k[:, 1, 2] = -axis[:, 2], axis[:, 1], -axis[:, 0]
    k = k - k.transpose(0, 2, 1)
    s, c = np.sin(angle)[:, None, None], np.cos(angle)[:, None, None]
    return np.eye(3) + s * k + (1 - c) * (k @ k)


@dataclass(frozen=True)
class _Joints:
    flex_rad: FloatArray  # (n, 4, 3) MCP, PIP, DIP flexion of index..little
    abduct_rad: FloatArray  # (n, 4)
    thumb_dir: FloatArray  # (n, 3) unit metacarpal direction
    thumb_reach: FloatArray  # (n,)
    thumb_hyper: npt.NDArray[np.bool_]  # (n,) interphalangeal joint bent backwards


def _fingers(people: HandPeople, joints: _Joints) -> FloatArray:
    """(n, 4, 4, 3): MCP, PIP, DIP, tip of index..little in the hand frame."""
    n = int(joints.flex_rad.shape[0])
    frame = np.broadcast_to(_rot_z(-joints.abduct_rad) @ _rot_y(people.converge_rad), (n, 4, 3, 3))
    pts = np.zeros((n, 4, 4, 3))
    pts[:, :, 0] = people.mcp
    for j in range(3):
        frame = frame @ _rot_x(joints.flex_rad[:, :, j])
        bone = frame[..., :, 1] * people.phalanx[:, :, j, None]
        pts[:, :, j + 1] = pts[:, :, j] + bone
    return pts


def _two_link(
    base: FloatArray, target: FloatArray, a: FloatArray, b: FloatArray, hint: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """Middle joint and tip of a two-link chain from ``base`` reaching for ``target``."""
    delta = target - base
    dist = np.linalg.norm(delta, axis=-1)
    e = delta / np.maximum(dist, 1e-9)[:, None]
    d = np.clip(dist, np.abs(a - b) + 1e-4, a + b - 1e-4)
    along = (a**2 - b**2 + d**2) / (2 * d)
    height = np.sqrt(np.maximum(a**2 - along**2, 0.0))
    perp = hint - np.sum(hint * e, -1, keepdims=True) * e
    perp /= np.maximum(np.linalg.norm(perp, axis=-1, keepdims=True), 1e-9)
    return base + along[:, None] * e + height[:, None] * perp, base + d[:, None] * e


def _thumb_targets(
    state: ThumbState,
    fingers: FloatArray,
    mcp2: FloatArray,
    joints: _Joints,
    people: HandPeople,
    rng: np.random.Generator,
) -> FloatArray:
    """Where the thumb tip goes, (n, 3) in the hand frame."""
    n = int(mcp2.shape[0])
    reach = people.thumb_bones[:, 1] + people.thumb_bones[:, 2]
    if state is ThumbState.TOUCH:
        return fingers[:, 0, 3] + rng.normal(0, 0.02, (n, 3))
    if state is ThumbState.SIDE:
        side = 0.5 * (fingers[:, 0, 1] + fingers[:, 0, 2])
        offset = np.array([0.12, 0.0, 0.02])
        return np.asarray(side + offset + rng.normal(0, 0.03, (n, 3)), np.float64)
    if state is ThumbState.ACROSS:
        folded = fingers[:, 1:3, 1:3].mean(axis=2)  # middle and ring, between PIP and DIP
        w = rng.uniform(0, 1, (n, 1))
        over = w * folded[:, 0] + (1 - w) * folded[:, 1] + [0.0, 0.0, 0.08]
        palm = np.c_[
            people.mcp[:, 2, 0] * rng.uniform(0.6, 1.4, n),
            rng.uniform(0.45, 0.75, n),
            rng.uniform(0.06, 0.14, n),
        ]
        curled = (joints.flex_rad[:, 1:3, 0].mean(axis=1) > np.radians(45))[:, None]
        return np.asarray(np.where(curled, over, palm) + rng.normal(0, 0.03, (n, 3)), np.float64)
    return mcp2 + (joints.thumb_reach * reach)[:, None] * joints.thumb_dir


def _articulate(
    people: HandPeople,
    joints: _Joints,
    thumb: ThumbState,
    rng: np.random.Generator,
    pinch: FloatArray | None = None,
) -> FloatArray:
    """(n, 21, 3) landmarks in the hand frame of a right hand (palm length 1)."""
    n = int(joints.flex_rad.shape[0])
    fingers = _fingers(people, joints)
    pts = np.zeros((n, 21, 3))
    pts[:, 5:] = fingers.reshape(n, 16, 3)
    pts[:, 1] = people.thumb_cmc
    direction = joints.thumb_dir
    if pinch is not None:
        towards = fingers[:, 0, 3] - pts[:, 1]
        towards /= np.linalg.norm(towards, axis=-1, keepdims=True)
        direction = (1 - pinch[:, None]) * direction + pinch[:, None] * towards
        direction /= np.linalg.norm(direction, axis=-1, keepdims=True)
    pts[:, 2] = pts[:, 1] + people.thumb_bones[:, :1] * direction
    target = _thumb_targets(thumb, fingers, pts[:, 2], joints, people, rng)
    if pinch is not None:
        target = (1 - pinch[:, None]) * target + pinch[:, None] * fingers[:, 0, 3]
    hint = np.array([0.55, 0.3, -0.78]) * np.where(joints.thumb_hyper, -1.0, 1.0)[:, None]
    pts[:, 3], pts[:, 4] = _two_link(
        pts[:, 2], target, people.thumb_bones[:, 1], people.thumb_bones[:, 2], hint
    )
    return pts


def _sample_joints(
    recipe: PoseRecipe, people: HandPeople, rng: np.random.Generator, jitter: float = 1.0
) -> _Joints:
    n = people.n
    curl = rng.uniform(0, 1, (n, 4, 1))
    u = np.clip(curl + rng.normal(0, 0.25 * jitter, (n, 4, 3)), 0, 1)
    if jitter == 0.0:
        u = np.full((n, 4, 3), 0.5)
    ranges = np.radians(np.array([_FLEX_DEG[s] for s in recipe.fingers]))  # (4, 3, 2)
    flex = ranges[..., 0] + u * (ranges[..., 1] - ranges[..., 0]) + people.flex_bias_rad[:, None]
    spread = rng.uniform(*recipe.spread, (n, 1)) if jitter else np.mean(recipe.spread)
    extended = np.array([s is FingerState.EXTENDED for s in recipe.fingers])
    abduct = people.splay_rad * spread * np.where(extended, 1.0, 0.3)
    abduct = abduct + rng.normal(0, np.radians(2.0) * jitter, (n, 4))
    alpha, beta, reach = (np.array(r, float) for r in _THUMB_DEG[recipe.thumb])
    t = rng.uniform(0, 1, (n, 3)) if jitter else np.full((n, 3), 0.5)
    a = np.radians(alpha[0] + t[:, 0] * (alpha[1] - alpha[0]))
    b = np.radians(beta[0] + t[:, 1] * (beta[1] - beta[0]))
    direction = np.stack([np.sin(a) * np.cos(b), np.cos(a) * np.cos(b), np.sin(b)], -1)
    reach_t = reach[0] + t[:, 2] * (reach[1] - reach[0])
    hyper = np.zeros(n, dtype=bool)
    if recipe.thumb in _HYPER_THUMBS and jitter:
        hyper = rng.random(n) < _HYPER_SHARE
        reach_t = np.where(hyper, rng.uniform(*_HYPER_REACH, n), reach_t)
    return _Joints(flex, abduct, direction, reach_t, hyper)


def _image_angle(v: FloatArray) -> FloatArray:
    """Angle of image vectors (..., 2) from image up, clockwise positive, in radians."""
    return np.arctan2(v[..., 0], -v[..., 1])


def _orient(pts: FloatArray, rng: np.random.Generator, max_tilt_rad: float) -> FloatArray:
    """Random left/right, palm/back facing and out-of-plane tilt; camera frame, palm centred."""
    n = int(pts.shape[0])
    pts = pts - pts[:, _PALM_IDS].mean(axis=1, keepdims=True)
    left = rng.random(n) < 0.5
    pts = np.where(left[:, None, None], pts * [-1, 1, 1], pts)
    back = rng.random(n) < 0.5
    pts = np.where(back[:, None, None], pts * [-1, 1, -1], pts)
    cam = pts * [1.0, -1.0, -1.0]
    psi = rng.uniform(0, 2 * np.pi, n)
    axis = np.stack([np.cos(psi), np.sin(psi), np.zeros(n)], -1)
    tilt = rng.uniform(0, max_tilt_rad, n)
    # a share of views uniform over the sphere cap: more steep side views (palm plane near the
    # optical axis, fist seen edge-on) than uniform tilt angles give
    cap = np.arccos(rng.uniform(math.cos(max_tilt_rad), 1.0, n))
    share = _SIDE_VIEW_SHARE[1] if max_tilt_rad > math.radians(80) else _SIDE_VIEW_SHARE[0]
    tilt = np.where(rng.random(n) < share, cap, tilt)
    return np.asarray(np.einsum("nij,nkj->nki", _rodrigues(axis, tilt), cam), np.float64)


def _roll_targets(orientation: Orientation, rng: np.random.Generator, n: int) -> FloatArray:
    if orientation is Orientation.THUMB_UP:
        return np.radians(rng.uniform(-65, 65, n))
    if orientation is Orientation.THUMB_DOWN:
        return np.asarray(np.radians(rng.uniform(100, 180, n)) * rng.choice([-1.0, 1.0], n))
    return rng.uniform(-np.pi, np.pi, n)


def _camera(
    cam_hand: FloatArray,
    palm_length_m: FloatArray,
    rng: np.random.Generator,
    orientation: Orientation,
    noise_rel: tuple[float, float],
) -> tuple[FloatArray, FloatArray]:
    """Project hands (camera frame, palm lengths) with random cameras.

    Returns normalized landmarks (n, 21, 3) and the image sizes (n, 2) in pixels.
    """
    n = int(cam_hand.shape[0])
    size = np.array(IMAGE_SIZES_PX, float)[rng.integers(0, len(IMAGE_SIZES_PX), n)]
    w, h = size[:, 0], size[:, 1]
    f = w / 2 / np.tan(np.radians(rng.uniform(50, 80, n)) / 2)
    depth = rng.uniform(0.3, 1.2, n)
    centre = np.c_[w * rng.uniform(0.3, 0.7, n), h * rng.uniform(0.3, 0.7, n)]
    xyz = cam_hand * palm_length_m[:, None, None]
    xyz = xyz + np.c_[(centre - size / 2) * depth[:, None] / f[:, None], depth][:, None]
    px = f[:, None, None] * xyz[..., :2] / xyz[..., 2:] + size[:, None] / 2
    thumb = px[:, 4] - px[:, 2]
    if orientation is Orientation.FREE:
        roll = _roll_targets(orientation, rng, n)
    else:
        roll = _roll_targets(orientation, rng, n) - _image_angle(thumb)
    c, s = np.cos(roll), np.sin(roll)
    rot = np.stack([np.stack([c, -s], -1), np.stack([s, c], -1)], -2)
    mid = px[:, _PALM_IDS].mean(axis=1, keepdims=True)
    px = np.einsum("nij,nkj->nki", rot, px - mid) + mid
    palm_px = f * palm_length_m / depth
    sigma = palm_px * rng.uniform(*noise_rel, n)
    px = px + rng.normal(0, 1, px.shape) * sigma[:, None, None]
    z_px = (xyz[..., 2] - xyz[:, :1, 2]) * f[:, None] / depth[:, None]
    z_px = z_px + rng.normal(0, 1, z_px.shape) * sigma[:, None]
    norm = np.stack([px[..., 0] / w[:, None], px[..., 1] / h[:, None], z_px / w[:, None]], -1)
    return norm, size


def _thumb_visible(cam_hand: FloatArray, people: HandPeople) -> npt.NDArray[np.bool_]:
    """Whether the thumb does not point into the camera (its image length is at least half)."""
    seg = cam_hand[:, 4] - cam_hand[:, 2]
    length = people.thumb_bones[:, 1:].sum(axis=1)
    return np.asarray(np.linalg.norm(seg[:, :2], axis=-1) >= 0.55 * length)


class SyntheticHand:
    """Generator of labelled synthetic hands from a fixed population of people.

    ``n_people`` people are drawn from ``seed``; two generators with different seeds have
    different people, which gives a held-out split of unseen people.
    """

    def __init__(
        self, n_people: int = 64, seed: int = 0, noise_rel: tuple[float, float] = (0.004, 0.025)
    ) -> None:
        self.n_people = n_people
        self.seed = seed
        self.noise_rel = noise_rel
        self._people: HandPeople | None = None

    @property
    def people(self) -> HandPeople:
        """This generator's population (drawn from ``seed`` on first use)."""
        if self._people is None:
            if self.n_people < 1:
                raise InputDataError(f"n_people = {self.n_people}: need at least one person")
            self._people = HandPeople.random(np.random.default_rng(self.seed), self.n_people)
        return self._people

    def sample(self, gesture: Gesture, rng: np.random.Generator, n: int) -> FloatArray:
        """``n`` hands showing ``gesture``: (n, 21, 3) normalized image landmarks."""
        return self.sample_people(gesture, rng, n)[0]

    def sample_people(
        self, gesture: Gesture, rng: np.random.Generator, n: int
    ) -> tuple[FloatArray, npt.NDArray[np.intp], FloatArray]:
        """Like :meth:`sample`, also returning each hand's person index (n,) and image size (n, 2)."""
        recipes = RECIPES[Gesture(gesture)]
        weights = np.array([r.weight for r in recipes])
        which = rng.choice(len(recipes), size=n, p=weights / weights.sum())
        out = np.zeros((n, 21, 3))
        size = np.zeros((n, 2))
        person = rng.integers(0, self.n_people, n)
        for k, recipe in enumerate(recipes):
            idx = np.flatnonzero(which == k)
            if idx.size:
                people = self.people.take(person[idx])
                out[idx], size[idx] = self._render(
                    recipe, people, rng, Gesture(gesture) is Gesture.NONE
                )
        return out, person, size

    def _render(
        self, recipe: PoseRecipe, people: HandPeople, rng: np.random.Generator, none: bool
    ) -> tuple[FloatArray, FloatArray]:
        hand = _articulate(people, _sample_joints(recipe, people, rng), recipe.thumb, rng)
        thumb_pose = recipe.orientation is not Orientation.FREE
        kind = "thumb" if thumb_pose else "none" if none else "command"
        max_tilt_rad = math.radians(_MAX_TILT_DEG[kind])
        cam = _orient(hand, rng, max_tilt_rad)
        if thumb_pose:
            for _ in range(8):
                bad = np.flatnonzero(~_thumb_visible(cam, people))
                if not bad.size:
                    break
                cam[bad] = _orient(hand[bad], rng, max_tilt_rad)
        return _camera(cam, people.palm_length_m, rng, recipe.orientation, self.noise_rel)


def pose_landmarks(
    gesture: Gesture,
    palm_center_px: tuple[float, float] | FloatArray,
    palm_size_px: float,
    roll_rad: float = 0.0,
    pinch: float = 0.0,
    image_size_px: tuple[int, int] = (640, 480),
    handedness: Handedness = Handedness.RIGHT,
    seed: int = 0,
    palm_facing: bool = True,
) -> FloatArray:
    """A scripted hand: (21, 3) normalized landmarks, the same for the same arguments.

    The hand faces the camera (palm or back), upright for ``roll_rad = 0``; ``roll_rad`` turns
    it clockwise as seen on screen (the fingers lean right), as :func:`~swarmpaint.gestures.pose.hand_pose`
    measures it. For thumbs up, ``roll_rad`` is the thumb's angle from image up instead (0: the
    thumb points straight up). ``palm_center_px`` is the mean of landmarks 0, 5, 9,
    13, 17 and ``palm_size_px`` the wrist to middle-knuckle (landmarks 0 to 9) distance, both in
    pixels of an ``image_size_px`` = (width, height) image. ``pinch`` in [0, 1] curls the index
    and moves the thumb tip from its place in the gesture (0) onto the index tip (1). ``seed`` picks the person. The
    handedness is the person's hand, shown as an unmirrored camera sees it.
    """
    if not 0.0 <= pinch <= 1.0:
        raise InputDataError(f"pinch = {pinch}: expected a value in [0, 1]")
    if palm_size_px <= 0:
        raise InputDataError(f"palm_size_px = {palm_size_px}: expected a positive size")
    rng = np.random.default_rng(seed)
    people = HandPeople.random(rng, 1)
    recipe = RECIPES[Gesture(gesture)][0]
    joints = _sample_joints(recipe, people, rng, jitter=0.0)
    curved = np.radians(np.mean(_FLEX_DEG[FingerState.CURVED], axis=1))
    flex = joints.flex_rad.copy()
    flex[:, 0] = (1.0 - pinch) * flex[:, 0] + pinch * curved
    joints = replace(joints, flex_rad=flex)
    hand = _articulate(people, joints, recipe.thumb, rng, np.array([pinch]))[0]
    if handedness is Handedness.LEFT:
        hand = hand * [-1, 1, 1]
    if not palm_facing:
        hand = hand * [-1, 1, -1]
    cam = hand * [1.0, -1.0, -1.0]
    if recipe.orientation is not Orientation.FREE:
        roll_rad -= float(_image_angle(cam[4, :2] - cam[2, :2]))
    c, s = math.cos(roll_rad), math.sin(roll_rad)
    xy = cam[:, :2] @ np.array([[c, s], [-s, c]])
    xy = xy * palm_size_px / np.linalg.norm(xy[9] - xy[0])
    xy = xy - xy[_PALM_IDS].mean(axis=0) + np.asarray(palm_center_px, float)
    z = cam[:, 2] * palm_size_px / np.linalg.norm(cam[9, :2] - cam[0, :2])
    w, h = image_size_px
    return np.asarray(np.c_[xy[:, 0] / w, xy[:, 1] / h, (z - z[0]) / w], np.float64)
