"""``swarmpaint gestures record|train|eval|classify``: gesture data tools (paper III.B, issue 3).

- ``record``: webcam capture of labelled hands into a landmark CSV (keys pick the label);
- ``train``: train the MLP (or an ensemble of MLPs) on synthetic hands plus CSVs, write the
  model and a report;
- ``combine``: one ensemble model of several trained model files;
- ``eval``: score a model on labelled CSVs;
- ``classify``: hands, landmarks and gestures in one image.

numpy, the classifier, OpenCV and MediaPipe are imported by the function that runs each tool, so
building the parser (``swarmpaint --help``) loads none of them.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import TYPE_CHECKING, Any

from swarmpaint.config import GestureConfig, cli_type, number_type
from swarmpaint.errors import DeviceError, InputDataError, OutputError
from swarmpaint.files import check_output_dir, check_output_file
from swarmpaint.gestures.types import GESTURES, Gesture
from swarmpaint.signals import signals_deferred

if TYPE_CHECKING:
    from swarmpaint.gestures import training
    from swarmpaint.gestures.classifier import GestureClassifier

WEIGHT_DTYPE_NAMES = ("float16", "float32")
"""Choices of ``--weights-dtype``: the keys of :data:`swarmpaint.gestures.classifier.WEIGHT_DTYPES`
(named here so that the parser needs no numpy)."""

MAX_HIDDEN_LAYERS = 7
"""Most hidden layers ``--hidden`` takes: a model holds at most eight weight layers
(:data:`swarmpaint.gestures.classifier.MAX_LAYERS`, the output layer included)."""
MAX_HIDDEN_UNITS = 4096
"""Largest hidden layer ``--hidden`` takes (128 and 64 are shipped; 10^5 asked for 75 GiB)."""
MAX_TEST_PER_CLASS = 10_000
"""Most held-out synthetic hands per gesture (``--test``): scoring takes about 0.1 MB for each
(2.1 GB at 20 000), so 10 000 need about 1 GB."""
SHIPPED_MEMBERS = 3
"""Networks in the shipped model's ensemble (``train --members``)."""
RECIPE_DEFAULTS: dict[str, Any] = {
    "synthetic_per_class": 1500,
    "synthetic_people": 64,
    "rounds": 4,
    "none_factor": 3.0,
    "real_copies": 1,
    "real_class_min": 5000,
    "thumb_swaps": 1,
    "epochs": 20,
    "alpha": 1e-3,
    "hidden": (128, 64),
    "seed": 1,
}
"""The defaults of :class:`swarmpaint.gestures.training.Recipe`, named for the help texts (so
that the parser needs no numpy)."""

KEYS: dict[str, Gesture] = {
    "1": Gesture.ONE,
    "2": Gesture.TWO,
    "3": Gesture.THREE,
    "4": Gesture.FOUR,
    "5": Gesture.FIVE,
    "o": Gesture.OKAY,
    "r": Gesture.ROCK,
    "t": Gesture.THUMBS_UP,
    "n": Gesture.NONE,
}
"""Keys of ``gestures record``: each press saves the current hand under that label."""


def register(sub: Any) -> None:
    """Add ``gestures`` and its five sub-commands."""
    parser = sub.add_parser("gestures", help="record, train, evaluate and try the gesture model")
    tools = parser.add_subparsers(dest="tool", metavar="TOOL", required=True)
    _add_record(tools)
    _add_train(tools)
    _add_combine(tools)
    _add_eval(tools)
    _add_classify(tools)


def _model_arg(p: argparse.ArgumentParser) -> None:
    p.add_argument("--model", metavar="FILE", help="gesture model (.npz); default: the shipped one")


def _load_model(path: str | None) -> GestureClassifier:
    from swarmpaint.gestures.classifier import GestureClassifier, load_default

    return load_default() if path is None else GestureClassifier.load(path)


