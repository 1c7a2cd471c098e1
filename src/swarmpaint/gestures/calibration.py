"""Calibration to one operator: adapt the gesture model to a few seconds of each of their gestures.

The paper trained on its own operators; the shipped model is trained on other people. A
calibration records about 3 s of every gesture of one person (:data:`CALIBRATION_ORDER`, relaxed
``none`` hands last) and fine-tunes the output layer of every network of the model on them: a
multinomial logistic regression on the network's last hidden layer, pulled towards the shipped
weights (an L2 penalty on the change) and trained together with synthetic hands of every class,
so that it learns the person without forgetting everyone else. The hidden layers are kept.

A gesture that people show in more than one way (:data:`WAYS`: three) is recorded once each
way, so that the calibration learns and judges both. Each recording is split in time: its first
two thirds train, its last third is held back. :func:`calibrate` compares the model before and
after on the held-back hands and refuses the calibration (``accepted`` False) when any class is
recognised less often afterwards or more ``none`` hands are accepted as a command. It also
judges both on synthetic hands of people the calibration never saw, every class: a gesture shown
in the wrong step (an open palm while thumbs-up was asked for) looks like a gain on the person's
own hands, but would turn every other open palm into take-off, so a calibration that costs any
class more than :data:`MAX_OTHERS_DROP` there is refused too.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
import numpy.typing as npt
from scipy.optimize import minimize

from swarmpaint.errors import InputDataError
from swarmpaint.gestures.classifier import GestureClassifier, Network
from swarmpaint.gestures.features import degenerate, features
from swarmpaint.gestures.training import LabelledHands, synthetic_hands
from swarmpaint.gestures.types import GESTURES, Gesture

FloatArray = npt.NDArray[np.float64]

CALIBRATION_ORDER: tuple[Gesture, ...] = (*GESTURES[:-1], Gesture.NONE)
"""The order in which a calibration asks for the gestures: the eight commands, then ``none``."""
WAYS: dict[Gesture, tuple[str, ...]] = {
    Gesture.THREE: ("index + middle + ring", "thumb + index + middle"),
}
"""The gestures that the gesture table lets people show in more than one way, and the ways. A
calibration on one way of three alone taught the model that person's three and cost them the
other way: 8 points for the one person of the real corpus who showed both."""
HELD_BACK = 1.0 / 3.0
"""Share of each gesture's recording (its end) held back to judge the calibration."""
MIN_HANDS = 6
"""Fewest hands of a gesture a calibration needs (the held-back part gets a third)."""
REPLAY_PER_CLASS = 200
"""Synthetic hands per class trained with the person's, so that other people still work."""
PERSON_WEIGHT = 3.0
"""Weight of the person's hands relative to the synthetic ones, all classes together."""
PENALTY = 1e-2
"""L2 penalty on the change of the output layer, per weight."""
OTHERS_PER_CLASS = 200
"""Synthetic hands per class, of people neither trained on nor replayed, that judge what a
calibration does to everyone else."""
OTHERS_SEED = 202
MAX_OTHERS_DROP = 0.15
"""Largest fall of any class's recall on those hands that a calibration may cause. The 29
people of the real corpus, calibrated as the benchmark calibrates them, cost at most 9 points
(a person whose fives look like fours); a gesture shown in another's step, 18 to 52."""
NONE_WEIGHT = 3.0
"""Extra weight of ``none`` hands: accepting a hand that is no command costs more than
rejecting a command (the operator simply holds it a moment longer)."""


