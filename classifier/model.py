"""The gear-state model: a calibrated classifier, two severity regressors and an out-of-distribution detector.

It works on a feature table: ``X`` of shape (n_samples, n_columns) whose columns are named (by default the
:data:`~classifier.features.FEATURE_NAMES`), the state labels ``y`` and, where known, the severity targets.

Structure after :meth:`GearStateModel.fit`::

    classifier_   CalibratedClassifierCV(FrozenEstimator(pipeline), method="temperature"): the pipeline is fitted
                  on (1 − calibration_fraction) of the data and calibrated on the held-out rest. FrozenEstimator
                  replaces cv="prefit", which scikit-learn 1.6 deprecated and 1.9 rejects. Temperature scaling:
                  one parameter for all classes, so a few hundred held-out rows suffice, and it keeps the argmax
                  of the uncalibrated classifier. The pipeline depends on ``estimator``:
                  "hgb"       Pipeline(StandardScaler, HistGradientBoostingClassifier)
                  "logistic"  Pipeline(signed log sign(x)·log1p(|x|), StandardScaler, LogisticRegression(C)):
                              linear in the logarithm of the level features (for |x| >> 1; near the
                              identity for |x| << 1, e.g. displacements in m), so it extrapolates to
                              operating points (loads, speeds) beyond the training ones, where trees are flat
    crack_regressor_   HistGradientBoostingRegressor: crack length (m), fitted on the cracked and compound rows
    wear_regressor_    HistGradientBoostingRegressor: log10 wear cycles, fitted on the worn and compound rows
    OOD detector       per-state Ledoit-Wolf Gaussians on standardised features (signed-log features first for
                       "logistic"); score = the smallest Mahalanobis distance to a state; threshold = the
                       ood_quantile of the training scores

Single-row diagnosis is fast because :meth:`GearStateModel.fit` also packs the fitted model into flat arrays that
numpy evaluates at once: the trees (:class:`_PackedTrees`), or the coefficients of the logistic regression; it
checks on the calibration rows that this path gives the scikit-learn probabilities to 1e-9, else the model uses
the scikit-learn path (``docs/features.md`` has the timings).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from contextlib import nullcontext
from dataclasses import dataclass
from typing import Any

import numpy as np
from sklearn.base import BaseEstimator, ClassifierMixin
from sklearn.calibration import CalibratedClassifierCV
from sklearn.covariance import LedoitWolf
from sklearn.ensemble import HistGradientBoostingClassifier, HistGradientBoostingRegressor
from sklearn.frozen import FrozenEstimator
from sklearn.linear_model import LogisticRegression
from sklearn.metrics import confusion_matrix, f1_score
from sklearn.model_selection import train_test_split
from sklearn.pipeline import Pipeline
from sklearn.preprocessing import FunctionTransformer, StandardScaler
from sklearn.utils.validation import check_array, check_is_fitted
from threadpoolctl import threadpool_limits

from .exceptions import InvalidSignal, ModelError, QuantityMismatch
from .features import FEATURE_NAMES

__all__ = ["STATES", "QUANTITY_UNITS", "ESTIMATORS", "Diagnosis", "Severity", "GearStateModel", "evaluate"]

#: The gear states, in the order of ``classes_`` and of the probability columns. The one list of state names:
#: simcore labels its signals with them (``FaultState.state``), and the service uses this constant.
STATES: tuple[str, ...] = ("normal", "cracked", "worn", "compound")
#: The state reported for a record out of the model's distribution.
UNKNOWN = "unknown"
#: Measured quantities a model can be trained on, with their SI unit.
QUANTITY_UNITS: dict[str, str] = {"displacement": "m", "acceleration": "m/s^2"}
#: The classifiers :class:`GearStateModel` can use (its ``estimator`` parameter).
ESTIMATORS: tuple[str, ...] = ("hgb", "logistic")
_CRACK_STATES = ("cracked", "compound")
_WEAR_STATES = ("worn", "compound")
#: lbfgs iterations of the logistic regression; standardised inputs converge in far fewer.
_LOGISTIC_MAX_ITER = 5000


@dataclass(frozen=True)
class Severity:
    """Fault size estimates of one record; None unless its state has that fault.

    Attributes
    ----------
    crack_length_m : float or None
        Crack length (m), for ``cracked`` and ``compound``.
    wear_cycles_log10 : float or None
        log10 of the Archard wear cycles (pinion revolutions), for ``worn`` and ``compound``.
    """

    crack_length_m: float | None = None
    wear_cycles_log10: float | None = None

    def to_dict(self) -> dict[str, float | None]:
        return {"crack_length_m": self.crack_length_m, "wear_cycles_log10": self.wear_cycles_log10}


@dataclass(frozen=True)
class Diagnosis:
    """The diagnosis of one record (:meth:`GearStateModel.diagnose`).

    Attributes
    ----------
    state : str
        One of the model's ``classes_``, or ``"unknown"`` when the record is out of distribution.
    predicted_state : str
        The most probable state, even when ``state`` is unknown.
    probabilities : dict of str to float
        State -> calibrated probability, in the order of ``classes_``.
    severity : Severity
    ood : bool
        The record is out of the training distribution.
    ood_score, ood_threshold : float
        Its OOD score (smallest Mahalanobis distance to a state) and the threshold above which it is OOD.
    ood_reason : str or None
        Why the input is outside the model's envelope, when the caller knows (the service sets it, e.g. a
        speed or sample rate outside the training range); None otherwise. The model itself never sets it.
    """

    state: str
    predicted_state: str
    probabilities: dict[str, float]
    severity: Severity
    ood: bool
    ood_score: float
    ood_threshold: float
    ood_reason: str | None = None

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON types, the fields as named here (severity as a dict)."""
        return {
            "state": self.state,
            "predicted_state": self.predicted_state,
            "probabilities": dict(self.probabilities),
            "severity": self.severity.to_dict(),
            "ood": self.ood,
            "ood_score": self.ood_score,
            "ood_threshold": self.ood_threshold,
            "ood_reason": self.ood_reason,
        }


