"""Training data, training and evaluation of the gesture classifier (paper III.B, IV).

Synthetic hands of :mod:`swarmpaint.gestures.synthetic` (a population of people for training, a
disjoint population for the held-out split) plus any landmark CSVs a user recorded. Half of the
synthetic hands enter the features in pixels, half in normalized image coordinates of their
(often non-square) image, because CSV files and recordings may hold either.
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from swarmpaint.config import GestureConfig
from swarmpaint.errors import InputDataError
from swarmpaint.files import atomic_write, write_text
from swarmpaint.gestures.classifier import GestureClassifier
from swarmpaint.gestures.features import canonical_frame, features
from swarmpaint.gestures.synthetic import SyntheticHand
from swarmpaint.gestures.types import GESTURES, Gesture

log = logging.getLogger(__name__)

FloatArray = npt.NDArray[np.float64]

TRAIN_SEED = 1
TEST_SEED = 1_000_003
"""Seeds of the training and the held-out populations (different people)."""


@dataclass(frozen=True)
class LabelledHands:
    """Landmarks (m, 21, k) with gesture names (m,) and, for synthetic ones, person ids (m,).

    ``conventions`` (m,), where given, names the hands whose label is a convention of the
    gesture table rather than the recorder's own class (``ily``: I love you, labelled none;
    ``three_tim``: thumb + index + middle, labelled three); empty for all others. In a
    calibration's recording it names the way each hand shows its gesture
    (:data:`swarmpaint.gestures.calibration.WAYS`)."""

    landmarks: FloatArray
    labels: npt.NDArray[np.str_]
    person: npt.NDArray[np.intp]
    conventions: npt.NDArray[np.str_] | None = None

    def take(self, rows: npt.NDArray[Any]) -> LabelledHands:
        """The hands selected by ``rows`` (a boolean mask or indices)."""
        kept = None if self.conventions is None else self.conventions[rows]
        return LabelledHands(self.landmarks[rows], self.labels[rows], self.person[rows], kept)

    def named_conventions(self) -> npt.NDArray[np.str_]:
        """``conventions``, or ``""`` for every hand where none are given."""
        if self.conventions is None:
            return np.full(len(self.labels), "")
        return self.conventions


def synthetic_hands(
    n_per_class: int,
    seed: int = TRAIN_SEED,
    n_people: int = 64,
    pixel_share: float = 0.5,
    none_factor: float = 1.0,
    draw: int = 0,
) -> LabelledHands:
    """``n_per_class`` synthetic hands of every gesture from ``n_people`` people of ``seed``.

    A ``pixel_share`` of them is in pixels (isotropic), the rest in normalized image units.
    ``none`` gets ``none_factor`` times as many hands (it is many poses, not one). ``draw``
    numbers independent samples of the same people (0 is the one the held-out split uses).
    """
    gen = SyntheticHand(n_people=n_people, seed=seed)
    rng = np.random.default_rng(seed + 17 if draw == 0 else (seed, 17, draw))
    parts, labels, people = [], [], []
    for g in GESTURES:
        n = round(n_per_class * none_factor) if g is Gesture.NONE else n_per_class
        lm, person, size_px = gen.sample_people(g, rng, n)
        in_px = rng.uniform(size=n) < pixel_share
        scale = np.c_[size_px, size_px[:, :1]][:, None, :]
        parts.append(np.where(in_px[:, None, None], lm * scale, lm))
        labels += [g.value] * n
        people.append(person)
    return LabelledHands(np.concatenate(parts), np.array(labels), np.concatenate(people))


def merge(*sets: LabelledHands) -> LabelledHands:
    """One set of several (x, y only when any of them lacks z; hands of a set without
    conventions get none, ``""``, when another set has them)."""
    k = min(s.landmarks.shape[2] for s in sets)
    conventions = None
    if any(s.conventions is not None for s in sets):
        conventions = np.concatenate([s.named_conventions() for s in sets])
    return LabelledHands(
        np.concatenate([s.landmarks[..., :k] for s in sets]),
        np.concatenate([s.labels for s in sets]),
        np.concatenate([s.person for s in sets]),
        conventions,
    )


def train(
    data: LabelledHands,
    model: GestureClassifier | None = None,
    progress: Callable[[int, float], None] | None = None,
    refresh: Callable[[int], LabelledHands | None] | None = None,
) -> GestureClassifier:
    """Fit ``model`` (default hyper-parameters when None) on ``data``.

    ``refresh(epoch)`` may return a new set to train on from that epoch on (see
    :func:`fresh_synthetic`); ``None`` keeps the current one.
    """
    model = model or GestureClassifier()
    X = features(data.landmarks)
    log.info("training on %d hands, %d features", X.shape[0], X.shape[1])

    def refresh_features(epoch: int) -> tuple[FloatArray, npt.NDArray[np.str_]] | None:
        new = refresh(epoch) if refresh is not None else None
        return None if new is None else (features(new.landmarks), new.labels)

    return model.fit(X, data.labels, progress=progress, refresh=refresh_features)


def fresh_synthetic(
    epochs: int,
    rounds: int,
    make: Callable[[int], LabelledHands],
) -> Callable[[int], LabelledHands | None]:
    """A ``refresh`` for :func:`train`: ``make(k)`` (draw ``k`` = 1 .. rounds-1) at the start of
    each of ``rounds`` equal parts of ``epochs``, so the network sees ``rounds`` independent
    samples instead of memorizing one."""
    starts = {round(k * epochs / rounds): k for k in range(1, max(rounds, 1))}

    def refresh(epoch: int) -> LabelledHands | None:
        k = starts.get(epoch)
        return None if k is None else make(k)

    return refresh


MAX_ROLL_RAD = np.radians(20.0)
MAX_LOG_ASPECT = 0.58
"""Augmentation of real hands: in-plane roll up to 20 degrees, and x stretched against y by up to
a factor e^0.58 = 1.79 either way (normalized coordinates of a 16:9 image squeeze x by 0.56)."""
JITTER = 0.01
"""Gaussian landmark noise of augmented hands, relative to the hand's extent."""
THUMB_OUT = 0.6
THUMB_IN = 0.3
"""Thumb tip across the palm frame (palm units, + towards the thumb side): beyond ``THUMB_OUT``
the thumb is out, below ``THUMB_IN`` it is folded."""