def _add_record(tools: Any) -> None:
    keys = ", ".join(f"{k}={g.value}" for k, g in KEYS.items())
    p = tools.add_parser(
        "record",
        help="capture labelled hands from a webcam into a CSV",
        description=f"Webcam capture; keys pick the label ({keys}); q or Esc quits.",
    )
    p.add_argument("--out", required=True, metavar="CSV", help="CSV to append to")
    p.add_argument("--camera", type=number_type(int, 0, 255), default=0, help="OpenCV camera index")
    p.add_argument("--hand-model", metavar="FILE", help="MediaPipe hand model (.task)")
    p.add_argument("--no-mirror", action="store_true", help="do not flip the view (selfie)")
    p.set_defaults(func=_record)


def _record(args: argparse.Namespace) -> int:
    import cv2

    from swarmpaint.gestures import csvio
    from swarmpaint.perception.landmarker import HandTracker
    from swarmpaint.perception.sources import CameraSource

    out = check_output_file(args.out, "landmark CSV")
    counts = _existing_counts(out)
    try:
        with (
            CameraSource(args.camera) as camera,
            HandTracker(args.hand_model, mirror=not args.no_mirror, max_hands=1) as tracker,
        ):
            for t_s, image in camera:
                frame = tracker.detect(image, t_s)
                view = cv2.flip(image, 1) if not args.no_mirror else image.copy()
                _draw_counts(cv2, view, counts, bool(frame.hands))
                cv2.imshow("swarmpaint gestures record", view)
                key = cv2.waitKey(1) & 0xFF
                if key in (ord("q"), 27):
                    break
                label = KEYS.get(chr(key)) if key < 256 else None
                if label is not None and frame.hands:
                    csvio.write_csv(out, frame.hands[0].landmarks_norm[None], [label], append=True)
                    counts[label] += 1
    except cv2.error as exc:
        raise DeviceError(f"cannot show the capture window (no display?): {exc}") from exc
    finally:
        cv2.destroyAllWindows()
    print(f"{out}: " + ", ".join(f"{g.value} {n}" for g, n in counts.items()))
    return 0


def _existing_counts(path: Path) -> dict[Gesture, int]:
    from swarmpaint.gestures import csvio

    counts = dict.fromkeys(GESTURES, 0)
    if path.is_file() and path.stat().st_size > 0:
        for label in csvio.read_csv(path)[1]:
            counts[label] += 1
    return counts


def _draw_counts(cv2: Any, view: Any, counts: dict[Gesture, int], hand: bool) -> None:
    keys = {g: k for k, g in KEYS.items()}
    for i, (g, n) in enumerate(counts.items()):
        text = f"[{keys[g]}] {g.value}: {n}"
        cv2.putText(view, text, (10, 24 + 22 * i), cv2.FONT_HERSHEY_SIMPLEX, 0.6, (0, 255, 0), 2)
    status = "hand found" if hand else "no hand"
    cv2.putText(
        view, status, (10, view.shape[0] - 12), cv2.FONT_HERSHEY_SIMPLEX, 0.6, (0, 200, 255), 2
    )


