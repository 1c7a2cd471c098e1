"""``swarmpaint landmarks``: turn a video of a hand into a landmark recording (paper III.B).

Every frame of the video goes through the MediaPipe hand tracker, as a live run's camera images
do (same mirror setting, ``gestures.mirror`` of the configuration unless ``--mirror`` /
``--no-mirror`` says otherwise); the hands found are saved as a landmark recording
(:mod:`swarmpaint.perception.recording`) that ``swarmpaint demo --recording FILE`` replays
deterministically. Frames are timed by the video (frame index / frame rate).

The frames (hands only, no images) are kept in memory until the video ends so that the header
can state the frame count; a minute of video is a few MB of landmarks.
"""

from __future__ import annotations

import argparse
import itertools
from typing import Any

from swarmpaint import config
from swarmpaint.config import number_type
from swarmpaint.errors import InputDataError
from swarmpaint.files import check_output_file


def register(sub: Any) -> None:
    """Add the ``landmarks`` sub-command."""
    p = sub.add_parser("landmarks", help="record the hand landmarks of a video file")
    p.add_argument("--video", metavar="FILE", required=True, help="video file to track")
    p.add_argument("--out", metavar="REC", required=True, help="recording (.jsonl or .jsonl.gz)")
    p.add_argument(
        "--mirror",
        action=argparse.BooleanOptionalAction,
        help="flip images left-right first, as the selfie view does (default: gestures.mirror)",
    )
    p.add_argument("--hand-model", metavar="PATH", help="MediaPipe hand model file")
    p.add_argument(
        "--max-frames", type=number_type(int, 1), metavar="N", help="only the first N frames"
    )
    p.add_argument(
        "--max-hands",
        type=number_type(int, 1, 10),
        default=2,
        metavar="N",
        help="hands per frame (2)",
    )
    p.add_argument("--config", metavar="FILE", help="TOML configuration file")
    p.set_defaults(func=_run)


def _run(args: argparse.Namespace) -> int:
    # MediaPipe, OpenCV and numpy load here, not when the parser is built.
    from swarmpaint.perception.landmarker import HandTracker, track
    from swarmpaint.perception.recording import write_recording
    from swarmpaint.perception.sources import VideoSource
    from swarmpaint.perception.types import Frame

    cfg = config.load(args.config)
    mirror = cfg.gestures.mirror if args.mirror is None else bool(args.mirror)
    out = check_output_file(args.out, "recording", inputs=(args.video,))
    video = VideoSource(args.video)
    tracker = HandTracker(args.hand_model, "video", max_hands=args.max_hands, mirror=mirror)
    with video, tracker:
        images = itertools.islice(video, args.max_frames)
        frames = [Frame(f.timestamp_s, f.hands) for f in track(tracker, images)]
        fps_hz = video.fps_hz
    with_hand = sum(1 for f in frames if f.hands)
    if not with_hand:
        raise InputDataError(
            f"no hand found in any of the {len(frames)} frames of {video.path}; nothing written: "
            "film the hand whole, nearer the camera and in better light"
        )
    meta = {
        "source": "video",
        "description": f"hand landmarks of the video {video.path.name}",
        "video": video.path.name,
        "frames": len(frames),
        "fps_hz": fps_hz,
        "mirror": mirror,
    }
    write_recording(out, frames, meta)
    hands = sum(len(f.hands) for f in frames)
    print(
        f"{len(frames)} frames of {video.path.name} ({fps_hz:g} fps): a hand in {with_hand}, "
        f"{hands} hands in all; wrote {out}"
    )
    return 0