class _PackedTrees:
    """Fitted HistGradientBoosting trees as flat arrays, evaluated for all trees and rows at once.

    Attributes
    ----------
    feature, left, right : ndarray of int, shape (n_trees * n_nodes,)
        Split feature and children of every node; a leaf is its own child, so walking past it stays there.
    threshold, value : ndarray of float, shape (n_trees * n_nodes,)
        Split threshold (go left when ``x <= threshold``) and leaf value.
    offset : ndarray of int, shape (n_trees,)
        Index of each tree's root.
    output : ndarray of int, shape (n_trees,)
        Output column (class) each tree adds to.
    baseline : ndarray, shape (n_outputs,)
        Raw prediction before any tree.
    depth : int
        Largest tree depth.
    """

    def __init__(self, hgb) -> None:
        predictors = hgb._predictors
        baseline = np.asarray(hgb._baseline_prediction, dtype=np.float64).ravel()
        trees = [(k, p.nodes) for iteration in predictors for k, p in enumerate(iteration)]
        n_nodes = max(nodes.shape[0] for _, nodes in trees)
        n_trees = len(trees)
        feature = np.zeros((n_trees, n_nodes), dtype=np.intp)
        threshold = np.zeros((n_trees, n_nodes))
        value = np.zeros((n_trees, n_nodes))
        own = np.broadcast_to(np.arange(n_nodes), (n_trees, n_nodes))
        left = own.copy()
        right = own.copy()
        for t, (_, nodes) in enumerate(trees):
            if np.any(nodes["is_categorical"]):
                raise ModelError("categorical splits are not supported by the packed trees")
            m = nodes.shape[0]
            leaf = nodes["is_leaf"].astype(bool)
            feature[t, :m] = np.where(leaf, 0, nodes["feature_idx"])
            threshold[t, :m] = np.where(leaf, 0.0, nodes["num_threshold"])
            value[t, :m] = nodes["value"]
            left[t, :m] = np.where(leaf, np.arange(m), nodes["left"])
            right[t, :m] = np.where(leaf, np.arange(m), nodes["right"])
        self.offset = np.arange(n_trees) * n_nodes
        self.feature = feature.ravel()
        self.threshold = threshold.ravel()
        self.value = value.ravel()
        self.left = (left + self.offset[:, None]).ravel()
        self.right = (right + self.offset[:, None]).ravel()
        self.output = np.array([k for k, _ in trees], dtype=np.intp)
        self.baseline = baseline
        self.depth = int(max(int(nodes["depth"].max()) for _, nodes in trees))

    def raw(self, X: np.ndarray) -> np.ndarray:
        """Raw predictions, shape (n_rows, n_outputs), for ``X`` of shape (n_rows, n_features)."""
        node = np.broadcast_to(self.offset, (X.shape[0], self.offset.shape[0]))
        rows = np.arange(X.shape[0])[:, None]
        for _ in range(self.depth):
            go_left = X[rows, self.feature[node]] <= self.threshold[node]
            node = np.where(go_left, self.left[node], self.right[node])
        leaf = self.value[node]
        out = np.tile(self.baseline, (X.shape[0], 1))
        for k in range(self.baseline.shape[0]):
            out[:, k] += leaf[:, self.output == k].sum(axis=1)
        return out


