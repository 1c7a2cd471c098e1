"""``swarmpaint bench gestures``: gesture recognition accuracy and per-frame cost (paper III.B).

Figures measured in one run: accuracy of a model (default: the shipped one) on held-out synthetic
people; the recipe validated leave-one-source-out on the real corpus (per source, pooled recall,
``none`` acceptance, calibrated to each person, and again at the lowest threshold that keeps the
real ``none`` acceptance under its limit) with the false and missed commands of streams of real
hands; on MediaPipe's golden landmarks of real photos (fixtures); on the expected keypoints of
``hands.jpg``; the share of frames of the real sign-language video classified as a command; on
real photos through MediaPipe when its hand model is available; the per-hand cost of features +
classifier in microseconds; MediaPipe's cost per frame on the real video.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import logging
import time
from collections import Counter
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from swarmpaint.config import Config, number_type
from swarmpaint.errors import SwarmPaintError
from swarmpaint.experiments import false_commands as fc
from swarmpaint.experiments.fixtures import default_fixtures_dir, default_real_hands_dir
from swarmpaint.experiments.loso import (
    LosoResult,
    calibrated,
    choose_threshold,
    format_calibrated,
    format_summary,
    leave_one_source_out,
    predict,
    recall_text,
    summary,
    threshold_left_out,
)
from swarmpaint.experiments.mediapipe_cost import format_mediapipe, measure_mediapipe
from swarmpaint.gestures import training
from swarmpaint.gestures.classifier import MAX_NETWORKS, GestureClassifier, load_default
from swarmpaint.gestures.features import features
from swarmpaint.gestures.images import classify_image
from swarmpaint.gestures.realdata import load_real_hands
from swarmpaint.gestures.training import Recipe
from swarmpaint.gestures.types import Gesture

log = logging.getLogger(__name__)

DESCRIPTION = (
    "gesture accuracy (real people never seen, unseen synthetic people, real fixtures), "
    "false and missed commands, per-frame cost"
)

FIXTURE_LABELS: dict[str, Gesture] = {
    "thumb_up": Gesture.THUMBS_UP,
    "pointing_up": Gesture.ONE,
    "victory": Gesture.TWO,
    "fist": Gesture.NONE,
    "expected_": Gesture.FIVE,
}
"""File-name prefixes of MediaPipe's golden landmark files and the gesture each shows."""

PHOTO_LABELS: dict[str, Gesture] = {
    "hand_thumb_up.jpg": Gesture.THUMBS_UP,
    "hand_landmarker_test_image.jpg": Gesture.THUMBS_UP,
    "thumbs-up_960px.jpg": Gesture.THUMBS_UP,
    "hands.jpg": Gesture.FIVE,
}
ASL_VIDEO_FPS = 25.0
"""Frame rate of the fixtures' sign-language video (``asl_hand.25fps.mp4``)."""
SMOOTHING_SWEEP_S = (0.15, 0.25, 0.35)
"""``gestures.smoothing_s`` values the streams are replayed with: fewer false commands against a
later stable gesture, measured on the same streams."""


def fixture_hands(fixtures: Path) -> list[tuple[str, npt.NDArray[np.float64], Gesture]]:
    """(file name, landmarks (21, 2|3) normalized, expected gesture) of the golden landmark files."""
    data = json.loads((fixtures / "landmarks" / "ALL_landmarks_converted.json").read_text())
    out = []
    for name, entry in sorted(data.items()):
        label = next(g for prefix, g in FIXTURE_LABELS.items() if name.startswith(prefix))
        out.append((name, np.asarray(entry["landmarks_normalized"], float), label))
    return out


def expected_keypoint_hands(fixtures: Path) -> npt.NDArray[np.float64]:
    """The two hands of ``hands.jpg`` as expected by the upstream tests, (2, 21, 2) pixels."""
    data = json.loads((fixtures / "photos" / "hands_expected_keypoints.json").read_text())
    return np.asarray(data["hands_xy_px"], float)


