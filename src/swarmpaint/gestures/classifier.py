"""The gesture classifier: an MLP over hand features with a rejection threshold (paper III.B).

Training uses scikit-learn's ``MLPClassifier``; inference is a few numpy matrix products, so flying
needs no training library. Models are saved as an ``.npz`` of plain float arrays plus UTF-8 JSON
metadata and are loaded with ``allow_pickle=False``; any file that is not exactly such a model
(a pickle, missing or extra arrays, wrong shapes, NaN weights) is rejected with :class:`ModelError`.
"""

from __future__ import annotations

import json
import logging
import zipfile
from collections.abc import Callable, Sequence
from functools import cache
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from swarmpaint.config import GestureConfig
from swarmpaint.errors import InputDataError, ModelError
from swarmpaint.gestures.features import FEATURE_VERSION, N_FEATURES, features
from swarmpaint.gestures.types import GESTURES, Gesture, GestureEstimate
from swarmpaint.perception.types import HandObservation

log = logging.getLogger(__name__)

FloatArray = npt.NDArray[np.float64]
FORMAT = "swarmpaint-gesture-mlp"
FORMAT_VERSION = 1
DEFAULT_MODEL = "gesture_model.npz"


class GestureClassifier:
    """MLP gesture classifier with the scikit-learn estimator API.

    ``fit(X, y)`` takes feature rows (see :func:`~swarmpaint.gestures.features.features`) and
    gesture names; learned attributes end in ``_``. :meth:`predict` returns ``"none"`` where the
    top probability is below ``min_confidence``.
    """

    def __init__(
        self,
        hidden_layer_sizes: tuple[int, ...] = (128, 64),
        alpha: float = 1e-4,
        max_iter: int = 60,
        learning_rate_init: float = 1e-3,
        batch_size: int = 256,
        min_confidence: float = 0.7,
        random_state: int = 0,
    ) -> None:
        self.hidden_layer_sizes = hidden_layer_sizes
        self.alpha = alpha
        self.max_iter = max_iter
        self.learning_rate_init = learning_rate_init
        self.batch_size = batch_size
        self.min_confidence = min_confidence
        self.random_state = random_state

    def get_params(self, deep: bool = True) -> dict[str, Any]:
        """Hyper-parameters, as scikit-learn's ``clone`` expects."""
        del deep
        names = ("hidden_layer_sizes", "alpha", "max_iter", "learning_rate_init", "batch_size")
        extra = ("min_confidence", "random_state")
        return {k: getattr(self, k) for k in names + extra}

    def set_params(self, **params: Any) -> GestureClassifier:
        """Change hyper-parameters; returns ``self``."""
        for key, value in params.items():
            if key not in self.get_params():
                raise ModelError(
                    f"unknown hyper-parameter {key!r}; known: {list(self.get_params())}"
                )
            setattr(self, key, value)
        return self

    def fit(
        self,
        X: npt.ArrayLike,
        y: Sequence[str] | npt.ArrayLike,
        progress: Callable[[int, float], None] | None = None,
        refresh: Callable[[int], tuple[npt.ArrayLike, Sequence[str] | npt.ArrayLike] | None]
        | None = None,
    ) -> GestureClassifier:
        """Train on feature rows ``X`` (m, F) and labels ``y`` (m,); ``progress(epoch, loss)``.

        ``refresh(epoch)``, called before every epoch after the first, may return new rows and
        labels (same classes) to train on from then on, e.g. freshly drawn synthetic hands, so
        that the network does not memorize one finite sample; ``None`` keeps the current rows.
        The feature standardization is taken from ``X``.
        """
        from sklearn.neural_network import MLPClassifier

        X_arr, labels = self._check_xy(X, y)
        present = [g.value for g in GESTURES if g.value in set(labels)]
        self.mean_ = X_arr.mean(axis=0)
        self.scale_ = np.maximum(X_arr.std(axis=0), 1e-6)
        Z = (X_arr - self.mean_) / self.scale_
        mlp = MLPClassifier(
            hidden_layer_sizes=self.hidden_layer_sizes,
            alpha=self.alpha,
            learning_rate_init=self.learning_rate_init,
            batch_size=min(self.batch_size, len(Z)),
            random_state=self.random_state,
        )
        for epoch in range(self.max_iter):
            new = refresh(epoch) if refresh is not None and epoch > 0 else None
            if new is not None:
                X_new, labels = self._check_xy(*new)
                if set(labels) != set(present):
                    raise InputDataError(
                        f"refreshed data has classes {sorted(set(labels))}, expected {present}"
                    )
                Z = (X_new - self.mean_) / self.scale_
            mlp.partial_fit(Z, labels, classes=present)
            if progress is not None:
                progress(epoch + 1, float(mlp.loss_))
        order = [list(mlp.classes_).index(c) for c in present]
        self.coefs_ = [np.asarray(w, float) for w in mlp.coefs_]
        self.intercepts_ = [np.asarray(b, float) for b in mlp.intercepts_]
        self.coefs_[-1] = self.coefs_[-1][:, order]
        self.intercepts_[-1] = self.intercepts_[-1][order]
        self.classes_ = np.array(present)
        self.n_features_in_ = X_arr.shape[1]
        self.metadata_: dict[str, Any] = {"n_train": len(labels)}
        return self

    @staticmethod
    def _check_xy(
        X: npt.ArrayLike, y: Sequence[str] | npt.ArrayLike
    ) -> tuple[FloatArray, list[str]]:
        X_arr = np.asarray(X, float)
        labels = [str(Gesture(v)) for v in np.asarray(y).ravel()]
        if X_arr.ndim != 2 or len(labels) != X_arr.shape[0]:
            raise InputDataError(f"X {X_arr.shape} and y ({len(labels)}) must be (m, F) and (m,)")
        if len(set(labels)) < 2:
            raise InputDataError("training needs samples of at least two gestures")
        return X_arr, labels

    def _check_fitted(self) -> None:
        if not hasattr(self, "coefs_"):
            raise ModelError("the gesture classifier is not trained: call fit() or load()")

    def predict_proba(self, X: npt.ArrayLike) -> FloatArray:
        """Class probabilities (m, len(classes_)), numpy only."""
        self._check_fitted()
        a = np.atleast_2d(np.asarray(X, float))
        if a.shape[1] != self.n_features_in_:
            raise InputDataError(f"X has {a.shape[1]} features, the model {self.n_features_in_}")
        a = (a - self.mean_) / self.scale_
        for w, b in zip(self.coefs_[:-1], self.intercepts_[:-1], strict=True):
            a = np.maximum(a @ w + b, 0.0)
        logits = a @ self.coefs_[-1] + self.intercepts_[-1]
        logits -= logits.max(axis=1, keepdims=True)
        e = np.exp(logits)
        return np.asarray(e / e.sum(axis=1, keepdims=True))

    def predict(self, X: npt.ArrayLike) -> npt.NDArray[np.str_]:
        """Gesture names (m,): the most probable class, ``"none"`` below ``min_confidence``."""
        proba = self.predict_proba(X)
        best = self.classes_[proba.argmax(axis=1)]
        return np.where(proba.max(axis=1) < self.min_confidence, Gesture.NONE.value, best)

    def score(self, X: npt.ArrayLike, y: Sequence[str] | npt.ArrayLike) -> float:
        """Accuracy of :meth:`predict` against ``y``."""
        truth = [str(Gesture(str(v))) for v in np.asarray(y).ravel()]
        return float(np.mean(self.predict(X) == np.asarray(truth)))

    def probabilities(self, X: npt.ArrayLike) -> FloatArray:
        """Probabilities (m, 9) in :data:`GESTURES` order (0 for classes the model lacks)."""
        proba = self.predict_proba(X)
        full = np.zeros((proba.shape[0], len(GESTURES)))
        cols = [GESTURES.index(Gesture(c)) for c in self.classes_]
        full[:, cols] = proba
        return full

    def classify(
        self, obs: HandObservation, min_confidence: float | None = None
    ) -> GestureEstimate:
        """The gesture of one hand; ``NONE`` when the top probability is below the threshold.

        ``confidence`` is the top probability (also when rejected, to show how close it was).
        """
        threshold = self.min_confidence if min_confidence is None else min_confidence
        probs = self.probabilities(features(obs.landmarks_px))[0]
        best = int(probs.argmax())
        gesture = GESTURES[best] if probs[best] >= threshold else Gesture.NONE
        return GestureEstimate(gesture=gesture, confidence=float(probs[best]), probabilities=probs)

    def save(self, path: str | Path, metadata: dict[str, Any] | None = None) -> Path:
        """Write the model as ``.npz`` (float arrays and JSON metadata); returns the path."""
        self._check_fitted()
        meta = {
            "format": FORMAT,
            "format_version": FORMAT_VERSION,
            "feature_version": FEATURE_VERSION,
            "classes": [str(c) for c in self.classes_],
            "n_layers": len(self.coefs_),
            "min_confidence": self.min_confidence,
            "params": {k: v for k, v in self.get_params().items()},
            "info": {**getattr(self, "metadata_", {}), **(metadata or {})},
        }
        arrays = {"mean": self.mean_, "scale": self.scale_}
        for i, (w, b) in enumerate(zip(self.coefs_, self.intercepts_, strict=True)):
            arrays[f"w{i}"], arrays[f"b{i}"] = w.astype(np.float32), b.astype(np.float32)
        meta_bytes = np.frombuffer(json.dumps(meta).encode("utf-8"), dtype=np.uint8)
        out = Path(path)
        out.parent.mkdir(parents=True, exist_ok=True)
        with out.open("wb") as fh:
            np.savez_compressed(fh, meta=meta_bytes, **arrays)
        return out

    @classmethod
    def load(cls, path: str | Path | Any) -> GestureClassifier:
        """Read a model written by :meth:`save`; anything else raises :class:`ModelError`."""
        try:
            with np.load(path, allow_pickle=False) as npz:
                arrays = {k: npz[k] for k in npz.files}
        except (OSError, ValueError, zipfile.BadZipFile, EOFError) as exc:
            raise ModelError(
                f"{path} is not a SwarmPaint gesture model (.npz without pickles): {exc}; "
                "train one with `swarmpaint gestures train`"
            ) from exc
        return cls._from_arrays(arrays, str(path))

    @classmethod
    def _from_arrays(cls, arrays: dict[str, npt.NDArray[Any]], where: str) -> GestureClassifier:
        meta = _read_meta(arrays, where)
        n_layers = meta["n_layers"]
        expected = {"meta", "mean", "scale"} | {f"{p}{i}" for p in "wb" for i in range(n_layers)}
        if set(arrays) != expected:
            raise ModelError(f"{where}: arrays {sorted(arrays)} do not match {sorted(expected)}")
        model = cls(min_confidence=float(meta["min_confidence"]))
        model.coefs_ = [_float(arrays, f"w{i}", 2, where) for i in range(n_layers)]
        model.intercepts_ = [_float(arrays, f"b{i}", 1, where) for i in range(n_layers)]
        model.mean_, model.scale_ = (
            _float(arrays, "mean", 1, where),
            _float(arrays, "scale", 1, where),
        )
        model.classes_ = np.array([str(Gesture(c)) for c in meta["classes"]])
        model.n_features_in_ = N_FEATURES
        model.metadata_ = dict(meta.get("info", {}))
        _check_shapes(model, where)
        return model


