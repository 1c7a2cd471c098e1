"""Leave-one-source-out validation of the gesture training recipe on real hands.

Every source of the real corpus (:mod:`swarmpaint.gestures.realdata`) is one person or team with
one webcam. For each source S a model is trained by the shipped recipe
(:func:`swarmpaint.gestures.training.train_recipe`) on everything but S and scores S: the figures
say how the recipe does on a person it never saw. Rows inside a source are correlated bursts, so
no split is ever by row. The rejection threshold of the shipped model is chosen here
(:func:`choose_threshold`), from how often real ``none`` hands of unseen people are accepted.
:func:`calibrated` asks what a one-minute calibration (:mod:`swarmpaint.gestures.calibration`)
adds for each of these people.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from swarmpaint.errors import InputDataError
from swarmpaint.gestures.calibration import MIN_HANDS, WAYS, calibrate
from swarmpaint.gestures.classifier import GestureClassifier
from swarmpaint.gestures.features import features
from swarmpaint.gestures.realdata import RealHands
from swarmpaint.gestures.training import (
    LabelledHands,
    Recipe,
    metrics,
    thumb_contradicts,
    train_recipe,
)
from swarmpaint.gestures.types import GESTURES, Gesture

FloatArray = npt.NDArray[np.float64]
_NONE = GESTURES.index(Gesture.NONE)


@dataclass(frozen=True)
class LosoResult:
    """Probabilities (m, 9) of every real hand by the model that never saw its source."""

    real: RealHands
    probabilities: FloatArray
    models: tuple[GestureClassifier, ...]
    """The model of each fold: ``models[i]`` was trained without source ``i``."""


def _fold(real: RealHands, index: int, recipe: Recipe) -> tuple[GestureClassifier, FloatArray]:
    model = train_recipe(recipe, real.without(index))
    return model, model.probabilities(features(real.source(index).landmarks))


def leave_one_source_out(
    real: RealHands,
    recipe: Recipe,
    jobs: int = 1,
    progress: Callable[[int, str], None] | None = None,
) -> LosoResult:
    """Train and score one fold per source (``jobs`` processes; ``progress(done, source)``)."""
    from joblib import Parallel, delayed

    folds = range(len(real.sources))
    out = Parallel(n_jobs=jobs, return_as="generator")(
        delayed(_fold)(real, i, recipe) for i in folds
    )
    probabilities = np.zeros((len(real.hands.labels), len(GESTURES)))
    models = []
    for i, (model, proba) in enumerate(out):
        probabilities[real.hands.person == i] = proba
        models.append(model)
        if progress is not None:
            progress(i + 1, real.sources[i])
    return LosoResult(real, probabilities, tuple(models))


def predict(probabilities: FloatArray, threshold: float) -> npt.NDArray[np.str_]:
    """Gesture names: the most probable class, ``none`` below ``threshold``."""
    best = probabilities.argmax(axis=1)
    best = np.where(probabilities.max(axis=1) < threshold, _NONE, best)
    return np.array([GESTURES[i].value for i in best])


def none_accepted(
    probabilities: FloatArray, truth: npt.NDArray[np.str_], threshold: float
) -> float:
    """Share of true ``none`` hands predicted as a command at ``threshold``."""
    none = truth == Gesture.NONE.value
    return float(np.mean(predict(probabilities[none], threshold) != Gesture.NONE.value))


_THRESHOLDS = [round(float(t), 2) for t in np.arange(0.50, 0.951, 0.05)]


def choose_threshold(
    result: LosoResult, max_none_accepted: float, rows: npt.NDArray[np.bool_] | None = None
) -> float | None:
    """The lowest threshold (0.50 .. 0.95, steps of 0.05) at which at most ``max_none_accepted``
    of the real ``none`` hands of unseen people (of ``rows``, default all) are accepted; None
    if no such threshold."""
    k = slice(None) if rows is None else rows
    truth, probabilities = result.real.hands.labels[k], result.probabilities[k]
    for threshold in _THRESHOLDS:
        if none_accepted(probabilities, truth, threshold) <= max_none_accepted:
            return threshold
    return None


def threshold_left_out(result: LosoResult, max_none_accepted: float) -> dict[str, Any]:
    """How well a threshold chosen on real hands carries over to a person never seen: for each
    source the threshold is chosen (:func:`choose_threshold`) on the other sources alone, 0.95
    where none suffices, and the source is scored at it. :func:`summary` scores every source at
    the one threshold chosen with all of them, so its ``none`` acceptance is the optimistic one."""
    hands = result.real.hands
    pred = np.empty(len(hands.labels), dtype="<U16")
    thresholds = []
    for i in range(len(result.real.sources)):
        k = hands.person == i
        t = choose_threshold(result, max_none_accepted, ~k)
        thresholds.append(_THRESHOLDS[-1] if t is None else t)
        pred[k] = predict(result.probabilities[k], thresholds[-1])
    accuracy = {
        name: float(np.mean(pred[hands.person == i] == hands.labels[hands.person == i]))
        for i, name in enumerate(result.real.sources)
    }
    return {
        "thresholds": thresholds,
        **_mean_and_worst(accuracy),
        "none_accepted_rate": metrics(hands.labels, pred)["none_accepted_rate"],
    }


def summary(result: LosoResult, threshold: float) -> dict[str, Any]:
    """Per-source accuracy and ``none`` acceptance, pooled recall, mean and worst source."""
    truth = result.real.hands.labels
    pred = predict(result.probabilities, threshold)
    rows = []
    for i, name in enumerate(result.real.sources):
        k = result.real.hands.person == i
        scores = metrics(truth[k], pred[k])
        rows.append(
            {
                "source": name,
                "n": int(k.sum()),
                "accuracy": scores["accuracy"],
                "none_accepted_rate": scores["none_accepted_rate"],
                "classes": sorted(set(truth[k].tolist())),
            }
        )
    return {
        "threshold": threshold,
        "sources": rows,
        **_mean_and_worst({r["source"]: r["accuracy"] for r in rows}),
        "pooled": metrics(truth, pred),
        "thumb_agrees": _thumb_agrees(result, pred),
    }


def _mean_and_worst(accuracy: dict[str, float]) -> dict[str, Any]:
    """Mean accuracy over sources, and the worst source with its accuracy."""
    worst = min(accuracy, key=accuracy.__getitem__)
    return {
        "mean_accuracy": float(np.mean(list(accuracy.values()))),
        "worst_accuracy": float(accuracy[worst]),
        "worst_source": worst,
    }


def _thumb_agrees(result: LosoResult, pred: npt.NDArray[np.str_]) -> dict[str, Any]:
    """The same scores on the hands whose thumb agrees with their label: the rows screening
    drops from training (:func:`~swarmpaint.gestures.training.thumb_contradicts`, e.g. a two
    shown with the thumb out, three by the gesture table) left out of scoring too."""
    hands = result.real.hands
    keep = ~thumb_contradicts(hands.landmarks, hands.labels)
    accuracy = {
        name: float(np.mean(pred[k] == hands.labels[k]))
        for i, name in enumerate(result.real.sources)
        if (k := keep & (hands.person == i)).any()
    }
    return {
        "n": int(keep.sum()),
        "left_out": int((~keep).sum()),
        **_mean_and_worst(accuracy),
        "recall": metrics(hands.labels[keep], pred[keep])["recall"],
    }


CALIBRATION_ROWS = 90
"""Most rows of a gesture a calibration records: 3 s at 30 frames a second, as `calibrate` does."""
CALIBRATION_SHARE = 0.2
"""Most of a source's rows of a gesture a calibration takes, so that most are left to score."""


