"""The gesture classifier: an MLP (or an ensemble of MLPs) over hand features with a rejection
threshold (paper III.B).

Training uses scikit-learn's ``MLPClassifier``; inference is a few numpy matrix products, so flying
needs no training library. An ensemble (:meth:`GestureClassifier.ensemble`) averages the class
probabilities of K networks trained on different synthetic populations, which is better calibrated
than one network on hands unlike its training data. Models are saved as an ``.npz`` of plain float
arrays plus UTF-8 JSON metadata and are loaded with ``allow_pickle=False``; any file that is not
exactly such a model (a pickle, missing or extra arrays, wrong shapes, NaN weights) is rejected
with :class:`ModelError`. Format 2 holds K networks (arrays ``k<j>_mean``, ``k<j>_scale``,
``k<j>_w<i>``, ``k<j>_b<i>``); single-network files of format 1 (``mean``, ``scale``, ``w<i>``,
``b<i>``) still load.
"""

from __future__ import annotations

import json
import logging
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from functools import cache
from importlib import resources
from itertools import pairwise
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from swarmpaint.config import GestureConfig
from swarmpaint.errors import InputDataError, ModelError
from swarmpaint.files import MAX_NPZ_BYTES, atomic_write, read_npz
from swarmpaint.gestures.features import FEATURE_VERSION, N_FEATURES, features
from swarmpaint.gestures.types import GESTURES, Gesture, GestureEstimate
from swarmpaint.parsing import loads_json
from swarmpaint.perception.types import HandObservation

log = logging.getLogger(__name__)

FloatArray = npt.NDArray[np.float64]
FORMAT = "swarmpaint-gesture-mlp"
FORMAT_VERSION = 2
READABLE_VERSIONS = (1, 2)
MAX_LAYERS = 8
"""Most weight layers of one network (hidden layers and the output layer) a model may have."""
MAX_NETWORKS = 16
WEIGHT_DTYPES = {"float32": np.float32, "float16": np.float16}
"""Storage types of the weights in model files (inference always computes in float64)."""
DEFAULT_MODEL = "gesture_model.npz"


@dataclass(frozen=True)
class Network:
    """One trained MLP: feature standardization, weights and biases (ReLU hidden layers)."""

    mean: FloatArray
    scale: FloatArray
    coefs: list[FloatArray]
    intercepts: list[FloatArray]

    def proba(self, X: FloatArray) -> FloatArray:
        """Softmax class probabilities (m, classes) of feature rows ``X`` (m, F)."""
        a = (X - self.mean) / self.scale
        for w, b in zip(self.coefs[:-1], self.intercepts[:-1], strict=True):
            a = np.maximum(a @ w + b, 0.0)
        logits = a @ self.coefs[-1] + self.intercepts[-1]
        logits -= logits.max(axis=1, keepdims=True)
        e = np.exp(logits)
        return np.asarray(e / e.sum(axis=1, keepdims=True))