def _add_train(tools: Any) -> None:
    p = tools.add_parser(
        "train",
        help="train the gesture model on real hands, synthetic hands and CSVs",
        description="Without options other than --real, this rebuilds the shipped model "
        "(the default recipe, fixed seeds).",
    )
    p.add_argument("--real", metavar="DIR", help="real hand corpus: one landmark CSV per source")
    p.add_argument("--data", nargs="*", default=[], metavar="CSV", help="labelled landmark CSVs")
    counts = {"type": number_type(int, 0, 1_000_000), "metavar": "N"}
    p.add_argument(
        "--synthetic",
        **counts,
        help=f"synthetic hands per gesture (default {RECIPE_DEFAULTS['synthetic_per_class']})",
    )
    p.add_argument(
        "--people",
        type=number_type(int, 1, 100_000),
        help=f"synthetic people (default {RECIPE_DEFAULTS['synthetic_people']})",
    )
    p.add_argument(
        "--rounds",
        type=number_type(int, 1, 10_000),
        help="fresh synthetic hands and real augmentations drawn over the epochs "
        f"(default {RECIPE_DEFAULTS['rounds']})",
    )
    p.add_argument(
        "--none-factor",
        type=number_type(float, 0.01, 100.0),
        help="synthetic 'none' hands relative to each command gesture "
        f"(default {RECIPE_DEFAULTS['none_factor']})",
    )
    p.add_argument(
        "--real-copies",
        **counts,
        help=f"augmented copies of every real and CSV hand (default {RECIPE_DEFAULTS['real_copies']})",
    )
    p.add_argument(
        "--real-class-min",
        **counts,
        help="real classes with fewer hands get augmented copies up to about N "
        f"(default {RECIPE_DEFAULTS['real_class_min']})",
    )
    p.add_argument(
        "--thumb-swaps",
        **counts,
        help="copies of every real hand that differs from another gesture by the thumb alone "
        "(horns, four, five, two, thumb-out three) with the thumb moved and the label changed "
        f"(default {RECIPE_DEFAULTS['thumb_swaps']})",
    )
    p.add_argument(
        "--epochs", type=number_type(int, 1, 100_000), help=f"default {RECIPE_DEFAULTS['epochs']}"
    )
    p.add_argument(
        "--alpha",
        type=number_type(float, 0.0, 10.0),
        help=f"L2 penalty (default {RECIPE_DEFAULTS['alpha']})",
    )
    p.add_argument(
        "--hidden",
        help="hidden layer sizes, comma separated (default "
        f"{','.join(map(str, RECIPE_DEFAULTS['hidden']))})",
    )
    p.add_argument(
        "--seed",
        type=number_type(int, 0, 2**32 - 1),
        help=f"first seed (default {RECIPE_DEFAULTS['seed']})",
    )
    p.add_argument(
        "--members",
        type=number_type(int, 1, 16),
        default=SHIPPED_MEMBERS,
        help="networks of the ensemble; member k uses seed SEED+k "
        f"(default {SHIPPED_MEMBERS}, as shipped)",
    )
    p.add_argument(
        "--test",
        type=number_type(int, 1, MAX_TEST_PER_CLASS),
        default=1000,
        metavar="N",
        help="held-out synthetic hands per gesture",
    )
    _dtype_arg(p)
    p.add_argument(
        "--out", default="gesture_model.npz", metavar="MODEL", help="model file to write"
    )
    p.add_argument("--report", metavar="DIR", help="write report.txt/json and confusion.png here")
    p.set_defaults(func=_train)


def _dtype_arg(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--weights-dtype",
        choices=WEIGHT_DTYPE_NAMES,
        default="float32",
        help="storage type of the weights in the model file (float16: half the size)",
    )