def augment(
    landmarks: npt.ArrayLike,
    rng: np.random.Generator,
    max_roll_rad: float = MAX_ROLL_RAD,
    max_log_aspect: float = MAX_LOG_ASPECT,
    jitter: float = JITTER,
) -> FloatArray:
    """Real hands (m, 21, 2|3) as another camera would show them, (m, 21, 2): stretched along
    x by another image aspect, rolled in the image plane about the wrist, and jittered."""
    xy = np.asarray(landmarks, float)[..., :2]
    xy = xy - xy[:, :1]
    m = len(xy)
    roll = rng.uniform(-max_roll_rad, max_roll_rad, m)[:, None]
    stretch = np.exp(rng.uniform(-max_log_aspect, max_log_aspect, m))[:, None]
    x, y = xy[..., 0] * stretch, xy[..., 1]
    c, s = np.cos(roll), np.sin(roll)
    out = np.stack([c * x - s * y, s * x + c * y], -1)
    extent = np.abs(out).max(axis=(1, 2))
    return np.asarray(out + rng.normal(0.0, jitter, out.shape) * extent[:, None, None])


THUMB_SWAPS: tuple[tuple[str, str, str, tuple[float, float]], ...] = (
    (Gesture.ROCK.value, "", Gesture.NONE.value, (0.5, 1.0)),
    (Gesture.NONE.value, "ily", Gesture.ROCK.value, (-0.2, 0.3)),
    (Gesture.FOUR.value, "", Gesture.FIVE.value, (0.7, 1.0)),
    (Gesture.FIVE.value, "", Gesture.FOUR.value, (-0.2, 0.25)),
    (Gesture.TWO.value, "", Gesture.THREE.value, (0.75, 1.05)),
    (Gesture.THREE.value, "three_tim", Gesture.TWO.value, (-0.2, 0.3)),
)
"""Real hands made into the gesture that differs from them by the thumb alone: (label,
convention, new label, range of the thumb tip across the palm frame, in palm units towards the
thumb side). Horns with the thumb out are "I love you" (none), four with the thumb out is five,
two with the thumb out is three (thumb + index + middle), and each the other way back. The
ranges keep clear of :data:`THUMB_OUT` and :data:`THUMB_IN`, but for horns: real horns keep the
thumb within 0.45 palm units (95 % of them), and "I love you" hands of people never seen were
read as rock from 0.55 up, so their copies start at 0.5."""


