"""The bundled demo recording: a scripted hand session made with the synthetic hand.

Issue 4 / paper III.A: take off, draw a square, fly it, choose a triangle formation, move, turn
and spread it by hand, land. The hand is :func:`swarmpaint.gestures.synthetic.pose_landmarks`
(a kinematic hand model, one synthetic person), posed segment by segment at 30 frames/s in the
operator's 640 x 480 screen and saved with :func:`swarmpaint.perception.recording.write_recording`.
Only landmarks are stored: at replay the shipped classifier decides what each frame shows.

``swarmpaint demo --record-script OUT`` rewrites it (the package ships
``data/demo_session.jsonl.gz``).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from importlib import resources
from pathlib import Path

import numpy as np
import numpy.typing as npt

from swarmpaint.gestures.synthetic import pose_landmarks
from swarmpaint.gestures.types import Gesture
from swarmpaint.perception.recording import write_recording
from swarmpaint.perception.types import Frame, Handedness, HandObservation

FloatArray = npt.NDArray[np.float64]

FPS = 30.0
WIDTH_PX, HEIGHT_PX = 640, 480
PERSON_SEED = 7
DEMO_FILE = "demo_session.jsonl.gz"

SQUARE_PX = np.array([[160, 120], [480, 120], [480, 360], [160, 360], [160, 120]], dtype=float)
"""The drawn square: 320 x 240 px, i.e. 1 m x 1 m in the default 2 m zone (Eq. 1)."""


@dataclasses.dataclass(frozen=True)
class HandAt:
    """A pose of the scripted hand: palm centre (px), palm size (px), roll (rad), pinch (0..1).

    ``tip_px``, when set, moves the whole hand so that the index tip is there (drawing).
    """

    palm_px: tuple[float, float] = (320.0, 240.0)
    palm_size_px: float = 100.0
    roll_rad: float = 0.0
    pinch: float = 0.0
    tip_px: tuple[float, float] | None = None


@dataclasses.dataclass(frozen=True)
class Segment:
    """``duration_s`` of ``gesture`` (None: no hand), posed by ``at(fraction 0..1)``."""

    name: str
    duration_s: float
    gesture: Gesture | None
    at: Callable[[float], HandAt] = lambda u: HandAt()


def _lerp(a: float, b: float, u: float) -> float:
    u = min(max(u, 0.0), 1.0)
    return a + (b - a) * (0.5 - 0.5 * math.cos(math.pi * u))


def _square_tip(u: float) -> HandAt:
    """The index tip around :data:`SQUARE_PX`, still for the first and last 8 % of the time."""
    s = min(max((u - 0.08) / 0.84, 0.0), 1.0) * 4.0
    k = min(int(s), 3)
    p = SQUARE_PX[k] + (SQUARE_PX[k + 1] - SQUARE_PX[k]) * (s - k)
    return HandAt(tip_px=(float(p[0]), float(p[1])))


def _move(u: float) -> HandAt:
    return HandAt(palm_px=(_lerp(320, 410, u), _lerp(240, 200, u)))


def _rotate(u: float) -> HandAt:
    return HandAt(palm_px=(410, 200), roll_rad=_lerp(0.0, 0.5, u))


def _spread(u: float) -> HandAt:
    return HandAt(
        palm_px=(410, 200), roll_rad=0.5, pinch=_lerp(0.3, 0.0, u), palm_size_px=_lerp(100, 115, u)
    )


def _held(at: HandAt) -> Callable[[float], HandAt]:
    return lambda u: at


def demo_script() -> list[Segment]:
    """The demo, segment by segment (names say what the session should do)."""
    start_tip = HandAt(tip_px=(160.0, 120.0))
    pinched = HandAt(pinch=0.3)
    end = HandAt(palm_px=(410, 200), roll_rad=0.5, palm_size_px=115)
    return [
        Segment("no hand", 1.0, None),
        Segment("take off (thumbs up held)", 1.8, Gesture.THUMBS_UP),
        Segment("swarm climbs", 3.5, None),
        Segment("drawing mode (one)", 1.2, Gesture.ONE),
        Segment("release (two)", 0.8, Gesture.TWO, _held(start_tip)),
        Segment("draw a square (one)", 7.0, Gesture.ONE, _square_tip),
        Segment("pen up (two)", 0.8, Gesture.TWO, _held(start_tip)),
        Segment("fly the path (okay)", 1.2, Gesture.OKAY),
        Segment("watch the path (five)", 21.0, Gesture.FIVE),
        Segment("formation mode (rock)", 1.2, Gesture.ROCK),
        Segment("triangle (three)", 1.2, Gesture.THREE),
        Segment("formation forms", 3.0, Gesture.FIVE, _held(pinched)),
        Segment("follow the hand (five)", 1.0, Gesture.FIVE, _held(pinched)),
        Segment("move it", 3.0, Gesture.FIVE, lambda u: _with_pinch(_move(u), 0.3)),
        Segment("turn it", 2.5, Gesture.FIVE, lambda u: _with_pinch(_rotate(u), 0.3)),
        Segment("spread it", 2.5, Gesture.FIVE, _spread),
        Segment("hold", 1.5, Gesture.FIVE, _held(end)),
        Segment("freeze (okay)", 1.2, Gesture.OKAY, _held(end)),
        Segment("back and land (thumbs up held)", 2.4, Gesture.THUMBS_UP),
        Segment("swarm lands", 4.0, None),
    ]


def _with_pinch(at: HandAt, pinch: float) -> HandAt:
    return dataclasses.replace(at, pinch=pinch)


def _landmarks(gesture: Gesture, at: HandAt) -> FloatArray:
    lm = pose_landmarks(
        gesture,
        at.palm_px,
        at.palm_size_px,
        at.roll_rad,
        at.pinch,
        image_size_px=(WIDTH_PX, HEIGHT_PX),
        handedness=Handedness.RIGHT,
        seed=PERSON_SEED,
    )
    if at.tip_px is not None:
        shift = np.array(at.tip_px) / [WIDTH_PX, HEIGHT_PX] - lm[8, :2]
        lm = lm + np.array([shift[0], shift[1], 0.0])
    return lm


def _frame_count(seg: Segment, fps: float) -> int:
    return max(1, round(seg.duration_s * fps))


def render(segments: list[Segment], fps: float = FPS) -> list[Frame]:
    """The frames of ``segments`` at ``fps``; a hand-less segment gives empty frames."""
    frames: list[Frame] = []
    t0 = 0.0
    for seg in segments:
        n = _frame_count(seg, fps)
        for i in range(n):
            t = t0 + i / fps
            hands: tuple[HandObservation, ...] = ()
            if seg.gesture is not None:
                lm = np.round(_landmarks(seg.gesture, seg.at(i / max(n - 1, 1))), 5)
                hands = (HandObservation(lm, Handedness.RIGHT, WIDTH_PX, HEIGHT_PX, t),)
            frames.append(Frame(round(t, 4), hands))
        t0 += n / fps
    return frames


def segment_times(segments: list[Segment], fps: float = FPS) -> list[tuple[str, float, float]]:
    """``(name, start_s, end_s)`` of each segment as rendered."""
    out, t0 = [], 0.0
    for seg in segments:
        n = _frame_count(seg, fps)
        out.append((seg.name, t0, t0 + n / fps))
        t0 += n / fps
    return out


def write_demo(path: str | Path) -> int:
    """Render the demo script and write it as a landmark recording; returns the frame count."""
    segments = demo_script()
    meta = {
        "source": "synthetic",
        "description": "SwarmPaint demo: take off, draw a square, fly it, triangle formation "
        "moved, turned and spread by hand, land",
        "made_with": "swarmpaint.gestures.synthetic.pose_landmarks (kinematic hand model)",
        "person_seed": PERSON_SEED,
        "fps": FPS,
        "width_px": WIDTH_PX,
        "height_px": HEIGHT_PX,
        "segments": [[n, round(a, 3), round(b, 3)] for n, a, b in segment_times(segments)],
    }
    return write_recording(path, render(segments), meta)


def bundled_demo_path() -> Path:
    """The recording shipped in the package."""
    return Path(str(resources.files("swarmpaint") / "data" / DEMO_FILE))


DEMO_COMMANDS: tuple[str, ...] = (
    "take_off",
    "draw_mode",
    "pen_down",
    "pen_up",
    "fly_path",
    "formation_mode",
    "triangle",
    "follow",
    "freeze",
    "back",
    "land",
)
"""The commands the demo recording must produce, in order, through the real classifier."""