def _softmax(z: np.ndarray) -> np.ndarray:
    e = np.exp(z - z.max(axis=1, keepdims=True))
    return e / e.sum(axis=1, keepdims=True)


def _signed_log(X: np.ndarray) -> np.ndarray:
    """sign(x)·log(1 + |x|), elementwise: the logarithm of level features (RMS, peak-to-peak) and of the heavy
    tails of the moment features (M6A, M8A), continuous through 0 for features of either sign (dB levels)."""
    return np.sign(X) * np.log1p(np.abs(X))


class GearStateModel(ClassifierMixin, BaseEstimator):
    """Classify the gear state from condition features, estimate the fault severity, flag unknown inputs.

    Parameters
    ----------
    features : sequence of str, optional
        Columns of the feature table to use, e.g. :data:`~classifier.features.PAPER_FEATURES`. Default: all
        columns given to :meth:`fit`.
    quantity : {"displacement", "acceleration"}
        Measured quantity the features were computed from.
    unit : str, optional
        Unit of that quantity; default its SI unit (``m`` or ``m/s^2``).
    estimator : {"hgb", "logistic"}
        The state classifier. ``"hgb"`` (default): gradient-boosted trees, for feature tables that cover the
        operating range densely (synthetic datasets). ``"logistic"``: multinomial logistic regression on the
        signed logarithm of the standardised features, for few recordings at a few operating points: trees are
        constant outside the training range, a linear model in the logarithm of the levels follows a trend in
        load or speed (a model trained on two loads of a real gearbox classified the other three; see
        ``docs/realdata.md``). The severity regressors are gradient-boosted trees with either.
    logistic_c : float
        Inverse L2 regularisation strength of the logistic regression (scikit-learn's ``C``, on standardised
        inputs), > 0. Weak by default (10): a rule that holds at every load is often a ratio of two levels that
        both grow with the load, i.e. equal and opposite coefficients of two correlated inputs, and a strong
        penalty (0.1, 1) pulls such coefficients towards each other's sign and breaks the rule away from the
        training loads. On the real gearbox data C = 10 was as good as or better than 0.1 and 1 in every
        configuration tried (``docs/realdata.md``).
    max_iter : int
        Boosting iterations of the classifier (``"hgb"``) and of the regressors.
    learning_rate : float
        Boosting learning rate.
    max_leaf_nodes : int
        Leaves per tree.
    calibration_fraction : float
        Fraction of the rows held out (stratified) to calibrate the probabilities, in (0, 1).
    ood_quantile : float
        Quantile of the training OOD scores used as the threshold, in (0, 1).
    random_state : int
        Seed of the split and the estimators.
    n_threads : int or None
        OpenMP/BLAS threads while fitting (and on the scikit-learn prediction path); None leaves the libraries'
        defaults. 1 is the default because at this data size threads gain little and, on a busy machine, cost a
        lot: fitting 2000 x 13 took 0.9 s with 1 thread and 10–17 s with 2 OpenMP threads on a 2-core machine
        whose other core was busy (0.6 s with 2 threads when idle).

    Attributes
    ----------
    classes_ : ndarray of str
        States seen in training, in :data:`STATES` order.
    columns_ : tuple of str
        Names of the columns of ``X`` given to :meth:`fit`; ``predict`` takes the same columns.
    features_ : tuple of str
        Columns used.
    n_features_in_ : int
        ``len(columns_)``.
    unit_ : str
        Unit of the quantity.
    classifier_ : CalibratedClassifierCV
    crack_regressor_, wear_regressor_ : HistGradientBoostingRegressor or None
        None when training had no row with that fault and a finite target.
    ood_threshold_ : float
        OOD score above which a row is out of distribution.
    training_summary_ : dict
        Row counts per state and split, and the severity target ranges (JSON-serialisable).
    fast_path_ : bool
        Whether the packed prediction path (trees, or the logistic coefficients) was verified against
        scikit-learn and is used.
    """

    def __init__(
        self,
        features: Sequence[str] | None = None,
        quantity: str = "displacement",
        unit: str | None = None,
        *,
        estimator: str = "hgb",
        logistic_c: float = 10.0,
        max_iter: int = 100,
        learning_rate: float = 0.1,
        max_leaf_nodes: int = 15,
        calibration_fraction: float = 0.25,
        ood_quantile: float = 0.995,
        random_state: int = 0,
        n_threads: int | None = 1,
    ) -> None:
        self.features = features
        self.quantity = quantity
        self.unit = unit
        self.estimator = estimator
        self.logistic_c = logistic_c
        self.max_iter = max_iter
        self.learning_rate = learning_rate
        self.max_leaf_nodes = max_leaf_nodes
        self.calibration_fraction = calibration_fraction
        self.ood_quantile = ood_quantile
        self.random_state = random_state
        self.n_threads = n_threads

    #: What a model saved by an earlier version lacks, with the value that reproduces its behaviour.
    _LEGACY_STATE = {"estimator": "hgb", "logistic_c": 10.0, "_fast_linear": None, "_ood_log": False}

    def __setstate__(self, state: dict) -> None:
        """Load a saved model (skops calls this); a model saved before ``estimator`` existed is an hgb one."""
        super().__setstate__({**self._LEGACY_STATE, **state})

    def _threads(self):
        return nullcontext() if self.n_threads is None else threadpool_limits(limits=self.n_threads)

    # ------------------------------------------------------------------ fit
    def fit(
        self,
        X,
        y,
        *,
        feature_names: Sequence[str] | None = None,
        crack_length_m=None,
        wear_cycles_log10=None,
    ):
        """Fit the classifier, its calibration, the severity regressors and the OOD detector.

        Parameters
        ----------
        X : array_like, shape (n_samples, n_columns)
            Feature table, finite.
        y : array_like of str, shape (n_samples,)
            States, each one of :data:`STATES`.
        feature_names : sequence of str, optional
            Names of the columns of ``X``; default :data:`~classifier.features.FEATURE_NAMES` (then ``X`` must
            have exactly those columns).
        crack_length_m : array_like, shape (n_samples,), optional
            Crack length (m). Only rows with state cracked or compound and a finite value are used.
        wear_cycles_log10 : array_like, shape (n_samples,), optional
            log10 of the wear cycles. Only rows with state worn or compound and a finite value are used.

        Returns
        -------
        self

        Raises
        ------
        ModelError
            A non-finite or non-2-D table, unknown labels, an unknown quantity or feature, or too few rows per
            state for the calibration split.
        """
        with self._threads():
            return self._fit(X, y, feature_names, crack_length_m, wear_cycles_log10)

    def _fit(self, X, y, feature_names, crack_length_m, wear_cycles_log10):
        if self.quantity not in QUANTITY_UNITS:
            raise ModelError(f"quantity must be one of {tuple(QUANTITY_UNITS)}, got {self.quantity!r}")
        if not 0.0 < self.calibration_fraction < 1.0:
            raise ModelError(f"calibration_fraction must be in (0, 1), got {self.calibration_fraction!r}")
        if not 0.0 < self.ood_quantile < 1.0:
            raise ModelError(f"ood_quantile must be in (0, 1), got {self.ood_quantile!r}")
        if self.estimator not in ESTIMATORS:
            raise ModelError(f"estimator must be one of {ESTIMATORS}, got {self.estimator!r}")
        if self.estimator == "logistic" and not (np.isfinite(self.logistic_c) and self.logistic_c > 0):
            raise ModelError(f"logistic_c must be a finite number > 0, got {self.logistic_c!r}")
        try:
            X = check_array(X, dtype=np.float64)
        except ValueError as exc:
            raise ModelError(f"feature table: {exc}") from None
        columns = tuple(FEATURE_NAMES if feature_names is None else (str(c) for c in feature_names))
        if len(columns) != X.shape[1]:
            raise ModelError(f"X has {X.shape[1]} columns but {len(columns)} feature names")
        used = columns if self.features is None else tuple(self.features)
        missing = [f for f in used if f not in columns]
        if missing or not used:
            raise ModelError(f"features {missing} are not columns of X {columns}")
        y = np.asarray(y).astype(str)
        if y.shape != (X.shape[0],):
            raise ModelError(f"y has shape {y.shape}, expected ({X.shape[0]},)")
        unknown = sorted(str(s) for s in set(y) - set(STATES))
        if unknown:
            raise ModelError(f"unknown states {unknown}; expected a subset of {STATES}")
        classes = np.array([s for s in STATES if s in set(y)])
        if classes.shape[0] < 2:
            raise ModelError(f"training needs at least 2 states, got {classes.tolist()}")

        self.columns_ = columns
        self.features_ = used
        self.n_features_in_ = len(columns)
        self.unit_ = self.unit if self.unit is not None else QUANTITY_UNITS[self.quantity]
        self.classes_ = classes
        self._cols = np.array([columns.index(f) for f in used], dtype=np.intp)
        Xf = X[:, self._cols]
        index = {str(c): k for k, c in enumerate(classes)}
        code = np.array([index[s] for s in y], dtype=np.intp)  # index into classes_ (STATES order)

        counts = {str(c): int(np.sum(y == c)) for c in classes}
        try:
            X_fit, X_cal, c_fit, c_cal = train_test_split(
                Xf, code, test_size=self.calibration_fraction, stratify=code, random_state=self.random_state
            )
        except ValueError as exc:
            raise ModelError(f"cannot hold out a stratified calibration split from {counts}: {exc}") from None
        pipe = self._pipeline().fit(X_fit, c_fit)
        # The frozen pipeline is not refitted, so the folds of CalibratedClassifierCV only decide which rows
        # cross_val_predict scores (all of them, with the same predictions): any cv >= 2 gives the same
        # calibrator. scikit-learn's default 5-fold split needs >= 5 calibration rows per state, so small
        # datasets use fewer folds rather than fail.
        cal_counts = np.bincount(c_cal, minlength=classes.shape[0])
        cal_folds = int(min(5, cal_counts.min()))
        if cal_folds < 2:
            raise ModelError(
                f"the calibration split ({self.calibration_fraction:.0%} of {counts}) has "
                f"{dict(zip(classes.tolist(), cal_counts.tolist(), strict=True))} rows per state; every state "
                "needs at least 2 (more training rows or a larger calibration_fraction)"
            )
        try:
            self.classifier_ = CalibratedClassifierCV(
                FrozenEstimator(pipe), method="temperature", cv=cal_folds
            ).fit(X_cal, c_cal)
        except ValueError as exc:
            raise ModelError(f"cannot calibrate on the held-out rows {cal_counts.tolist()}: {exc}") from None

        crack = self._target(crack_length_m, X.shape[0], "crack_length_m")
        wear = self._target(wear_cycles_log10, X.shape[0], "wear_cycles_log10")
        crack_rows = np.isin(y, _CRACK_STATES) & np.isfinite(crack)
        wear_rows = np.isin(y, _WEAR_STATES) & np.isfinite(wear)
        self.crack_regressor_ = self._fit_regressor(Xf[crack_rows], crack[crack_rows])
        self.wear_regressor_ = self._fit_regressor(Xf[wear_rows], wear[wear_rows])

        self._fit_ood(Xf, code)
        self.training_summary_ = {
            "n_samples": int(X.shape[0]),
            "n_fit": int(X_fit.shape[0]),
            "n_calibration": int(X_cal.shape[0]),
            "state_counts": counts,
            "crack_length_m_range": _range(crack[crack_rows]),
            "wear_cycles_log10_range": _range(wear[wear_rows]),
        }
        self._pack(X_cal)
        return self

    def _pipeline(self) -> Pipeline:
        """The unfitted state classifier of ``estimator``."""
        if self.estimator == "logistic":
            return Pipeline(
                [
                    ("signed_log", FunctionTransformer(_signed_log)),
                    ("scale", StandardScaler()),
                    (
                        "logistic",
                        LogisticRegression(
                            C=self.logistic_c, max_iter=_LOGISTIC_MAX_ITER, random_state=self.random_state
                        ),
                    ),
                ]
            )
        return Pipeline(
            [
                ("scale", StandardScaler()),
                (
                    "hgb",
                    HistGradientBoostingClassifier(
                        max_iter=self.max_iter,
                        learning_rate=self.learning_rate,
                        max_leaf_nodes=self.max_leaf_nodes,
                        early_stopping=False,
                        random_state=self.random_state,
                    ),
                ),
            ]
        )

    @staticmethod
    def _target(values, n: int, name: str) -> np.ndarray:
        if values is None:
            return np.full(n, np.nan)
        values = np.asarray(values, dtype=np.float64)
        if values.shape != (n,):
            raise ModelError(f"{name} has shape {values.shape}, expected ({n},)")
        return values

    def _fit_regressor(self, X: np.ndarray, target: np.ndarray):
        if X.shape[0] < 2:
            return None
        return HistGradientBoostingRegressor(
            max_iter=self.max_iter,
            learning_rate=self.learning_rate,
            max_leaf_nodes=self.max_leaf_nodes,
            early_stopping=False,
            random_state=self.random_state,
        ).fit(X, target)

    def _fit_ood(self, Xf: np.ndarray, code: np.ndarray) -> None:
        # The OOD Gaussians live where the classifier works: on the signed logarithm for "logistic" (levels are
        # closer to Gaussian there, and a change of load scales them), on the features themselves for "hgb".
        self._ood_log = self.estimator == "logistic"
        Xo = _signed_log(Xf) if self._ood_log else Xf
        scaler = StandardScaler().fit(Xo)
        Z = scaler.transform(Xo)
        centers, precisions = [], []
        for k in range(self.classes_.shape[0]):
            lw = LedoitWolf().fit(Z[code == k])
            centers.append(lw.location_)
            precisions.append(lw.precision_)
        self._ood_mean = scaler.mean_
        self._ood_scale = scaler.scale_
        self._ood_centers = np.array(centers)
        self._ood_precisions = np.array(precisions)
        self.ood_threshold_ = float(np.quantile(self._ood_score(Xf), self.ood_quantile))

    def _pack(self, X_cal: np.ndarray) -> None:
        """Build the packed fast path and keep it only if it reproduces scikit-learn on ``X_cal``."""
        self.fast_path_ = False
        try:
            pipe = self.classifier_.calibrated_classifiers_[0].estimator.estimator
            calibrator = self.classifier_.calibrated_classifiers_[0].calibrators[0]
            self._fast_beta = float(calibrator.beta_)
            if self.estimator == "logistic":
                scale, lr = pipe[1], pipe[-1]
                self._fast_scale = None
                self._fast_cls = None
                # Folded into one affine map of the signed-log features: z = ((s − mean) / scale) · Wᵀ + b.
                coef = np.asarray(lr.coef_, dtype=np.float64) / scale.scale_[None, :]
                self._fast_linear = (coef.T.copy(), np.asarray(lr.intercept_, dtype=np.float64) - coef @ scale.mean_)
            else:
                self._fast_scale = (pipe[0].mean_, pipe[0].scale_)
                self._fast_linear = None
                self._fast_cls = _PackedTrees(pipe[-1])
            self._fast_reg = {
                name: (None if reg is None else _PackedTrees(reg))
                for name, reg in (("crack", self.crack_regressor_), ("wear", self.wear_regressor_))
            }
            ok = np.allclose(self._proba_fast(X_cal), self.classifier_.predict_proba(X_cal), rtol=0, atol=1e-9)
            for name, reg in (("crack", self.crack_regressor_), ("wear", self.wear_regressor_)):
                if reg is not None:
                    ok = ok and np.allclose(self._fast_reg[name].raw(X_cal)[:, 0], reg.predict(X_cal), atol=1e-9)
        except (AttributeError, IndexError, KeyError, TypeError, ValueError, ModelError):
            ok = False
        self.fast_path_ = bool(ok)

    # -------------------------------------------------------------- predict
    def _select(self, X) -> np.ndarray:
        check_is_fitted(self)
        try:
            X = check_array(X, dtype=np.float64)
        except ValueError as exc:
            raise InvalidSignal(f"feature table: {exc}") from None
        if X.shape[1] != self.n_features_in_:
            raise InvalidSignal(f"X has {X.shape[1]} columns, expected {self.n_features_in_}: {self.columns_}")
        return X[:, self._cols]

    def _proba_fast(self, Xf: np.ndarray) -> np.ndarray:
        if self._fast_linear is not None:
            weights, intercept = self._fast_linear
            raw = _signed_log(Xf) @ weights + intercept
        else:
            mean, scale = self._fast_scale
            raw = self._fast_cls.raw((Xf - mean) / scale)
        if raw.shape[1] == 1:  # binary: one decision value d, logits (-d, d) as in CalibratedClassifierCV
            raw = np.hstack([-raw, raw])
        return _softmax(self._fast_beta * raw)

    def _proba(self, Xf: np.ndarray) -> np.ndarray:
        if self.fast_path_:
            return self._proba_fast(Xf)
        with self._threads():
            return self.classifier_.predict_proba(Xf)

    def _ood_score(self, Xf: np.ndarray) -> np.ndarray:
        if self._ood_log:
            Xf = _signed_log(Xf)
        Z = (Xf - self._ood_mean) / self._ood_scale
        D = Z[:, None, :] - self._ood_centers[None, :, :]
        d2 = np.einsum("nki,kij,nkj->nk", D, self._ood_precisions, D)
        return np.sqrt(np.maximum(d2.min(axis=1), 0.0))

    def _severity(self, Xf: np.ndarray, name: str) -> np.ndarray:
        reg = self.crack_regressor_ if name == "crack" else self.wear_regressor_
        if reg is None:
            return np.full(Xf.shape[0], np.nan)
        if self.fast_path_:
            out = self._fast_reg[name].raw(Xf)[:, 0]
        else:
            with self._threads():
                out = reg.predict(Xf)
        return np.maximum(out, 0.0) if name == "crack" else out

    def predict_proba(self, X) -> np.ndarray:
        """Calibrated state probabilities.

        Parameters
        ----------
        X : array_like, shape (n_samples, n_features_in_)
            Feature table with the columns given to :meth:`fit`.

        Returns
        -------
        ndarray, shape (n_samples, n_classes)
            Columns in ``classes_`` order; rows sum to 1.
        """
        return self._proba(self._select(X))

    def predict(self, X) -> np.ndarray:
        """Most probable state of each row, shape (n_samples,), never "unknown" (see :meth:`diagnose`)."""
        return self.classes_[np.argmax(self.predict_proba(X), axis=1)]

    def predict_severity(self, X) -> dict[str, np.ndarray]:
        """Severity estimates of each row, whatever its state.

        Returns
        -------
        dict
            ``crack_length_m`` (m, ≥ 0) and ``wear_cycles_log10``, arrays of shape (n_samples,); NaN when the
            model has no regressor for that fault.
        """
        Xf = self._select(X)
        return {"crack_length_m": self._severity(Xf, "crack"), "wear_cycles_log10": self._severity(Xf, "wear")}

    def ood_score(self, X) -> np.ndarray:
        """Out-of-distribution score (smallest Mahalanobis distance to a state), shape (n_samples,)."""
        return self._ood_score(self._select(X))

    def is_ood(self, X) -> np.ndarray:
        """Whether each row is out of distribution (score above ``ood_threshold_``), shape (n_samples,)."""
        return self.ood_score(X) > self.ood_threshold_

    def diagnose(self, features: Mapping[str, float], quantity: str, *, unit: str | None = None) -> Diagnosis:
        """Diagnosis of one record from its features.

        Parameters
        ----------
        features : mapping of str to float
            Feature values, e.g. from :func:`~classifier.features.extract_features`; must hold every name in
            ``features_`` (other keys are ignored).
        quantity : str
            Quantity the features were computed from; must equal the trained ``quantity``.
        unit : str, optional
            Its unit; when given, must equal ``unit_``.

        Returns
        -------
        Diagnosis

        Raises
        ------
        QuantityMismatch
            ``quantity`` or ``unit`` differs from the trained one.
        InvalidSignal
            A feature is missing or not finite.
        """
        check_is_fitted(self)
        if str(quantity).strip().lower() != self.quantity:
            raise QuantityMismatch("quantity", self.quantity, str(quantity))
        if unit is not None and unit != self.unit_:
            raise QuantityMismatch("unit", self.unit_, str(unit))
        missing = [f for f in self.features_ if f not in features]
        if missing:
            raise InvalidSignal(f"features {missing} are missing")
        row = np.array([[float(features[f]) for f in self.features_]])
        if not np.all(np.isfinite(row)):
            bad = [f for f, v in zip(self.features_, row[0], strict=True) if not np.isfinite(v)]
            raise InvalidSignal(f"features {bad} are not finite")
        proba = self._proba(row)[0]
        best = str(self.classes_[int(np.argmax(proba))])
        score = float(self._ood_score(row)[0])
        ood = score > self.ood_threshold_
        state = UNKNOWN if ood else best
        crack = float(self._severity(row, "crack")[0]) if state in _CRACK_STATES else np.nan
        wear = float(self._severity(row, "wear")[0]) if state in _WEAR_STATES else np.nan
        return Diagnosis(
            state=state,
            predicted_state=best,
            probabilities={str(c): float(p) for c, p in zip(self.classes_, proba, strict=True)},
            severity=Severity(
                crack_length_m=None if np.isnan(crack) else crack,
                wear_cycles_log10=None if np.isnan(wear) else wear,
            ),
            ood=bool(ood),
            ood_score=score,
            ood_threshold=float(self.ood_threshold_),
        )