class GestureClassifier:
    """MLP gesture classifier with the scikit-learn estimator API.

    ``fit(X, y)`` takes feature rows (see :func:`~swarmpaint.gestures.features.features`) and
    gesture names; learned attributes end in ``_`` (``networks_``: the trained networks, one
    after :meth:`fit`, K for an :meth:`ensemble`). :meth:`predict` returns ``"none"`` where the
    top probability is below ``min_confidence``.
    """

    def __init__(
        self,
        hidden_layer_sizes: tuple[int, ...] = (128, 64),
        alpha: float = 1e-4,
        max_iter: int = 60,
        learning_rate_init: float = 1e-3,
        batch_size: int = 256,
        min_confidence: float = GestureConfig().min_confidence,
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
        mean = X_arr.mean(axis=0)
        scale = np.maximum(X_arr.std(axis=0), 1e-6)
        Z = (X_arr - mean) / scale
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
                Z = (X_new - mean) / scale
            mlp.partial_fit(Z.astype(np.float32), labels, classes=present)
            if progress is not None:
                progress(epoch + 1, float(mlp.loss_))
        order = [list(mlp.classes_).index(c) for c in present]
        coefs = [np.asarray(w, float) for w in mlp.coefs_]
        intercepts = [np.asarray(b, float) for b in mlp.intercepts_]
        coefs[-1], intercepts[-1] = coefs[-1][:, order], intercepts[-1][order]
        self.networks_ = [Network(mean, scale, coefs, intercepts)]
        self.classes_ = np.array(present)
        self.n_features_in_ = X_arr.shape[1]
        self.metadata_: dict[str, Any] = {"n_train": len(labels)}
        return self

    @classmethod
    def ensemble(
        cls, models: Sequence[GestureClassifier], min_confidence: float | None = None
    ) -> GestureClassifier:
        """One classifier averaging the probabilities of every network of ``models``.

        All must have the same classes and features; the threshold is the first model's unless
        ``min_confidence`` is given. ``metadata_["members"]`` keeps each model's metadata.
        """
        if not models:
            raise ModelError("an ensemble needs at least one trained model")
        for m in models:
            m._check_fitted()
            if list(m.classes_) != list(models[0].classes_):
                raise ModelError(
                    f"ensemble members disagree on classes: {', '.join(map(str, m.classes_))} vs "
                    f"{', '.join(map(str, models[0].classes_))}; train them on the same gestures"
                )
        networks = [net for m in models for net in m.networks_]
        if len(networks) > MAX_NETWORKS:
            raise ModelError(f"{len(networks)} networks: an ensemble holds at most {MAX_NETWORKS}")
        first = models[0]
        out = cls(**first.get_params())
        if min_confidence is not None:
            out.min_confidence = min_confidence
        out.networks_ = networks
        out.classes_ = first.classes_.copy()
        out.n_features_in_ = first.n_features_in_
        out.metadata_ = {"members": [dict(getattr(m, "metadata_", {})) for m in models]}
        return out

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
        if not hasattr(self, "networks_"):
            raise ModelError("the gesture classifier is not trained: call fit() or load()")

    def predict_proba(self, X: npt.ArrayLike) -> FloatArray:
        """Class probabilities (m, len(classes_)), averaged over the networks; numpy only."""
        self._check_fitted()
        a = np.atleast_2d(np.asarray(X, float))
        if a.shape[1] != self.n_features_in_:
            raise InputDataError(f"X has {a.shape[1]} features, the model {self.n_features_in_}")
        total = self.networks_[0].proba(a)
        for net in self.networks_[1:]:
            total += net.proba(a)
        return np.asarray(total / len(self.networks_))

    def predict(
        self, X: npt.ArrayLike, min_confidence: float | None = None
    ) -> npt.NDArray[np.str_]:
        """Gesture names (m,): the most probable class, ``"none"`` below ``min_confidence``
        (default: the model's) and where a damaged model gives no finite probabilities (NaN's
        argmax is the first class)."""
        threshold = self.min_confidence if min_confidence is None else min_confidence
        proba = self.predict_proba(X)
        best = self.classes_[proba.argmax(axis=1)]
        unsure = ~(proba.max(axis=1) >= threshold) | ~np.isfinite(proba).all(axis=1)
        return np.where(unsure, Gesture.NONE.value, best)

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

    def save(
        self,
        path: str | Path,
        metadata: dict[str, Any] | None = None,
        weights_dtype: str = "float32",
    ) -> Path:
        """Write the model as ``.npz`` (float arrays and JSON metadata, format 2); returns the path.

        ``weights_dtype`` ("float32" or "float16", see :data:`WEIGHT_DTYPES`) is how weights and
        biases are stored; float16 halves the file of an ensemble at a cost of about 1e-3 in
        the probabilities.
        """
        self._check_fitted()
        if weights_dtype not in WEIGHT_DTYPES:
            raise ModelError(
                f"weights_dtype {weights_dtype!r}: expected one of {list(WEIGHT_DTYPES)}"
            )
        dtype = WEIGHT_DTYPES[weights_dtype]
        meta = {
            "format": FORMAT,
            "format_version": FORMAT_VERSION,
            "feature_version": FEATURE_VERSION,
            "classes": [str(c) for c in self.classes_],
            "n_layers": [len(net.coefs) for net in self.networks_],
            "weights_dtype": weights_dtype,
            "min_confidence": self.min_confidence,
            "params": {k: v for k, v in self.get_params().items()},
            "info": {**getattr(self, "metadata_", {}), **(metadata or {})},
        }
        arrays: dict[str, Any] = {}
        for j, net in enumerate(self.networks_):
            arrays[f"k{j}_mean"], arrays[f"k{j}_scale"] = net.mean, net.scale
            for i, (w, b) in enumerate(zip(net.coefs, net.intercepts, strict=True)):
                with np.errstate(over="ignore"):  # an overflow is refused just below
                    arrays[f"k{j}_w{i}"], arrays[f"k{j}_b{i}"] = w.astype(dtype), b.astype(dtype)
        if not all(np.isfinite(a).all() for a in arrays.values()):
            raise ModelError(
                f"gesture model {path}: its weights do not fit {weights_dtype} (largest "
                f"{max(float(np.abs(w).max()) for net in self.networks_ for w in net.coefs):.3g})"
                ": save it as float32"
            )
        _check_size(sum(a.nbytes for a in arrays.values()), f"gesture model {path}")
        meta_bytes = np.frombuffer(json.dumps(meta).encode("utf-8"), dtype=np.uint8)
        out = Path(path)
        out.parent.mkdir(parents=True, exist_ok=True)
        with atomic_write(out, "wb", "gesture model") as fh:
            np.savez_compressed(fh, meta=meta_bytes, **arrays)
        return out

    @classmethod
    def load(cls, path: str | Path | Any) -> GestureClassifier:
        """Read a model written by :meth:`save`; anything else raises :class:`ModelError`."""
        try:
            arrays = read_npz(path, "gesture model", ModelError)
        except ModelError as exc:
            if isinstance(path, str | Path) and not Path(path).is_file():
                raise  # a wrong path: the message says what to fix
            raise ModelError(
                f"{exc}; not a SwarmPaint gesture model: train one with `swarmpaint gestures train`"
            ) from None
        return cls._from_arrays(arrays, str(path))

    @classmethod
    def _from_arrays(cls, arrays: dict[str, npt.NDArray[Any]], where: str) -> GestureClassifier:
        meta = _read_meta(arrays, where)
        legacy = meta["format_version"] == 1
        layers = [meta["n_layers"]] if legacy else meta["n_layers"]
        prefixes = [""] if legacy else [f"k{j}_" for j in range(len(layers))]
        expected = {"meta"}
        for pre, n_layers in zip(prefixes, layers, strict=True):
            expected |= {f"{pre}mean", f"{pre}scale"}
            expected |= {f"{pre}{p}{i}" for p in "wb" for i in range(n_layers)}
        if set(arrays) != expected:
            raise ModelError(f"{where}: arrays {sorted(arrays)} do not match {sorted(expected)}")
        model = cls(min_confidence=float(meta["min_confidence"]))
        model.networks_ = [
            Network(
                _float(arrays, f"{pre}mean", 1, where),
                _float(arrays, f"{pre}scale", 1, where),
                [_float(arrays, f"{pre}w{i}", 2, where) for i in range(n_layers)],
                [_float(arrays, f"{pre}b{i}", 1, where) for i in range(n_layers)],
            )
            for pre, n_layers in zip(prefixes, layers, strict=True)
        ]
        model.classes_ = np.array([str(Gesture(c)) for c in meta["classes"]])
        model.n_features_in_ = N_FEATURES
        model.metadata_ = dict(meta.get("info", {}))
        for j, net in enumerate(model.networks_):
            _check_shapes(net, len(model.classes_), f"{where} network {j}")
        return model


def _check_size(n_bytes: int, what: str) -> None:
    """ModelError when a model of ``n_bytes`` unpacked could not be read back."""
    if n_bytes > 0.99 * MAX_NPZ_BYTES:
        raise ModelError(
            f"{what} would unpack to {n_bytes / 1e6:.0f} MB, more than the "
            f"{MAX_NPZ_BYTES // 1_000_000} MB SwarmPaint reads: use smaller hidden layers or "
            "fewer networks"
        )


def check_model_size(hidden: Sequence[int], members: int, weights_dtype: str) -> None:
    """Refuse, before any training, an ensemble too large to be read back."""
    widths = [N_FEATURES, *hidden, len(GESTURES)]
    weights = sum(a * b + b for a, b in pairwise(widths))
    network_bytes = weights * np.dtype(WEIGHT_DTYPES[weights_dtype]).itemsize + 16 * N_FEATURES
    _check_size(
        members * network_bytes,
        f"a model of {members} network(s) of hidden layers {','.join(map(str, hidden))}",
    )


def _read_meta(arrays: dict[str, npt.NDArray[Any]], where: str) -> dict[str, Any]:
    raw = arrays.get("meta")
    if raw is None or raw.dtype != np.uint8 or raw.ndim != 1:
        raise ModelError(f"{where}: no metadata; not a SwarmPaint gesture model")
    try:
        meta = loads_json(raw.tobytes())
    except InputDataError as exc:
        raise ModelError(f"{where}: metadata is not JSON: {exc}") from exc
    if not isinstance(meta, dict) or meta.get("format") != FORMAT:
        raise ModelError(f"{where}: metadata does not name format {FORMAT!r}")
    version = meta.get("format_version")
    if version not in READABLE_VERSIONS or meta.get("feature_version") != FEATURE_VERSION:
        raise ModelError(
            f"{where}: model format {version} / features {meta.get('feature_version')}, this "
            f"SwarmPaint reads {' or '.join(map(str, READABLE_VERSIONS))} / {FEATURE_VERSION}; "
            "retrain with `swarmpaint gestures train`"
        )
    try:
        classes = [Gesture(c) for c in meta["classes"]]
        if len(set(classes)) != len(classes):
            raise ValueError(f"a class is named twice in {meta['classes']}")
        if Gesture.NONE not in classes or len(classes) < 2:
            raise ValueError(
                f"classes {meta['classes']} need 'none' and a command: without 'none' every "
                "hand would be read as a command"
            )
        if not isinstance(meta.get("info", {}), dict):
            raise ValueError(f"info = {str(meta['info'])[:40]} is not an object")
        confidence = meta["min_confidence"]
        if type(confidence) not in (int, float) or not 0.0 <= confidence <= 1.0:
            raise ValueError(f"min_confidence = {str(confidence)[:40]} is not a number in 0..1")
        layers = [meta["n_layers"]] if version == 1 else meta["n_layers"]
        ok = (
            isinstance(layers, list)
            and 1 <= len(layers) <= MAX_NETWORKS
            and all(type(n) is int and 1 <= n <= MAX_LAYERS for n in layers)
        )
    except (KeyError, TypeError, ValueError) as exc:
        raise ModelError(
            f"{where}: bad classes, min_confidence, layers or info in metadata: {exc}"
        ) from exc
    if not ok:
        raise ModelError(
            f"{where}: n_layers must be an integer from 1 to {MAX_LAYERS} (format 1) or a list of 1 to "
            f"{MAX_NETWORKS} such integers, one per network (format 2)"
        )
    return meta


def _float(arrays: dict[str, npt.NDArray[Any]], key: str, ndim: int, where: str) -> FloatArray:
    a = arrays[key]
    if a.dtype.kind != "f" or a.ndim != ndim or not np.isfinite(a).all():
        raise ModelError(f"{where}: array {key!r} must be finite float with {ndim} dimension(s)")
    return a.astype(np.float64)


def _check_shapes(net: Network, n_classes: int, where: str) -> None:
    width = N_FEATURES
    if net.mean.shape != (width,) or net.scale.shape != (width,):
        raise ModelError(f"{where}: mean/scale must have {width} entries")
    if np.any(net.scale <= 0):
        raise ModelError(f"{where}: scale entries must be positive")
    for i, (w, b) in enumerate(zip(net.coefs, net.intercepts, strict=True)):
        if w.shape[0] != width or b.shape != (w.shape[1],):
            raise ModelError(
                f"{where}: layer {i} has shape {w.shape}, bias {b.shape}, input {width}"
            )
        width = w.shape[1]
    if width != n_classes:
        raise ModelError(f"{where}: {width} outputs for {n_classes} classes")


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


def load_configured(cfg: GestureConfig) -> GestureClassifier:
    """The model of ``cfg.model``, or the shipped one when it is empty."""
    return GestureClassifier.load(cfg.model) if cfg.model else load_default()


def classify(
    obs: HandObservation,
    cfg: GestureConfig | None = None,
    model: GestureClassifier | None = None,
) -> GestureEstimate:
    """Classify one hand with ``model`` (default: the shipped one), rejecting below
    ``cfg.min_confidence`` (default: :class:`GestureConfig`'s)."""
    threshold = (cfg or GestureConfig()).min_confidence
    return (model or load_default()).classify(obs, min_confidence=threshold)