def calibration_rows(
    labels: npt.NDArray[np.str_], ways: npt.NDArray[np.str_] | None = None
) -> npt.NDArray[np.bool_]:
    """Per gesture and way of showing it (``ways``), the first rows (in recording order) that a
    calibration of this person records: a fifth of them, at most :data:`CALIBRATION_ROWS`; one
    with too few rows to give :data:`~swarmpaint.gestures.calibration.MIN_HANDS` so is not
    calibrated."""
    ways = np.full(len(labels), "") if ways is None else ways
    take = np.zeros(len(labels), bool)
    for name, way in set(zip(labels.tolist(), ways.tolist(), strict=True)):
        rows = np.flatnonzero((labels == name) & (ways == way))
        k = min(CALIBRATION_ROWS, int(CALIBRATION_SHARE * len(rows)))
        if k >= MIN_HANDS:
            take[rows[:k]] = True
    return take


def real_ways(hands: LabelledHands) -> npt.NDArray[np.str_]:
    """The way each real hand shows its gesture (:data:`~swarmpaint.gestures.calibration.WAYS`):
    the corpus marks its thumb + index + middle threes (``three_tim``)."""
    first, second = WAYS[Gesture.THREE]
    way = np.where(hands.named_conventions() == "three_tim", second, first)
    return np.where(hands.labels == Gesture.THREE.value, way, "").astype(np.str_)