def thumb_swap(landmarks: npt.ArrayLike, thumb_x: npt.ArrayLike) -> FloatArray:
    """Hands (m, 21, 2|3) with the thumb (landmarks 2-4) turned rigidly about its base (1) until
    its tip lies at ``thumb_x`` (m,) across the palm frame (as far as the thumb reaches), (m, 21, 2)
    in the hands' own image orientation."""
    xy = np.asarray(landmarks, float)[..., :2]
    xy = xy - xy[:, :1]
    local, up, mirror = canonical_frame(xy)
    base, tip = local[:, 1], local[:, 4]
    reach = np.maximum(np.linalg.norm(tip - base, axis=-1), 1e-12)  # a tip on its base stays
    start = np.arctan2(tip[:, 1] - base[:, 1], tip[:, 0] - base[:, 0])
    turn = np.arccos(np.clip((np.asarray(thumb_x, float) - base[:, 0]) / reach, -1.0, 1.0))
    # of the two angles that put the tip there, the one nearer where the thumb is
    delta = [np.angle(np.exp(1j * (sign * turn - start))) for sign in (1.0, -1.0)]
    rot = np.where(np.abs(delta[0]) <= np.abs(delta[1]), delta[0], delta[1])[:, None]
    c, s = np.cos(rot), np.sin(rot)
    d = local[:, 2:5] - base[:, None]
    local = local.copy()
    local[:, 2:5] = base[:, None] + np.stack(
        [c * d[..., 0] - s * d[..., 1], s * d[..., 0] + c * d[..., 1]], -1
    )
    side = np.stack([-up[:, 1], up[:, 0]], -1)
    return np.asarray(
        (local[..., :1] * mirror[:, None, None]) * side[:, None] + local[..., 1:] * up[:, None]
    )


def _thumb_swaps(real: LabelledHands, rng: np.random.Generator, copies: int) -> list[LabelledHands]:
    """``copies`` augmented, then thumb-swapped copies (:data:`THUMB_SWAPS`) of every real hand
    they apply to; copies whose thumb is too short to reach the swap's range are left out."""
    conventions = real.named_conventions()
    out = []
    for label, convention, new, (lo, hi) in THUMB_SWAPS:
        rows = np.flatnonzero((real.labels == label) & (conventions == convention))
        for _ in range(copies if len(rows) else 0):
            moved = thumb_swap(augment(real.landmarks[rows], rng), rng.uniform(lo, hi, len(rows)))
            thumb_x = canonical_frame(moved)[0][:, 4, 0]
            there = (thumb_x >= lo - 1e-9) & (thumb_x <= hi + 1e-9)
            out.append(
                LabelledHands(moved[there], np.full(there.sum(), new), real.person[rows][there])
            )
    return out


def thumb_contradicts(
    landmarks: npt.ArrayLike, labels: npt.NDArray[np.str_]
) -> npt.NDArray[np.bool_]:
    """Hands whose thumb contradicts their label (SwarmPaint's gesture table): two, four and
    rock with the thumb out (thumb + index + middle is three, thumb + index + little is "I love
    you", none), five with the thumb folded (four)."""
    if len(labels) == 0:
        return np.zeros(0, dtype=bool)
    thumb_x = canonical_frame(np.asarray(landmarks, float)[..., :2])[0][:, 4, 0]
    thumb_in = [Gesture.TWO.value, Gesture.FOUR.value, Gesture.ROCK.value]
    return np.asarray(
        (np.isin(labels, thumb_in) & (thumb_x > THUMB_OUT))
        | ((labels == Gesture.FIVE.value) & (thumb_x < THUMB_IN))
    )


def screen(data: LabelledHands) -> LabelledHands:
    """The hands whose thumb does not contradict their label (:func:`thumb_contradicts`).

    Real recordings label whole bursts, and people hold the thumb loosely; trained on as they
    are, such rows teach the network that the thumb does not matter."""
    return data.take(~thumb_contradicts(data.landmarks, data.labels))