def _user_data(
    paths: list[str],
) -> tuple[list[training.LabelledHands], list[training.LabelledHands]]:
    """Each CSV split in time into training and held-out hands: of every label, the last fifth
    of its rows is held out (rows recorded together are alike, so a split by row would score
    the training frames' neighbours)."""
    import numpy as np

    from swarmpaint.gestures import csvio, training

    train_sets: list[training.LabelledHands] = []
    test_sets: list[training.LabelledHands] = []
    for path in paths:
        hands, labels = csvio.read_csv(path)
        if not labels:
            raise InputDataError(f"{path} holds no hands")
        lab = np.array([g.value for g in labels])
        held = np.zeros(len(lab), bool)
        for name in set(lab.tolist()):
            rows = np.flatnonzero(lab == name)
            if len(rows) > 4:
                held[rows[-(len(rows) // 5) :]] = True
        data = training.LabelledHands(hands, lab, np.full(len(lab), -1))
        for part, sets in ((~held, train_sets), (held, test_sets)):
            if part.any():
                sets.append(data.take(part))
    return train_sets, test_sets


def _recipe(args: argparse.Namespace) -> Any:
    """The default recipe with the flags given."""
    import dataclasses

    from swarmpaint.gestures import training

    flags = {
        "synthetic_per_class": args.synthetic,
        "synthetic_people": args.people,
        "rounds": args.rounds,
        "none_factor": args.none_factor,
        "real_copies": args.real_copies,
        "real_class_min": args.real_class_min,
        "thumb_swaps": args.thumb_swaps,
        "epochs": args.epochs,
        "alpha": args.alpha,
        "seed": args.seed,
        "members": args.members,
    }
    if args.hidden is not None:
        wanted = (
            f"--hidden {args.hidden!r}: expected 1 to {MAX_HIDDEN_LAYERS} layer sizes of 1 to "
            f"{MAX_HIDDEN_UNITS}, like 128,64"
        )
        parts = [v.strip() for v in args.hidden.split(",")]
        if not all(v.isascii() and v.isdigit() for v in parts):  # int() takes "1_0" and "٣"
            raise InputDataError(wanted)
        flags["hidden"] = tuple(int(v) for v in parts)
        sizes = flags["hidden"]
        if not 1 <= len(sizes) <= MAX_HIDDEN_LAYERS or not all(
            1 <= n <= MAX_HIDDEN_UNITS for n in sizes
        ):
            raise InputDataError(wanted)
    given = {k: v for k, v in flags.items() if v is not None}
    return dataclasses.replace(training.Recipe(), **given)


def _train(args: argparse.Namespace) -> int:
    import dataclasses

    from tqdm import tqdm

    from swarmpaint.gestures import training
    from swarmpaint.gestures.classifier import check_model_size
    from swarmpaint.gestures.realdata import load_real_hands

    recipe = _recipe(args)
    check_model_size(recipe.hidden, recipe.members, args.weights_dtype)
    corpus = sorted(Path(args.real).glob("**/*.csv")) if args.real else []
    model_output(args.out, "gesture model", inputs=[*args.data, *corpus])
    if args.report:
        check_output_dir(args.report, "report folder")
    user_train, user_test = _user_data(args.data)
    real = load_real_hands(args.real) if args.real else None
    hands = [s for s in [real.hands if real else None, *user_train] if s is not None]
    if not recipe.synthetic_per_class and not hands:
        raise InputDataError(
            "nothing to train on: give --real DIR, --data CSV or --synthetic N > 0"
        )
    with tqdm(total=recipe.members * recipe.epochs, desc="training", unit="epoch") as bar:

        def progress(member: int, epoch: int, loss: float) -> None:
            bar.set_postfix(network=f"{member + 1}/{recipe.members}", loss=f"{loss:.4f}")
            bar.update(1)

        model = training.train_recipe(recipe, training.merge(*hands) if hands else None, progress)
    held_out = training.synthetic_hands(args.test, training.TEST_SEED, recipe.synthetic_people)
    result = training.evaluate(model, held_out)
    info = {
        "recipe": dataclasses.asdict(recipe),
        "real_sources": list(real.sources) if real else [],
        "user_csv": [Path(p).name for p in args.data],
        "heldout_synthetic_accuracy": result["accuracy"],
    }
    text = training.report_text(result, "held-out synthetic people")
    if user_test:
        user_result = training.evaluate(model, training.merge(*user_test))
        info["heldout_user_accuracy"] = user_result["accuracy"]
        text += "\n\n" + training.report_text(user_result, "held-out last 20 % of the CSV hands")
    with signals_deferred():  # a stop signal waits: the model, its report and its lines agree
        path = model.save(args.out, info, args.weights_dtype)
        if args.report:
            training.write_report(args.report, result, "held-out synthetic people")
        print(text)
        print(f"\nmodel written to {path} ({path.stat().st_size / 1024:.0f} KiB)")
    return 0


def _add_combine(tools: Any) -> None:
    p = tools.add_parser(
        "combine",
        help="one ensemble model averaging the probabilities of several model files",
    )
    p.add_argument("--models", nargs="+", required=True, metavar="MODEL", help="trained models")
    p.add_argument("--out", required=True, metavar="MODEL", help="ensemble model file to write")
    p.add_argument(
        "--test",
        type=number_type(int, 1, MAX_TEST_PER_CLASS),
        default=1000,
        metavar="N",
        help="held-out hands per gesture",
    )
    _dtype_arg(p)
    p.set_defaults(func=_combine)


def _combine(args: argparse.Namespace) -> int:
    from swarmpaint.gestures import training
    from swarmpaint.gestures.classifier import GestureClassifier

    model_output(args.out, "gesture model", inputs=args.models)
    model = GestureClassifier.ensemble([GestureClassifier.load(m) for m in args.models])
    result = training.evaluate(model, training.synthetic_hands(args.test, training.TEST_SEED))
    info = {"combined": [Path(m).name for m in args.models]}
    info["heldout_synthetic_accuracy"] = result["accuracy"]
    with signals_deferred():
        path = model.save(args.out, info, args.weights_dtype)
        print(training.report_text(result, f"ensemble of {len(model.networks_)} networks"))
        print(f"\nmodel written to {path} ({path.stat().st_size / 1024:.0f} KiB)")
    return 0


def model_output(path: str, what: str, inputs: Any) -> Path:
    """``check_output_file`` for a model file, which must be named ``.npz``: a model saved
    under another name (``new.csv`` in the corpus folder) broke the next training."""
    out = check_output_file(path, what, inputs=inputs)
    if out.suffix.lower() != ".npz":
        raise OutputError(f"{what} {path} must be named .npz (it is a NumPy archive)")
    return out


def _add_eval(tools: Any) -> None:
    p = tools.add_parser("eval", help="score a gesture model on labelled CSVs")
    p.add_argument("--data", nargs="+", required=True, metavar="CSV")
    _model_arg(p)
    p.add_argument(
        "--min-confidence",
        type=cli_type("gestures.min_confidence"),
        help="rejection threshold (default: config)",
    )
    p.add_argument("--json", action="store_true", help="print the figures as JSON")
    p.set_defaults(func=_eval)


def _eval(args: argparse.Namespace) -> int:
    import numpy as np

    from swarmpaint.gestures import csvio, training

    model = _load_model(args.model)
    model.min_confidence = (
        GestureConfig().min_confidence if args.min_confidence is None else args.min_confidence
    )
    sets = []
    for path in args.data:
        hands, labels = csvio.read_csv(path)
        lab = np.array([g.value for g in labels])
        sets.append(training.LabelledHands(hands, lab, np.full(len(lab), -1)))
    data = training.merge(*sets)
    if len(data.labels) == 0:
        raise InputDataError("the CSV files hold no hands")
    result = training.evaluate(model, data)
    print(json.dumps(result, indent=2) if args.json else training.report_text(result, "eval"))
    return 0


def _add_classify(tools: Any) -> None:
    p = tools.add_parser("classify", help="find hands in an image and name their gestures")
    p.add_argument("--image", required=True, metavar="FILE")
    _model_arg(p)
    p.add_argument("--hand-model", metavar="FILE", help="MediaPipe hand model (.task)")
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    p.set_defaults(func=_classify)


def _classify(args: argparse.Namespace) -> int:
    from swarmpaint.gestures.images import classify_image

    result = classify_image(args.image, _load_model(args.model), args.hand_model)
    if args.json:
        print(json.dumps(result, indent=2))
        return 0
    print(f"{result['image']}: {len(result['hands'])} hand(s)")
    for i, hand in enumerate(result["hands"]):
        print(f"  hand {i}: {hand['handedness']:5} {hand['gesture']:10} {hand['confidence']:.3f}")
    return 0


__all__ = ["KEYS", "register"]