def calibrated(result: LosoResult, threshold: float) -> dict[str, Any]:
    """Every fold's model calibrated to its source's first rows (:func:`calibration_rows`), as
    ``swarmpaint calibrate`` would to that person, and both scored on the source's other rows.

    A calibration that :func:`~swarmpaint.gestures.calibration.calibrate` refuses leaves the
    model as it was, as it does for an operator. The later rows show what a calibration is worth
    when the person goes on showing their gestures as they did (or not) while it recorded."""
    truth, before, after = [], [], []
    rows: list[dict[str, Any]] = []
    for i, model in enumerate(result.models):
        hands = result.real.source(i)
        ways = real_ways(hands)
        take = calibration_rows(hands.labels, ways)
        verdict, adapted = "not calibrated (too few rows of every gesture)", model
        if take.any():
            recorded = LabelledHands(
                hands.landmarks[take], hands.labels[take], hands.person[take], ways[take]
            )
            try:
                c = calibrate(model, recorded, threshold)
                adapted, verdict = c.model, "accepted" if c.accepted else "refused"
            except InputDataError as exc:  # a gesture the fold never saw
                verdict = f"not calibrated ({exc})"
        X = features(hands.landmarks[~take])
        b, a = (
            predict(model.probabilities(X), threshold),
            predict(adapted.probabilities(X), threshold),
        )
        y = hands.labels[~take]
        truth.append(y)
        before.append(b)
        after.append(a)
        rows.append(
            {
                "source": result.real.sources[i],
                "calibration_rows": int(take.sum()),
                "n": len(y),
                "verdict": verdict,
                "before": float(np.mean(b == y)),
                "after": float(np.mean(a == y)),
            }
        )
    y_all = np.concatenate(truth)
    pooled = {
        k: metrics(y_all, np.concatenate(p)) for k, p in (("before", before), ("after", after))
    }
    return {
        "sources": rows,
        "accepted": sum(r["verdict"] == "accepted" for r in rows),
        **{
            k: {
                **_mean_and_worst({r["source"]: r[k] for r in rows}),
                "none_accepted_rate": pooled[k]["none_accepted_rate"],
                "recall": pooled[k]["recall"],
            }
            for k in ("before", "after")
        },
    }


def format_summary(s: dict[str, Any]) -> str:
    """The leave-one-source-out table as text."""
    pooled = s["pooled"]
    seed = f", seed {s['seed']}" if "seed" in s else ""
    if s.get("members", 1) > 1:
        seed += f", {s['members']} networks a fold"
    lines = [
        f"leave-one-source-out on real hands ({len(s['sources'])} sources, {pooled['n']} hands, "
        f"threshold {s['threshold']:.2f}{seed}):",
        f"  {'source':56} {'hands':>5} {'accuracy':>8} {'none acc.':>9}",
    ]
    for r in s["sources"]:
        rate = r["none_accepted_rate"]
        none = "-" if rate is None else f"{100 * rate:.1f} %"
        lines.append(f"  {r['source'][:56]:56} {r['n']:5d} {100 * r['accuracy']:7.1f} % {none:>9}")
    rate = pooled["none_accepted_rate"]
    lines += [
        f"  mean source {100 * s['mean_accuracy']:.2f} %, worst {100 * s['worst_accuracy']:.2f} % "
        f"({s['worst_source']}), pooled {100 * pooled['accuracy']:.2f} %",
        "  none accepted as a command (pooled): "
        + ("-" if rate is None else f"{100 * rate:.2f} %"),
        f"  recall % (pooled): {recall_text(pooled['recall'])}",
    ]
    a = s["thumb_agrees"]
    lines += [
        f"  on the {a['n']} hands whose thumb agrees with their label ({a['left_out']} left "
        f"out): mean source {100 * a['mean_accuracy']:.2f} %, worst "
        f"{100 * a['worst_accuracy']:.2f} % ({a['worst_source']})",
        f"    recall %: {recall_text(a['recall'])}",
    ]
    return "\n".join(lines)


def format_calibrated(c: dict[str, Any]) -> str:
    """The calibrated figures (:func:`calibrated`) as text."""
    b, a = c["before"], c["after"]

    def pct(v: float | None) -> str:
        return "-" if v is None else f"{100 * v:.2f}"

    moved = [r for r in c["sources"] if abs(r["after"] - r["before"]) >= 0.01]
    worst = " -> ".join(dict.fromkeys([b["worst_source"], a["worst_source"]]))
    return "\n".join(
        [
            "calibrated to each person (the first fifth of each gesture's rows, each way of "
            f"three apart, at most {CALIBRATION_ROWS}; {c['accepted']} of {len(c['sources'])} "
            "calibrations accepted), "
            f"scored on their other {sum(r['n'] for r in c['sources'])} hands, before -> after:",
            f"  mean source {pct(b['mean_accuracy'])} -> {pct(a['mean_accuracy'])} %, worst "
            f"{pct(b['worst_accuracy'])} -> {pct(a['worst_accuracy'])} % ({worst}), none "
            f"accepted {pct(b['none_accepted_rate'])} -> {pct(a['none_accepted_rate'])} %",
            f"  recall % before: {recall_text(b['recall'])}",
            f"  recall % after:  {recall_text(a['recall'])}",
            "  sources moved by 1 point or more: "
            + (
                ", ".join(
                    f"{r['source']} {100 * r['before']:.1f} -> {100 * r['after']:.1f}"
                    for r in moved
                )
                or "none"
            ),
        ]
    )


def recall_text(recall: dict[str, float | None]) -> str:
    """Per-class recall as ``name percent`` pairs, classes without hands left out."""
    return "  ".join(f"{name} {100 * v:.1f}" for name, v in recall.items() if v is not None)