@dataclass(frozen=True)
class Calibration:
    """A calibration's outcome: the adapted model and per-class scores before and after."""

    model: GestureClassifier
    before: dict[str, float]
    """Per class: share of the held-back hands recognised; for ``none``: share rejected."""
    after: dict[str, float]
    held_back: dict[str, int]
    """Held-back hands per class."""
    accepted: bool
    reason: str

    def save(self, path: str | Path, recorded: LabelledHands) -> Path:
        """Write the (adapted) model to ``path`` with the per-class scores in its metadata."""
        info = {"hands": len(recorded.labels), "before": self.before, "after": self.after}
        return self.model.save(path, {"calibrated": info})

    def table(self) -> str:
        """Per-class result before and after as text."""
        lines = [f"{'gesture':10} {'hands':>5} {'before':>7} {'after':>7}"]
        for name, n in self.held_back.items():
            b, a = 100 * self.before[name], 100 * self.after[name]
            lines.append(f"{name:10} {n:5d} {b:6.1f}% {a:6.1f}%")
        verdict = "accepted" if self.accepted else "refused"
        return "\n".join([*lines, f"calibration {verdict}: {self.reason}"])


def split_in_time(data: LabelledHands) -> tuple[LabelledHands, LabelledHands]:
    """Per class and way of showing it (``data.conventions``: the :data:`WAYS`), the first two
    thirds of its hands (in recording order) and the last third."""
    train, held = np.zeros(len(data.labels), bool), np.zeros(len(data.labels), bool)
    ways = data.named_conventions()
    for name, way in sorted(set(zip(data.labels.tolist(), ways.tolist(), strict=True))):
        idx = np.flatnonzero((data.labels == name) & (ways == way))
        if len(idx) < MIN_HANDS:
            shown = f"{name!r} ({way})" if way else repr(name)
            raise InputDataError(
                f"calibration has {len(idx)} hands of {shown}; it needs at least {MIN_HANDS}: "
                "hold the gesture in view of the camera for the whole count"
            )
        cut = len(idx) - max(round(HELD_BACK * len(idx)), 1)
        train[idx[:cut]], held[idx[cut:]] = True, True
    return data.take(train), data.take(held)


def _scores(model: GestureClassifier, held: LabelledHands, threshold: float) -> dict[str, float]:
    pred = model.predict(features(held.landmarks[..., :2]), threshold)
    return {
        name: float(np.mean(pred[held.labels == name] == name))
        for name in [g.value for g in GESTURES]
        if np.any(held.labels == name)
    }


def _hidden(net: Network, X: FloatArray) -> FloatArray:
    """The last hidden layer's activations of ``net`` for feature rows ``X``."""
    a = (X - net.mean) / net.scale
    for w, b in zip(net.coefs[:-1], net.intercepts[:-1], strict=True):
        a = np.maximum(a @ w + b, 0.0)
    return np.asarray(a)


def _fit_head(net: Network, H: FloatArray, y: npt.NDArray[np.intp], weight: FloatArray) -> Network:
    """The output layer refit on activations ``H`` (m, h) with class indices ``y``."""
    w0, b0 = net.coefs[-1], net.intercepts[-1]
    onehot = np.eye(w0.shape[1])[y]
    total = weight.sum()

    def loss(theta: FloatArray) -> tuple[float, FloatArray]:
        w = theta[: w0.size].reshape(w0.shape)
        b = theta[w0.size :]
        z = H @ w + b
        z -= z.max(axis=1, keepdims=True)
        logp = z - np.log(np.exp(z).sum(axis=1, keepdims=True))
        ce = -float(np.sum(weight * np.sum(onehot * logp, axis=1))) / total
        g = (np.exp(logp) - onehot) * weight[:, None] / total
        dw = H.T @ g + 2 * PENALTY * (w - w0)
        db = g.sum(axis=0)
        return ce + PENALTY * float(np.sum((w - w0) ** 2)), np.concatenate([dw.ravel(), db])

    theta0 = np.concatenate([w0.ravel(), b0])
    best = minimize(loss, theta0, jac=True, method="L-BFGS-B", options={"maxiter": 100})
    w = best.x[: w0.size].reshape(w0.shape)
    return replace(
        net, coefs=[*net.coefs[:-1], w], intercepts=[*net.intercepts[:-1], best.x[w0.size :]]
    )