@dataclass(frozen=True)
class Recipe:
    """How a gesture model is trained: synthetic hands, real hands (screened and augmented), and
    the network. The shipped model is this recipe with ``members`` networks; leave-one-source-out
    validation (:mod:`swarmpaint.experiments.loso`) trains it with one."""

    synthetic_per_class: int = 1500
    synthetic_people: int = 64
    none_factor: float = 3.0
    """Synthetic ``none`` hands relative to each command gesture (it is many poses, not one)."""
    rounds: int = 4
    """Fresh synthetic hands and fresh real augmentations drawn over the epochs."""
    real_copies: int = 1
    """Augmented copies of every real hand, besides the hand itself."""
    real_class_min: int = 5000
    """Real classes with fewer hands get extra augmented copies up to about this many (rare
    classes come from few people; without this the network sees mostly the common ones)."""
    real_convention_min: int = 1500
    """Real ``none`` hands of each convention (:attr:`LabelledHands.conventions`: I love you)
    get extra augmented copies up to about this many. They come from two sources, and lost
    among the other ``none`` hands they were read as rock for people the network never saw.
    (Copying thumb + index + middle threes as well cost four 3.6 points of recall.)"""
    thumb_swaps: int = 1
    """Thumb-swapped copies (:data:`THUMB_SWAPS`) of every real hand they apply to."""
    hidden: tuple[int, ...] = (128, 64)
    epochs: int = 20
    alpha: float = 1e-3
    members: int = 1
    seed: int = TRAIN_SEED
    min_confidence: float = GestureConfig().min_confidence


def _recipe_data(recipe: Recipe, seed: int, real: LabelledHands | None, draw: int) -> LabelledHands:
    sets = []
    if recipe.synthetic_per_class:
        sets.append(
            synthetic_hands(
                recipe.synthetic_per_class,
                seed,
                recipe.synthetic_people,
                none_factor=recipe.none_factor,
                draw=draw,
            )
        )
    if real is not None and len(real.labels):
        rng = np.random.default_rng((seed, 29, draw))
        sets.append(LabelledHands(real.landmarks[..., :2], real.labels, real.person))
        for _ in range(recipe.real_copies):
            sets.append(LabelledHands(augment(real.landmarks, rng), real.labels, real.person))
        sets += _rare_copies(real, real.labels, recipe.real_class_min, rng)
        sets += _thumb_swaps(real, rng, recipe.thumb_swaps)
        if real.conventions is not None:
            named = (real.conventions != "") & (real.labels == Gesture.NONE.value)
            sets += _rare_copies(real, real.conventions, recipe.real_convention_min, rng, named)
    if not sets:
        raise InputDataError("nothing to train on: give real or user hands, or synthetic hands")
    return merge(*sets)


def _rare_copies(
    real: LabelledHands,
    groups: npt.NDArray[np.str_],
    group_min: int,
    rng: np.random.Generator,
    among: npt.NDArray[np.bool_] | None = None,
) -> list[LabelledHands]:
    """Augmented copies of the hands of every group (``groups``: a name per hand, e.g. its
    label) with fewer than ``group_min`` hands; only the hands ``among`` when given."""
    out = []
    within = np.ones(len(groups), dtype=bool) if among is None else among
    for name in sorted(set(groups[within].tolist())):
        rows = np.flatnonzero((groups == name) & within)
        extra = group_min - len(rows)
        if extra > 0 and len(rows):
            pick = rows[rng.integers(len(rows), size=extra)]
            out.append(
                LabelledHands(
                    augment(real.landmarks[pick], rng), real.labels[pick], real.person[pick]
                )
            )
    return out


def train_recipe(
    recipe: Recipe,
    real: LabelledHands | None = None,
    progress: Callable[[int, int, float], None] | None = None,
) -> GestureClassifier:
    """Train ``recipe.members`` networks (member k: synthetic people and initialization of seed
    ``recipe.seed + k``) on synthetic hands plus ``real`` (screened, then augmented); one model.

    ``progress(member, epoch, loss)`` is called after every epoch.
    """
    real = screen(real) if real is not None else None
    members = []
    for k in range(recipe.members):
        seed = recipe.seed + k

        def draw(d: int, seed: int = seed) -> LabelledHands:
            return _recipe_data(recipe, seed, real, d)

        model = GestureClassifier(
            hidden_layer_sizes=recipe.hidden,
            alpha=recipe.alpha,
            max_iter=recipe.epochs,
            min_confidence=recipe.min_confidence,
            random_state=seed,
        )
        refresh = fresh_synthetic(recipe.epochs, recipe.rounds, draw) if recipe.rounds > 1 else None

        def report(epoch: int, loss: float, k: int = k) -> None:
            if progress is not None:
                progress(k, epoch, loss)

        members.append(train(draw(0), model, report, refresh))
    if len(members) == 1:
        return members[0]
    return GestureClassifier.ensemble(members, recipe.min_confidence)