def _range(v: np.ndarray) -> list[float] | None:
    return None if v.shape[0] == 0 else [float(v.min()), float(v.max())]


def evaluate(model: GearStateModel, X, y, *, crack_length_m=None, wear_cycles_log10=None) -> dict:
    """Classification and severity metrics of a fitted model on a (held-out) feature table.

    Parameters
    ----------
    model : GearStateModel
        Fitted model.
    X : array_like, shape (n_samples, n_features_in_)
        Feature table with the model's columns.
    y : array_like of str, shape (n_samples,)
        True states.
    crack_length_m, wear_cycles_log10 : array_like, shape (n_samples,), optional
        True severities; the MAE is over the rows whose true state has that fault and whose target is finite.

    Returns
    -------
    dict
        JSON-serialisable: ``n_samples``, ``accuracy``, ``macro_f1``, ``f1_per_class`` (state -> F1),
        ``labels`` (order of the confusion matrix), ``confusion_matrix`` (rows true, columns predicted),
        ``crack_length_mae_m`` and ``wear_cycles_log10_mae`` (None without targets), ``ood_fraction``.
    """
    y = np.asarray(y).astype(str)
    pred = model.predict(X)
    labels = [s for s in STATES if s in set(y) or s in set(model.classes_)]
    f1 = f1_score(y, pred, labels=labels, average=None, zero_division=0.0)
    present = [i for i, s in enumerate(labels) if s in set(y)]
    sev = model.predict_severity(X)
    out = {
        "n_samples": int(y.shape[0]),
        "accuracy": float(np.mean(pred == y)),
        "macro_f1": float(np.mean(f1[present])),
        "f1_per_class": {labels[i]: float(f1[i]) for i in present},
        "labels": labels,
        "confusion_matrix": confusion_matrix(y, pred, labels=labels).tolist(),
        "crack_length_mae_m": None,
        "wear_cycles_log10_mae": None,
        "ood_fraction": float(np.mean(model.is_ood(X))),
    }
    for key, truth, states, est in (
        ("crack_length_mae_m", crack_length_m, _CRACK_STATES, sev["crack_length_m"]),
        ("wear_cycles_log10_mae", wear_cycles_log10, _WEAR_STATES, sev["wear_cycles_log10"]),
    ):
        if truth is None:
            continue
        truth = np.asarray(truth, dtype=np.float64)
        rows = np.isin(y, states) & np.isfinite(truth) & np.isfinite(est)
        if rows.any():
            out[key] = float(np.mean(np.abs(est[rows] - truth[rows])))
    return out