def video_hands(fixtures: Path) -> npt.NDArray[np.float64]:
    """Golden MediaPipe landmarks of every frame of the real video, (frames, 21, 3) pixels."""
    return np.asarray(json.loads((fixtures / "video" / "asl_hand.full.json").read_text()), float)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``bench gestures``."""
    parser.add_argument("--model", metavar="FILE", help="gesture model; default: the shipped one")
    parser.add_argument(
        "--n",
        type=number_type(int, 1, 1_000_000),
        default=1000,
        help="held-out synthetic hands per gesture",
    )
    parser.add_argument("--fixtures", metavar="DIR", help="real hand data folder")
    parser.add_argument("--no-mediapipe", action="store_true", help="skip MediaPipe timing")
    parser.add_argument("--real", metavar="DIR", help="real hand corpus (one CSV per source)")
    parser.add_argument(
        "--no-loso", action="store_true", help="skip leave-one-source-out (it trains 29 models)"
    )
    parser.add_argument(
        "--jobs", type=number_type(int, 1, 64), default=2, help="processes for the folds"
    )
    parser.add_argument(
        "--epochs",
        type=number_type(int, 1, 10_000),
        help="epochs of each fold's model (default: the shipped recipe's)",
    )
    parser.add_argument(
        "--synthetic",
        type=number_type(int, 0, 1_000_000),
        help="synthetic hands per gesture in each fold (default: the shipped recipe's)",
    )
    parser.add_argument(
        "--seed",
        type=number_type(int, 0, 2**31 - 1),
        help="training seed of every fold (default: the shipped recipe's); another seed shows "
        "how far the figures move with the draw of synthetic hands and initial weights",
    )
    parser.add_argument(
        "--members",
        type=number_type(int, 1, MAX_NETWORKS),
        help="networks of each fold's model, averaged as in the shipped ensemble; member k uses "
        "seed SEED+k (default 1: a third of the time of the shipped 3)",
    )
    parser.add_argument(
        "--max-none-accepted",
        type=number_type(float, 0.0, 1.0),
        default=0.01,
        help="share of real none hands a suggested threshold may accept",
    )


def _fixture_figures(model: GestureClassifier, fixtures: Path) -> dict[str, Any]:
    rows = fixture_hands(fixtures)
    got = model.predict(features(np.array([lm[:, :2] for _, lm, _ in rows])))
    golden = [
        {"file": name, "expected": want.value, "predicted": str(p)}
        for (name, _, want), p in zip(rows, got, strict=True)
    ]
    hands = model.predict(features(expected_keypoint_hands(fixtures)))
    video_lm = video_hands(fixtures)
    video = Counter(str(p) for p in model.predict(features(video_lm)))
    n_frames = sum(video.values())
    holds = fc.stable_holds(model.probabilities(features(video_lm)), Config(), ASL_VIDEO_FPS)
    return {
        "golden_landmarks": golden,
        "golden_accuracy": float(np.mean([r["expected"] == r["predicted"] for r in golden])),
        "hands_jpg_keypoints": [str(p) for p in hands],
        "asl_video_frames": n_frames,
        "asl_video_gestures": dict(video.most_common()),
        "asl_video_command_rate": 1.0 - video.get(Gesture.NONE.value, 0) / max(n_frames, 1),
        "asl_video_false_commands": fc.false_commands(holds, Config()),
        "asl_video_s": n_frames / ASL_VIDEO_FPS,
    }


def _photo_figures(model: GestureClassifier, fixtures: Path) -> dict[str, Any]:
    photos: dict[str, Any] = {}
    for name, want in PHOTO_LABELS.items():
        result = classify_image(fixtures / "photos" / name, model)
        photos[name] = {
            "expected": want.value,
            "predicted": [h["gesture"] for h in result["hands"]],
            "confidence": [round(h["confidence"], 3) for h in result["hands"]],
        }
    return photos


def _cost_us(model: GestureClassifier, n: int = 2000) -> dict[str, float]:
    hands = training.synthetic_hands(max(n // 9, 1), seed=7).landmarks
    single = []
    for lm in hands[:n]:
        t0 = time.perf_counter()
        model.predict_proba(features(lm))
        single.append(time.perf_counter() - t0)
    t0 = time.perf_counter()
    model.predict_proba(features(hands))
    batch = (time.perf_counter() - t0) / len(hands)
    return {
        "per_hand_us_median": 1e6 * float(np.median(single)),
        "per_hand_us_p99": 1e6 * float(np.percentile(single, 99)),
        "batched_per_hand_us": 1e6 * batch,
    }


def _mediapipe(fixtures: Path, skip: bool) -> dict[str, Any]:
    if skip:
        return {"available": False, "reason": "skipped (--no-mediapipe)"}
    try:
        result: dict[str, Any] = measure_mediapipe(fixtures / "video" / "asl_hand.25fps.mp4")
    except SwarmPaintError as exc:
        return {"available": False, "reason": str(exc)}
    return result


def _real_figures(args: argparse.Namespace) -> tuple[dict[str, Any], dict[str, Any]]:
    """Leave-one-source-out on the real corpus, and the streams of its unseen sources."""
    folder = Path(args.real) if args.real else default_real_hands_dir()
    if args.no_loso or not folder.is_dir():
        why = "skipped (--no-loso)" if args.no_loso else f"no real hand corpus at {folder}"
        return {"available": False, "reason": why}, {"available": False, "reason": why}
    real = load_real_hands(folder)
    given = {
        "epochs": args.epochs,
        "synthetic_per_class": args.synthetic,
        "seed": args.seed,
        "members": args.members,
    }
    recipe = replace(Recipe(), **{k: v for k, v in given.items() if v is not None})
    loso = leave_one_source_out(
        real, recipe, args.jobs, lambda done, name: log.info("fold %d: %s", done, name)
    )
    cfg = Config()
    figures = summary(loso, cfg.gestures.min_confidence)
    suggested = choose_threshold(loso, args.max_none_accepted)
    figures["suggested_threshold"] = suggested
    figures["max_none_accepted"] = args.max_none_accepted
    figures["threshold_left_out"] = threshold_left_out(loso, args.max_none_accepted)
    figures["seed"] = recipe.seed
    figures["members"] = recipe.members
    figures["calibrated"] = calibrated(loso, cfg.gestures.min_confidence)
    sources = _stream_sources(loso)
    if suggested is not None and suggested != cfg.gestures.min_confidence:
        figures["at_suggested"] = _at_threshold(loso, sources, cfg, suggested)
    return figures, _streams(sources, loso.real.sources, cfg)


def _at_threshold(
    loso: LosoResult, sources: list[fc.Source], cfg: Config, threshold: float
) -> dict[str, Any]:
    """The headline figures had ``gestures.min_confidence`` been ``threshold``: the same folds
    and streams, scored again."""
    s = summary(loso, threshold)
    streams = fc.stream_figures(sources, cfg.replace("gestures", min_confidence=threshold))
    return {
        "threshold": threshold,
        **{k: s[k] for k in ("mean_accuracy", "worst_accuracy", "worst_source")},
        "pooled_accuracy": s["pooled"]["accuracy"],
        "none_accepted_rate": s["pooled"]["none_accepted_rate"],
        "recall": s["pooled"]["recall"],
        "false_commands": streams.false_commands,
        "missed": streams.missed,
    }


def _stream_sources(loso: LosoResult) -> list[fc.Source]:
    """Every source's hands, classified by its fold's model; each stream hand is classified once
    however often the streams are replayed (another smoothing or threshold, same seed)."""
    seen: dict[tuple[int, bytes], npt.NDArray[np.float64]] = {}
    sources: list[fc.Source] = []
    for i, model in enumerate(loso.models):
        hands = loso.real.source(i)

        def classify(lm: npt.NDArray[np.float64], m: GestureClassifier = model, i: int = i) -> Any:
            key = (i, hashlib.sha1(np.ascontiguousarray(lm).tobytes()).digest())
            if key not in seen:
                seen[key] = m.probabilities(features(lm))
            return seen[key]

        sources.append((classify, hands.landmarks, hands.labels))
    return sources


def _streams(sources: list[fc.Source], names: Sequence[str], cfg: Config) -> dict[str, Any]:
    """False and missed commands in the streams of every source (named ``names``); then the
    same streams with each smoothing of :data:`SMOOTHING_SWEEP_S`."""
    main = fc.stream_figures(sources, cfg)
    figures = _stream_row(main, cfg)
    figures["false_by_source"] = {
        name: n for name, n in zip(names, main.false_by_source, strict=True) if n
    }
    figures["smoothing_sweep"] = []
    for smoothing_s in SMOOTHING_SWEEP_S:
        smoothed = cfg.replace("gestures", smoothing_s=smoothing_s)
        row = _stream_row(fc.stream_figures(sources, smoothed), smoothed)
        figures["smoothing_sweep"].append({"smoothing_s": smoothing_s, **row})
    return figures


def _stream_row(figures: fc.StreamFigures, cfg: Config) -> dict[str, Any]:
    return {
        "none_minutes": figures.none_minutes,
        "false_commands": figures.false_commands,
        "false_per_minute": figures.false_per_minute,
        "held_streams": figures.held_streams,
        "missed": figures.missed,
        "wrong_in_held": figures.wrong_in_held,
        "switch_delay_s": fc.switch_delay_s(cfg),
    }


def run(args: argparse.Namespace) -> dict[str, Any]:
    """Measure every figure; parts whose data is missing say why instead."""
    model = load_default() if args.model is None else GestureClassifier.load(args.model)
    synthetic = training.synthetic_hands(args.n, training.TEST_SEED)
    # classified once, scored at the model's threshold and, below, at the suggested one
    synthetic_p = model.probabilities(features(synthetic.landmarks))
    held_out = training.metrics(synthetic.labels, predict(synthetic_p, model.min_confidence))
    result: dict[str, Any] = {
        "model": args.model or "shipped",
        "networks": len(model.networks_),
        "heldout_synthetic": {
            "n": held_out["n"],
            "accuracy": held_out["accuracy"],
            "none_accepted_rate": held_out["none_accepted_rate"],
            "recall": held_out["recall"],
        },
        "cost": _cost_us(model),
    }
    result["loso"], result["streams"] = _real_figures(args)
    if "at_suggested" in result["loso"]:
        at = result["loso"]["at_suggested"]
        at["heldout_synthetic_accuracy"] = training.metrics(
            synthetic.labels, predict(synthetic_p, at["threshold"])
        )["accuracy"]
    fixtures = Path(args.fixtures) if args.fixtures else default_fixtures_dir()
    if not (fixtures / "landmarks").is_dir():
        result["real"] = {"available": False, "reason": f"no fixtures at {fixtures}"}
        return result
    result["real"] = _fixture_figures(model, fixtures)
    try:
        result["photos"] = _photo_figures(model, fixtures)
    except SwarmPaintError as exc:
        result["photos"] = {"available": False, "reason": str(exc)}
    result["mediapipe"] = _mediapipe(fixtures, args.no_mediapipe)
    return result


def _suggestion(loso: dict[str, Any]) -> str:
    target = f"real none accepted <= {100 * loso['max_none_accepted']:.1f} %"
    left = loso["threshold_left_out"]
    carried = (
        f"  that threshold chosen on the other sources alone ({min(left['thresholds']):.2f}-"
        f"{max(left['thresholds']):.2f}), each source scored at its own: mean source "
        f"{100 * left['mean_accuracy']:.2f} %, worst {100 * left['worst_accuracy']:.2f} %, "
        f"none accepted {100 * left['none_accepted_rate']:.2f} %"
    )
    if loso["suggested_threshold"] is None:
        return f"  no threshold up to 0.95 keeps {target}\n{carried}"
    lines = [f"  lowest threshold with {target}: {loso['suggested_threshold']:.2f}"]
    at = loso.get("at_suggested")
    if at is not None:
        synthetic = at.get("heldout_synthetic_accuracy")
        lines[0] += "; scored at it:"
        lines += [
            f"    mean source {100 * at['mean_accuracy']:.2f} %, worst "
            f"{100 * at['worst_accuracy']:.2f} % ({at['worst_source']}), pooled "
            f"{100 * at['pooled_accuracy']:.2f} %, none accepted "
            f"{100 * at['none_accepted_rate']:.2f} %; streams: {at['false_commands']} false "
            f"commands, {at['missed']} missed"
            + ("" if synthetic is None else f"; held-out synthetic people {100 * synthetic:.2f} %"),
            f"    recall % (pooled): {recall_text(at['recall'])}",
        ]
    return "\n".join([*lines, carried])


def _real_lines(loso: dict[str, Any], streams: dict[str, Any]) -> list[str]:
    if loso.get("available") is False:
        return [f"real people never seen: not measured ({loso['reason']})"]
    return [
        format_summary(loso),
        _suggestion(loso),
        format_calibrated(loso["calibrated"]),
        f"streams of unseen sources: {streams['false_commands']} false commands in "
        f"{streams['none_minutes']:.1f} min of real none hands with transitions "
        f"({streams['false_per_minute']:.2f}/min); held gestures: {streams['missed']} of "
        f"{streams['held_streams']} missed, {streams['wrong_in_held']} other commands fired; "
        f"a clean switch is stable after {streams['switch_delay_s']:.2f} s",
        "  false commands by source: "
        + (", ".join(f"{k} {v}" for k, v in streams["false_by_source"].items()) or "none"),
        "  the same streams by gestures.smoothing_s: "
        + "; ".join(
            f"{r['smoothing_s']:.2f} s: {r['false_commands']} false, {r['missed']} missed, "
            f"switch {r['switch_delay_s']:.2f} s"
            for r in streams["smoothing_sweep"]
        ),
    ]


def format_text(result: dict[str, Any]) -> str:
    """The figures as a short report."""
    h = result["heldout_synthetic"]
    lines = [
        f"model: {result['model']} ({result['networks']} network(s), probabilities averaged)",
        f"held-out synthetic people: {100 * h['accuracy']:.2f} % of {h['n']} hands; "
        f"none accepted as a command {100 * h['none_accepted_rate']:.2f} %",
        f"features + classifier: {result['cost']['per_hand_us_median']:.0f} us per hand, "
        f"p99 {result['cost']['per_hand_us_p99']:.0f} us "
        f"({result['cost']['batched_per_hand_us']:.1f} us batched)",
        *_real_lines(result["loso"], result["streams"]),
    ]
    real = result["real"]
    if real.get("available") is False:
        return "\n".join([*lines, f"real data: not measured ({real['reason']})"])
    lines.append(f"MediaPipe golden landmarks: {100 * real['golden_accuracy']:.0f} % correct")
    lines += [
        f"  {r['file']:46} {r['expected']:10} -> {r['predicted']}" for r in real["golden_landmarks"]
    ]
    lines.append(f"hands.jpg expected keypoints: {', '.join(real['hands_jpg_keypoints'])}")
    lines.append(
        f"ASL video ({real['asl_video_frames']} frames): "
        f"{100 * real['asl_video_command_rate']:.1f} % classified as a command; "
        f"{real['asl_video_gestures']}; false commands after the stabilizer and holds: "
        f"{real['asl_video_false_commands']} in {real['asl_video_s']:.0f} s"
    )
    photos = result["photos"]
    if photos.get("available") is False:
        lines.append(f"photos through MediaPipe: not measured ({photos['reason']})")
    else:
        for name, p in photos.items():
            lines.append(
                f"  photo {name:32} {p['expected']:10} -> {p['predicted']} {p['confidence']}"
            )
    lines.append(format_mediapipe(result["mediapipe"]))
    return "\n".join(lines)