def adapt(model: GestureClassifier, person: LabelledHands, seed: int = 0) -> GestureClassifier:
    """``model`` with every network's output layer fine-tuned to ``person``'s hands."""
    replay = synthetic_hands(REPLAY_PER_CLASS, seed=seed + 101, n_people=32)
    classes = [str(c) for c in model.classes_]
    unknown = set(person.labels.tolist()) - set(classes)
    if unknown:
        raise InputDataError(f"the model has no class for {sorted(unknown)}")
    keep = np.isin(replay.labels, classes)
    X = features(np.concatenate([person.landmarks[..., :2], replay.landmarks[keep, :, :2]]))
    labels = np.concatenate([person.labels, replay.labels[keep]])
    y = np.array([classes.index(v) for v in labels])
    n_person = len(person.labels)
    weight = np.concatenate(
        [
            np.full(n_person, PERSON_WEIGHT * keep.sum() / max(n_person, 1)),
            np.ones(keep.sum()),
        ]
    )
    weight = weight * np.where(labels == Gesture.NONE.value, NONE_WEIGHT, 1.0)
    out = GestureClassifier(**model.get_params())
    out.networks_ = [_fit_head(net, _hidden(net, X), y, weight) for net in model.networks_]
    out.classes_ = model.classes_.copy()
    out.n_features_in_ = model.n_features_in_
    out.metadata_ = dict(getattr(model, "metadata_", {}))
    return out


def calibrate(
    model: GestureClassifier, recorded: LabelledHands, min_confidence: float | None = None
) -> Calibration:
    """Adapt ``model`` to one person's ``recorded`` hands (in recording order) and judge it.

    Both models are judged at the rejection threshold ``min_confidence`` (default: the
    model's). A refused calibration returns ``model`` itself.
    """
    threshold = model.min_confidence if min_confidence is None else min_confidence
    train, held = split_in_time(recorded)
    adapted = adapt(model, train)
    before, after = _scores(model, held, threshold), _scores(adapted, held, threshold)
    worse = [n for n in before if after[n] < before[n] - 1e-12]
    counts = {n: int(np.sum(held.labels == n)) for n in before}
    if worse:
        reason = f"worse on {', '.join(worse)} for this person's held-back hands; model unchanged"
        return Calibration(model, before, after, counts, False, reason)
    others = synthetic_hands(OTHERS_PER_CLASS, seed=OTHERS_SEED, n_people=32)
    others_before, others_after = (
        _scores(model, others, threshold),
        _scores(adapted, others, threshold),
    )
    lost = max(others_before, key=lambda n: others_before[n] - others_after[n])
    if others_before[lost] - others_after[lost] > MAX_OTHERS_DROP:
        reason = (
            f"it would cost other people {lost} (recognised in {100 * others_after[lost]:.0f} % "
            f"of synthetic hands of people never seen, {100 * others_before[lost]:.0f} % before)"
            f"{_looked_like(model, recorded, threshold)}: show each gesture as asked and "
            "calibrate again; model unchanged"
        )
        return Calibration(model, before, after, counts, False, reason)
    gained = sum(after[n] - before[n] for n in before)
    reason = f"no gesture worse, {100 * gained / len(before):+.1f} points on average"
    return Calibration(adapted, before, after, counts, True, reason)


def _looked_like(model: GestureClassifier, recorded: LabelledHands, threshold: float) -> str:
    """Which recorded gestures the model reads mostly as one other gesture, as a clause."""
    read = model.predict(features(recorded.landmarks), threshold)
    seen = []
    for name in dict.fromkeys(recorded.labels.tolist()):
        values, counts = np.unique(read[recorded.labels == name], return_counts=True)
        other = str(values[counts.argmax()])
        if other != name and counts.max() > counts.sum() / 2:
            seen.append(f"the hands recorded for {name} look like {other}")
    return f"; {', '.join(seen)}" if seen else ""