def _read_meta(arrays: dict[str, npt.NDArray[Any]], where: str) -> dict[str, Any]:
    raw = arrays.get("meta")
    if raw is None or raw.dtype != np.uint8 or raw.ndim != 1:
        raise ModelError(f"{where}: no metadata; not a SwarmPaint gesture model")
    try:
        meta = json.loads(raw.tobytes().decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ModelError(f"{where}: metadata is not JSON: {exc}") from exc
    if not isinstance(meta, dict) or meta.get("format") != FORMAT:
        raise ModelError(f"{where}: metadata does not name format {FORMAT!r}")
    if (
        meta.get("format_version") != FORMAT_VERSION
        or meta.get("feature_version") != FEATURE_VERSION
    ):
        raise ModelError(
            f"{where}: model format {meta.get('format_version')} / features "
            f"{meta.get('feature_version')}, this SwarmPaint reads {FORMAT_VERSION} / "
            f"{FEATURE_VERSION}; retrain with `swarmpaint gestures train`"
        )
    try:
        [Gesture(c) for c in meta["classes"]]
        ok = isinstance(meta["n_layers"], int) and 1 <= meta["n_layers"] <= 8
    except (KeyError, TypeError, ValueError) as exc:
        raise ModelError(f"{where}: bad classes or layers in metadata: {exc}") from exc
    if not ok:
        raise ModelError(f"{where}: n_layers must be an integer from 1 to 8")
    return meta


def _float(arrays: dict[str, npt.NDArray[Any]], key: str, ndim: int, where: str) -> FloatArray:
    a = arrays[key]
    if a.dtype.kind != "f" or a.ndim != ndim or not np.isfinite(a).all():
        raise ModelError(f"{where}: array {key!r} must be finite float with {ndim} dimension(s)")
    return a.astype(np.float64)


def _check_shapes(model: GestureClassifier, where: str) -> None:
    width = N_FEATURES
    if model.mean_.shape != (width,) or model.scale_.shape != (width,):
        raise ModelError(f"{where}: mean/scale must have {width} entries")
    if np.any(model.scale_ <= 0):
        raise ModelError(f"{where}: scale entries must be positive")
    for i, (w, b) in enumerate(zip(model.coefs_, model.intercepts_, strict=True)):
        if w.shape[0] != width or b.shape != (w.shape[1],):
            raise ModelError(
                f"{where}: layer {i} has shape {w.shape}, bias {b.shape}, input {width}"
            )
        width = w.shape[1]
    if width != len(model.classes_):
        raise ModelError(f"{where}: {width} outputs for {len(model.classes_)} classes")


def default_model_path() -> Path:
    """The model shipped inside the package."""
    return Path(str(resources.files("swarmpaint") / "data" / DEFAULT_MODEL))


@cache
def load_default() -> GestureClassifier:
    """The shipped model (loaded once)."""
    path = default_model_path()
    if not path.is_file():
        raise ModelError(
            f"the shipped gesture model {path} is missing; reinstall SwarmPaint or train one "
            "with `swarmpaint gestures train --out FILE` and pass it with --model"
        )
    return GestureClassifier.load(path)


def classify(
    obs: HandObservation,
    cfg: GestureConfig | None = None,
    model: GestureClassifier | None = None,
) -> GestureEstimate:
    """Classify one hand with ``model`` (default: the shipped one), rejecting below
    ``cfg.min_confidence`` (default: :class:`GestureConfig`'s)."""
    threshold = (cfg or GestureConfig()).min_confidence
    return (model or load_default()).classify(obs, min_confidence=threshold)
