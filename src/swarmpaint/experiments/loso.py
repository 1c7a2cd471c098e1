"""Leave-one-source-out validation of the gesture training recipe on real hands.

Every source of the real corpus (:mod:`swarmpaint.gestures.realdata`) is one person or team with
one webcam. For each source S a model is trained by the shipped recipe
(:func:`swarmpaint.gestures.training.train_recipe`) on everything but S and scores S: the figures
say how the recipe does on a person it never saw. Rows inside a source are correlated bursts, so
no split is ever by row. The rejection threshold of the shipped model is chosen here
(:func:`choose_threshold`), from how often real ``none`` hands of unseen people are accepted.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from swarmpaint.gestures.classifier import GestureClassifier
from swarmpaint.gestures.features import features
from swarmpaint.gestures.realdata import RealHands
from swarmpaint.gestures.training import Recipe, metrics, thumb_contradicts, train_recipe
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


def choose_threshold(result: LosoResult, max_none_accepted: float) -> float | None:
    """The lowest threshold (0.50 .. 0.95, steps of 0.05) at which at most ``max_none_accepted``
    of the real ``none`` hands of unseen people are accepted; None if no such threshold."""
    truth = result.real.hands.labels
    for threshold in np.arange(0.50, 0.951, 0.05):
        if none_accepted(result.probabilities, truth, float(threshold)) <= max_none_accepted:
            return round(float(threshold), 2)
    return None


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


def format_summary(s: dict[str, Any]) -> str:
    """The leave-one-source-out table as text."""
    pooled = s["pooled"]
    seed = f", seed {s['seed']}" if "seed" in s else ""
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
        f"  recall % (pooled): {_recall_text(pooled['recall'])}",
    ]
    a = s["thumb_agrees"]
    lines += [
        f"  on the {a['n']} hands whose thumb agrees with their label ({a['left_out']} left "
        f"out): mean source {100 * a['mean_accuracy']:.2f} %, worst "
        f"{100 * a['worst_accuracy']:.2f} % ({a['worst_source']})",
        f"    recall %: {_recall_text(a['recall'])}",
    ]
    return "\n".join(lines)


def _recall_text(recall: dict[str, float | None]) -> str:
    return "  ".join(f"{name} {100 * v:.1f}" for name, v in recall.items() if v is not None)