def recorded_hands(
    gestures: Sequence[Gesture], hands: Sequence[FloatArray], ways: Sequence[str] = ()
) -> LabelledHands:
    """The hands recorded for each gesture (in order) as one labelled set; ``ways`` (one per
    recording, default none) says which way of showing its gesture each is (:data:`WAYS`)."""
    ways = list(ways) or [""] * len(gestures)
    if not len(gestures) == len(hands) == len(ways):
        raise InputDataError(f"{len(gestures)} gestures for {len(hands)} recordings")
    parts = [np.asarray(h, float)[..., :2].reshape(-1, 21, 2) for h in hands]
    labels = np.concatenate(
        [np.full(len(p), g.value) for g, p in zip(gestures, parts, strict=True)]
    )
    way = np.concatenate([np.full(len(p), w) for w, p in zip(ways, parts, strict=True)])
    lm = np.concatenate(parts) if parts else np.zeros((0, 21, 2))
    return LabelledHands(
        lm, labels.astype(np.str_), np.zeros(len(labels), dtype=np.intp), way.astype(np.str_)
    )


@dataclass(frozen=True)
class Step:
    """One gesture of a calibration: shown from ``start_s``, recorded from ``record_s`` to
    ``end_s`` (seconds from the first frame)."""

    gesture: Gesture
    start_s: float
    record_s: float
    end_s: float
    way: str = ""
    """Which way of showing the gesture (:data:`WAYS`); empty for a gesture with one."""

    @property
    def name(self) -> str:
        """The gesture and the way, as a prompt names them: ``three (thumb + index + middle)``."""
        return f"{self.gesture.value} ({self.way})" if self.way else self.gesture.value


def schedule(
    lead_in_s: float = 1.5,
    seconds_s: float = 3.0,
    none_s: float = 5.0,
    gestures: Sequence[Gesture] = CALIBRATION_ORDER[:-1],
) -> tuple[Step, ...]:
    """The calibration's steps: each of ``gestures`` (in :data:`CALIBRATION_ORDER`, once for
    each of its :data:`WAYS`), then relaxed ``none`` hands, is announced, given ``lead_in_s`` to
    get into, then recorded for ``seconds_s`` (``none_s`` for relaxed hands)."""
    wanted = set(gestures) | {Gesture.NONE}
    steps, t_s = [], 0.0
    for gesture in (g for g in CALIBRATION_ORDER if g in wanted):
        hold_s = none_s if gesture is Gesture.NONE else seconds_s
        for way in WAYS.get(gesture, ("",)):
            steps.append(Step(gesture, t_s, t_s + lead_in_s, t_s + lead_in_s + hold_s, way))
            t_s += lead_in_s + hold_s
    return tuple(steps)


def step_at(steps: Sequence[Step], t_s: float) -> Step | None:
    """The step shown at ``t_s`` (None after the last)."""
    return next((s for s in steps if s.start_s <= t_s < s.end_s), None)


def collect(
    steps: Sequence[Step], hands: Iterable[tuple[float, FloatArray | None]]
) -> LabelledHands:
    """The hands (t_s, landmarks (21, k) or None) recorded during each step, labelled. A
    degenerate hand (:func:`~swarmpaint.gestures.features.degenerate`) counts as none, as it
    does in a live run."""
    parts: dict[Step, list[FloatArray]] = {s: [] for s in steps}
    for t_s, landmarks in hands:
        step = step_at(steps, t_s)
        if step is None or landmarks is None or t_s < step.record_s or degenerate(landmarks)[0]:
            continue
        parts[step].append(np.asarray(landmarks, float)[:, :2])
    missing = [s.name for s, p in parts.items() if len(p) < MIN_HANDS]
    if missing:
        raise InputDataError(
            f"calibration saw too few hands of {', '.join(missing)} (at least {MIN_HANDS} "
            "each): keep the hand in view of the camera while each gesture is recorded"
        )
    return recorded_hands(
        [s.gesture for s in parts], [np.array(p) for p in parts.values()], [s.way for s in parts]
    )
