"""``swarmpaint calibrate``: adapt the gesture model to one operator in about a minute.

Every gesture of the map is asked for in turn (:func:`swarmpaint.gestures.calibration.schedule`;
three once each way), about 3 s each and 5 s of relaxed hands; the model's output layers are
fine-tuned to the person (:func:`swarmpaint.gestures.calibration.calibrate`), the per-gesture
result before and after is printed, and the personal model is saved only when no gesture got
worse on the person's held-back hands. ``run --model FILE`` (or ``gestures.model`` in the
configuration) flies with it. A landmark recording can stand in for the camera
(``--recording``): its frames are taken on the same schedule, from its first frame on.
"""

from __future__ import annotations

import argparse
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import Any

from swarmpaint.app.commands.demo import load_config
from swarmpaint.app.commands.gestures import model_output
from swarmpaint.app.commands.run import camera_arg
from swarmpaint.config import number_type
from swarmpaint.errors import DeviceError, InputDataError
from swarmpaint.files import check_input_file
from swarmpaint.gestures.types import Gesture, command_gestures


def register(sub: Any) -> None:
    """Add the ``calibrate`` sub-command."""
    p = sub.add_parser(
        "calibrate",
        help="adapt the gesture model to you (about 3 s of each gesture) and save it",
    )
    source = p.add_mutually_exclusive_group()
    source.add_argument(
        "--camera", type=camera_arg, metavar="N|VIDEO", help="webcam index or video (0)"
    )
    source.add_argument(
        "--recording",
        metavar="FILE",
        help="a landmark recording (.jsonl[.gz]) to calibrate from instead of the camera",
    )
    p.add_argument("--model", metavar="FILE", help="model to adapt (default: the configured one)")
    p.add_argument("--config", metavar="FILE", help="TOML configuration file")
    p.add_argument(
        "--seconds", type=number_type(float, 1.0, 60.0), default=3.0, help="per gesture [s]"
    )
    p.add_argument(
        "--none-seconds",
        type=number_type(float, 1.0, 60.0),
        default=5.0,
        help="of relaxed hands, no gesture [s]",
    )
    p.add_argument(
        "--lead-in",
        type=number_type(float, 0.0, 10.0),
        default=1.5,
        help="time to get into each gesture before it is recorded [s]",
    )
    p.add_argument(
        "--gestures",
        type=_gesture_list,
        metavar="LIST",
        help="comma-separated command gestures to calibrate (default: all eight); relaxed "
        "'none' hands are always recorded",
    )
    p.add_argument("--out", required=True, metavar="MODEL", help="personal model file to write")
    p.set_defaults(func=_calibrate)


def _gesture_list(text: str) -> tuple[Gesture, ...]:
    """``--gestures``: command gesture names, comma separated."""
    try:
        return command_gestures([v for v in text.split(",") if v.strip()])
    except ValueError as exc:
        raise argparse.ArgumentTypeError(f"{text!r}: {exc}, comma separated") from None


def _calibrate(args: argparse.Namespace) -> int:
    from swarmpaint.gestures import calibration
    from swarmpaint.gestures.classifier import default_model_path, load_configured

    cfg = load_config(args)
    base = cfg.gestures.model or default_model_path()
    camera = 0 if args.camera is None else args.camera
    video = camera if isinstance(camera, str) else None
    out = model_output(args.out, "personal gesture model", inputs=(base, args.recording, video))
    model = load_configured(cfg.gestures)
    gestures = args.gestures or calibration.CALIBRATION_ORDER[:-1]
    steps = calibration.schedule(args.lead_in, args.seconds, args.none_seconds, gestures)
    hands: Iterable[tuple[float, Any]]
    if args.recording:
        hands = list(_recorded(check_input_file(args.recording, "recording"), cfg))
        length_s = hands[-1][0] if hands else 0.0
        if length_s < steps[-1].end_s - 1.0:
            raise InputDataError(
                f"recording {args.recording} lasts {length_s:.1f} s, the calibration's schedule "
                f"{steps[-1].end_s:.1f} s: record the whole schedule, or shorten it "
                "(--gestures, --seconds, --none-seconds, --lead-in)"
            )
    else:
        hands = _live(camera, steps, cfg)
    recorded = calibration.collect(steps, hands)
    result = calibration.calibrate(model, recorded, cfg.gestures.min_confidence)
    print(result.table())
    if not result.accepted:
        return 1
    path = result.save(out, recorded)
    print(f"personal model written to {path}: fly with `swarmpaint run --model {path}`")
    return 0


def _recorded(path: Path, cfg: Any) -> Iterator[tuple[float, Any]]:
    """(seconds from the first frame, first hand's landmarks or None) of a recording."""
    from swarmpaint.perception.recording import iter_recording

    first_s: float | None = None
    for frame in iter_recording(path, cfg.recording):
        first_s = frame.timestamp_s if first_s is None else first_s
        hand = frame.hands[0].landmarks_px if frame.hands else None
        yield frame.timestamp_s - first_s, hand


def _live(camera: int | str, steps: Any, cfg: Any) -> Iterator[tuple[float, Any]]:
    """The same from the webcam, with each step's prompt shown in a window."""
    import time

    import cv2

    from swarmpaint.gestures.calibration import step_at
    from swarmpaint.perception.landmarker import HandTracker
    from swarmpaint.perception.sources import CameraSource, VideoSource

    source = VideoSource(camera) if isinstance(camera, str) else CameraSource(camera)
    start_s = time.monotonic()
    try:
        with source as images, HandTracker(mirror=cfg.gestures.mirror, max_hands=1) as tracker:
            for _, image in images:
                t_s = time.monotonic() - start_s
                step = step_at(steps, t_s)
                if step is None:
                    return
                frame = tracker.detect(image, t_s)
                hand = frame.hands[0].landmarks_px if frame.hands else None
                _show(cv2, image, step, t_s, hand is not None, cfg.gestures.mirror)
                yield t_s, hand
    except cv2.error as exc:
        raise DeviceError(f"cannot show the calibration window (no display?): {exc}") from exc
    finally:
        cv2.destroyAllWindows()


def _show(cv2: Any, image: Any, step: Any, t_s: float, hand: bool, mirror: bool) -> None:
    view = cv2.flip(image, 1) if mirror else image.copy()
    name = step.name.replace("_", " ").upper()
    if t_s < step.record_s:
        text = f"show {name} in {step.record_s - t_s:.1f} s"
    else:
        text = f"hold {name}: {step.end_s - t_s:.1f} s"
    colour = (0, 255, 0) if hand else (0, 0, 255)
    cv2.putText(view, text, (12, 36), cv2.FONT_HERSHEY_SIMPLEX, 1.0, colour, 2)
    cv2.imshow("swarmpaint calibrate", view)
    cv2.waitKey(1)