def evaluate(model: GestureClassifier, data: LabelledHands) -> dict[str, Any]:
    """Accuracy, per-class precision/recall, confusion matrix and the ``none`` acceptance rate.

    ``none_accepted_rate`` is the share of true ``none`` hands predicted as a command gesture.
    """
    pred = model.predict(features(data.landmarks))
    return metrics(data.labels, pred)


def metrics(
    truth: Sequence[str] | npt.NDArray[np.str_], pred: npt.NDArray[np.str_]
) -> dict[str, Any]:
    """Scores of predicted against true gesture names."""
    names = [g.value for g in GESTURES]
    t = np.array([names.index(str(Gesture(v))) for v in truth])
    p = np.array([names.index(str(Gesture(v))) for v in pred])
    cm = np.zeros((len(names), len(names)), dtype=int)
    np.add.at(cm, (t, p), 1)
    tp = np.diag(cm).astype(float)
    precision = np.divide(tp, cm.sum(axis=0), out=np.full(len(names), np.nan), where=cm.sum(0) > 0)
    recall = np.divide(tp, cm.sum(axis=1), out=np.full(len(names), np.nan), where=cm.sum(1) > 0)
    none = names.index(Gesture.NONE.value)
    n_none = int(cm[none].sum())
    accepted = float((n_none - cm[none, none]) / n_none) if n_none else None
    return {
        "n": len(t),
        "accuracy": float(tp.sum() / max(len(t), 1)),
        "classes": names,
        "precision": {n: _num(v) for n, v in zip(names, precision, strict=True)},
        "recall": {n: _num(v) for n, v in zip(names, recall, strict=True)},
        "confusion": cm.tolist(),
        "none_accepted_rate": accepted,
    }


def _num(v: float) -> float | None:
    return None if np.isnan(v) else float(v)


def _pct(v: float | None) -> str:
    return "-" if v is None else f"{100 * v:.2f}%"


def confusion_text(result: dict[str, Any]) -> str:
    """The confusion matrix (rows: truth, columns: prediction) as aligned text."""
    names = result["classes"]
    short = [n[:6] for n in names]
    lines = ["truth \\ predicted".ljust(18) + " ".join(f"{s:>6}" for s in short)]
    for name, row in zip(names, result["confusion"], strict=True):
        lines.append(f"{name:18}" + " ".join(f"{v:6d}" for v in row))
    return "\n".join(lines)


def report_text(result: dict[str, Any], title: str = "gesture classifier") -> str:
    """Accuracy, per-class precision/recall and the confusion matrix as text."""
    lines = [f"{title}: {result['n']} hands, accuracy {100 * result['accuracy']:.2f} %"]
    rate = result["none_accepted_rate"]
    if rate is not None:
        lines.append(f"none hands accepted as a command: {100 * rate:.2f} %")
    lines.append(f"{'class':12} {'precision':>9} {'recall':>9}")
    for name in result["classes"]:
        p, r = result["precision"][name], result["recall"][name]
        lines.append(f"{name:12} {_pct(p):>9} {_pct(r):>9}")
    return "\n".join([*lines, "", confusion_text(result)])


def write_report(out_dir: str | Path, result: dict[str, Any], title: str) -> list[Path]:
    """``report.txt``, ``report.json`` and ``confusion.png`` in ``out_dir``; returns the paths."""
    import json

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = [out / "report.txt", out / "report.json", out / "confusion.png"]
    write_text(paths[0], report_text(result, title) + "\n", "training report")
    write_text(paths[1], json.dumps(result, indent=2), "training report")
    cm = np.array(result["confusion"], float)
    norm = cm / np.maximum(cm.sum(axis=1, keepdims=True), 1)
    fig, ax = plt.subplots(figsize=(7, 6))
    ax.imshow(norm, cmap="Blues", vmin=0, vmax=1)
    for (i, j), v in np.ndenumerate(cm):
        ax.text(
            j,
            i,
            f"{int(v)}",
            ha="center",
            va="center",
            fontsize=7,
            color="white" if norm[i, j] > 0.5 else "black",
        )
    ax.set_xticks(range(len(cm)), result["classes"], rotation=45, ha="right")
    ax.set_yticks(range(len(cm)), result["classes"])
    ax.set_xlabel("predicted")
    ax.set_ylabel("true")
    ax.set_title(f"{title}: accuracy {100 * result['accuracy']:.2f} %")
    fig.tight_layout()
    with atomic_write(paths[2], "wb", "confusion plot") as fh:
        fig.savefig(fh, dpi=120, format="png")
    plt.close(fig)
    return paths
