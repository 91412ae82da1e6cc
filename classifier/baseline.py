"""Healthy baselines of one machine: features relative to its healthy references, and novelty against them.

A model trained elsewhere (on simulated signals, on another machine) meets a machine whose healthy levels it has
never seen. Two tools compare a record with the same machine's own healthy records instead:

- :class:`HealthyBaseline` keeps healthy feature rows with their operating points and expresses a new record
  relative to the healthy rows nearest to its operating point: the log-ratio for positive level features
  (:data:`LOG_RATIO_FEATURES`: 0 means "as when healthy", +0.69 "twice as large"), the difference for the
  others (dB levels, kurtosis and the other moments, shares).
- :class:`NoveltyDetector` measures how far a record is from the healthy rows: the Mahalanobis distance with a
  Ledoit-Wolf covariance on a few features (by default the logarithm of RMS and peak-to-peak, kurtosis and
  crest factor, which need neither the shaft speed nor the tooth count), and says which feature moved and in
  which direction (z-scores), so that an alarm can read "rms +4.2 sigma above the baseline".

Both are plain data once fitted: ``to_dict`` gives JSON types and ``from_dict`` reads them back (no pickle).
A feature name may carry a channel prefix (``"a1.rms"``); the rules above look at the part after the last dot.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.stats import chi2
from sklearn.covariance import LedoitWolf

from .exceptions import InvalidSignal, ModelError

__all__ = [
    "LOG_RATIO_FEATURES",
    "NOVELTY_FEATURES",
    "HealthyBaseline",
    "Novelty",
    "NoveltyDetector",
]

#: Positive level features: relative to the baseline as log-ratios, and log-transformed for the novelty distance
#: when they are level features in signal units (:data:`_LOG_FEATURES`).
LOG_RATIO_FEATURES: frozenset[str] = frozenset(
    {"rms", "peak_to_peak", "sideband_rms", "crest_factor", "tsa_crest_factor", "fm0", "energy_ratio"}
)
#: The novelty detector's default features: the time-domain set, valid at any rate, speed and tooth count.
NOVELTY_FEATURES: tuple[str, ...] = ("rms", "kurtosis", "peak_to_peak", "crest_factor")
#: Features in signal units, log-transformed by default in the novelty distance (a load change scales them).
_LOG_FEATURES = frozenset({"rms", "peak_to_peak", "sideband_rms"})
_VERSION = 1


def _base(name: str) -> str:
    """The feature part of a possibly channel-prefixed name (``"a1.rms"`` -> ``"rms"``)."""
    return name.rsplit(".", 1)[-1]


def _table(rows, feature_names: Sequence[str] | None, needed: Sequence[str], what: str) -> np.ndarray:
    """The columns ``needed`` of a feature table (2-D array with ``feature_names``, or a sequence of mappings)."""
    if isinstance(rows, np.ndarray) or (feature_names is not None):
        X = np.asarray(rows, dtype=np.float64)
        names = list(feature_names) if feature_names is not None else list(needed)
        if X.ndim != 2 or X.shape[1] != len(names):
            raise ModelError(f"{what}: X has shape {X.shape}, expected (n_rows, {len(names)}) for columns {names}")
        missing = [f for f in needed if f not in names]
        if missing:
            raise ModelError(f"{what}: features {missing} are not columns of X {names}")
        X = X[:, [names.index(f) for f in needed]]
    else:
        rows = list(rows)
        for i, row in enumerate(rows):
            missing = [f for f in needed if f not in row]
            if missing:
                raise ModelError(f"{what}: row {i} lacks the features {missing}")
        X = np.array([[float(row[f]) for f in needed] for row in rows], dtype=np.float64).reshape(len(rows), -1)
    bad = ~np.isfinite(X)
    if bad.any():
        i, j = (int(v[0]) for v in np.nonzero(bad))
        raise ModelError(f"{what}: {int(bad.sum())} values are not finite (first: row {i}, {needed[j]})")
    return X


def _row(features: Mapping[str, float], names: Sequence[str]) -> np.ndarray:
    missing = [f for f in names if f not in features]
    if missing:
        raise InvalidSignal(f"features {missing} are missing")
    x = np.array([float(features[f]) for f in names], dtype=np.float64)
    bad = [f for f, v in zip(names, x, strict=True) if not np.isfinite(v)]
    if bad:
        raise InvalidSignal(f"features {bad} are not finite")
    return x


def _field(data: Mapping[str, Any], key: str, kind: str):
    if not isinstance(data, Mapping) or key not in data:
        raise ModelError(f"{kind}.from_dict: the field {key!r} is missing")
    return data[key]


def _array(data: Mapping[str, Any], key: str, kind: str, shape: tuple[int, ...]) -> np.ndarray:
    try:
        a = np.asarray(_field(data, key, kind), dtype=np.float64)
    except (TypeError, ValueError):
        raise ModelError(f"{kind}.from_dict: {key} is not an array of numbers") from None
    if a.shape != shape:
        raise ModelError(f"{kind}.from_dict: {key} has shape {a.shape}, expected {shape}")
    if not np.all(np.isfinite(a)):
        raise ModelError(f"{kind}.from_dict: {key} holds non-finite values")
    return a


def _names(data: Mapping[str, Any], key: str, kind: str) -> tuple[str, ...]:
    names = _field(data, key, kind)
    if not isinstance(names, list) or not all(isinstance(n, str) for n in names):
        raise ModelError(f"{kind}.from_dict: {key} must be a list of feature names, got {names!r}")
    return tuple(names)


def _check_header(data: Mapping[str, Any], kind: str) -> None:
    if _field(data, "kind", kind) != kind:
        raise ModelError(f"{kind}.from_dict: kind is {data['kind']!r}, expected {kind!r}")
    if _field(data, "version", kind) != _VERSION:
        raise ModelError(f"{kind}.from_dict: version {data['version']!r} is not supported (this code reads 1)")


# --------------------------------------------------------------------------------------------- HealthyBaseline
class HealthyBaseline:
    """Healthy feature rows of one machine with their operating points; features relative to the nearest ones.

    The reference at an operating point is the per-feature median of the ``k_nearest`` healthy rows nearest to
    it, by the distance in speed and torque normalised by the baseline's span of each (an axis on which every
    row has the same value does not count). Commissioning on a grid with at least ``k_nearest`` rows per point
    therefore compares with the rows of the nearest grid point; commissioning at scattered operating points
    with the ``k_nearest`` closest rows.

    Parameters
    ----------
    k_nearest : int
        Healthy rows whose median is the reference, >= 1.

    Attributes
    ----------
    features_ : tuple of str
        Feature names of the rows.
    rows_ : ndarray, shape (n_rows, n_features)
    speed_rpm_, torque_nm_ : ndarray, shape (n_rows,)
        Operating point of each row (r/min, N·m).
    """

    def __init__(self, k_nearest: int = 5) -> None:
        self.k_nearest = k_nearest

    def fit(self, rows, speed_rpm, torque_nm, *, feature_names: Sequence[str] | None = None) -> HealthyBaseline:
        """Keep the healthy rows.

        Parameters
        ----------
        rows : sequence of mappings, or array_like of shape (n_rows, n_features)
            Feature rows (e.g. from :func:`~classifier.features.extract_features`); an array needs
            ``feature_names``. Mappings keep the keys of the first row.
        speed_rpm, torque_nm : array_like, shape (n_rows,)
            Operating point of each row (r/min, N·m), finite.
        feature_names : sequence of str, optional
            Column names of an array ``rows``.

        Returns
        -------
        self

        Raises
        ------
        ModelError
            No rows, non-finite values, operating points of the wrong length, an invalid ``k_nearest``, or a
            level feature (:data:`LOG_RATIO_FEATURES`) that is not positive.
        """
        if isinstance(self.k_nearest, bool) or not isinstance(self.k_nearest, int) or self.k_nearest < 1:
            raise ModelError(f"k_nearest must be an integer >= 1, got {self.k_nearest!r}")
        if feature_names is None and not isinstance(rows, np.ndarray):
            rows = list(rows)
            if not rows:
                raise ModelError("HealthyBaseline.fit: no healthy rows")
            names = tuple(str(k) for k in rows[0])
        elif feature_names is None:
            raise ModelError("HealthyBaseline.fit: an array of rows needs feature_names")
        else:
            names = tuple(str(f) for f in feature_names)
        X = _table(rows, names if feature_names is not None else None, names, "HealthyBaseline.fit")
        if X.shape[0] == 0:
            raise ModelError("HealthyBaseline.fit: no healthy rows")
        ops = []
        for key, values in (("speed_rpm", speed_rpm), ("torque_nm", torque_nm)):
            v = np.asarray(values, dtype=np.float64).reshape(-1)
            if v.shape != (X.shape[0],) or not np.all(np.isfinite(v)):
                raise ModelError(f"HealthyBaseline.fit: {key} must be {X.shape[0]} finite values, got shape {v.shape}")
            ops.append(v)
        self._set(names, X, ops[0], ops[1])
        return self

    def _set(self, names: tuple[str, ...], X: np.ndarray, speed: np.ndarray, torque: np.ndarray) -> None:
        ratio = [j for j, f in enumerate(names) if _base(f) in LOG_RATIO_FEATURES]
        if ratio and not np.all(X[:, ratio] > 0):
            bad = [names[j] for j in ratio if not np.all(X[:, j] > 0)]
            raise ModelError(f"HealthyBaseline: the level features {bad} must be > 0 in every healthy row")
        self.features_ = names
        self.rows_ = X
        self.speed_rpm_ = speed
        self.torque_nm_ = torque
        self._ratio = np.array([_base(f) in LOG_RATIO_FEATURES for f in names])
        self._span = np.array([np.ptp(speed), np.ptp(torque)])

    def _check_fitted(self) -> None:
        if not hasattr(self, "rows_"):
            raise ModelError("the HealthyBaseline is not fitted (call fit or from_dict first)")

    def distances(self, speed_rpm: float, torque_nm: float) -> np.ndarray:
        """Normalised operating-point distance of every healthy row to (``speed_rpm``, ``torque_nm``), shape
        (n_rows,): sqrt(Σ (Δ / span)²) over the axes whose span is > 0."""
        self._check_fitted()
        q = np.array([speed_rpm, torque_nm], dtype=np.float64)
        if not np.all(np.isfinite(q)):
            raise InvalidSignal(f"operating point must be finite, got speed_rpm={speed_rpm!r}, torque_nm={torque_nm!r}")
        ops = np.column_stack([self.speed_rpm_, self.torque_nm_])
        used = self._span > 0
        d = (ops[:, used] - q[used]) / self._span[used]
        return np.sqrt(np.sum(d * d, axis=1))

    def nearest(self, speed_rpm: float, torque_nm: float) -> np.ndarray:
        """Indices of the ``k_nearest`` healthy rows nearest to the operating point (ties: the earlier rows),
        nearest first."""
        d = self.distances(speed_rpm, torque_nm)
        return np.argsort(d, kind="stable")[: min(self.k_nearest, d.shape[0])]

    def reference(self, speed_rpm: float, torque_nm: float) -> dict[str, float]:
        """Per-feature median of the nearest healthy rows: the healthy record expected at this operating point."""
        ref = np.median(self.rows_[self.nearest(speed_rpm, torque_nm)], axis=0)
        return {f: float(v) for f, v in zip(self.features_, ref, strict=True)}

    def relative(self, features: Mapping[str, float], speed_rpm: float, torque_nm: float) -> dict[str, float]:
        """A record's features relative to the healthy reference at its operating point.

        Parameters
        ----------
        features : mapping of str to float
            Must hold every feature of the baseline (other keys are ignored).
        speed_rpm, torque_nm : float
            Operating point of the record (r/min, N·m).

        Returns
        -------
        dict of str to float
            For each baseline feature: ln(value / reference) for :data:`LOG_RATIO_FEATURES`, value − reference
            for the others. 0 everywhere for a record equal to the reference.

        Raises
        ------
        InvalidSignal
            A feature is missing or not finite, a level feature is not positive, or the operating point is not
            finite.
        """
        self._check_fitted()
        x = _row(features, self.features_)
        ref = np.median(self.rows_[self.nearest(speed_rpm, torque_nm)], axis=0)
        if np.any(x[self._ratio] <= 0):
            bad = [f for f, r, v in zip(self.features_, self._ratio, x, strict=True) if r and v <= 0]
            raise InvalidSignal(f"the level features {bad} must be > 0 for a log-ratio to the baseline")
        with np.errstate(divide="ignore"):
            out = np.where(self._ratio, np.log(np.where(self._ratio, x / ref, 1.0)), x - ref)
        return {f: float(v) for f, v in zip(self.features_, out, strict=True)}

    def to_dict(self) -> dict[str, Any]:
        """JSON types: the rows, their operating points and ``k_nearest``."""
        self._check_fitted()
        return {
            "kind": "HealthyBaseline",
            "version": _VERSION,
            "k_nearest": int(self.k_nearest),
            "features": list(self.features_),
            "speed_rpm": self.speed_rpm_.tolist(),
            "torque_nm": self.torque_nm_.tolist(),
            "rows": self.rows_.tolist(),
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> HealthyBaseline:
        """Read :meth:`to_dict` back; ModelError naming the field if anything is missing or inconsistent."""
        kind = "HealthyBaseline"
        _check_header(data, kind)
        names = _names(data, "features", kind)
        speed = np.asarray(_field(data, "speed_rpm", kind), dtype=object)
        n = int(speed.shape[0]) if speed.ndim == 1 else -1
        if n < 1:
            raise ModelError(f"{kind}.from_dict: speed_rpm must be a non-empty list")
        k = _field(data, "k_nearest", kind)
        if isinstance(k, bool) or not isinstance(k, int) or k < 1:
            raise ModelError(f"{kind}.from_dict: k_nearest must be an integer >= 1, got {k!r}")
        out = cls(k_nearest=k)
        out._set(
            names,
            _array(data, "rows", kind, (n, len(names))),
            _array(data, "speed_rpm", kind, (n,)),
            _array(data, "torque_nm", kind, (n,)),
        )
        return out


# ---------------------------------------------------------------------------------------------- NoveltyDetector
@dataclass(frozen=True)
class Novelty:
    """How far one record is from the healthy baseline (:meth:`NoveltyDetector.score`).

    Attributes
    ----------
    score : float
        Mahalanobis distance from the healthy rows (Ledoit-Wolf covariance), in the detector's feature space.
    threshold : float
        Distance above which the record counts as changed.
    changed : bool
        ``score > threshold``.
    contributions : dict of str to float
        Feature -> signed z-score of the (transformed) feature against the healthy rows: (value − healthy
        mean) / healthy standard deviation. Positive: above the baseline. Says which feature moved and how.
    """

    score: float
    threshold: float
    changed: bool
    contributions: dict[str, float]

    def to_dict(self) -> dict[str, Any]:
        return {
            "score": self.score,
            "threshold": self.threshold,
            "changed": self.changed,
            "contributions": dict(self.contributions),
        }


class NoveltyDetector:
    """Mahalanobis distance of a record from the healthy rows of one machine, with a threshold.

    The features are transformed first: the natural logarithm for the level features in signal units (so that
    a load that scales the vibration moves them by the same amount at any level, and the unit does not
    matter), unchanged otherwise. The location is the mean of the healthy rows and the covariance the
    Ledoit-Wolf estimate, shrunk towards a multiple of the identity in these units; with the default features
    all of them are dimensionless (log-levels, kurtosis, crest factor) and changes of order 1 matter in each,
    so a baseline of a few dozen rows does not take a small spread of one feature as a precise one.

    Parameters
    ----------
    features : sequence of str
        Features of the distance; default :data:`NOVELTY_FEATURES`.
    log_features : sequence of str, optional
        Which of them to log-transform (each must be > 0); default those in signal units (``rms``,
        ``peak_to_peak``, ``sideband_rms``, also with a channel prefix).
    threshold : {"chi2", "quantile"}
        ``"chi2"`` (default): sqrt of the ``p`` quantile of the chi-square distribution with one degree of
        freedom per feature, the distance's distribution for Gaussian healthy rows; stable with few rows.
        ``"quantile"``: the ``p`` quantile of the training rows' own distances (needs many rows: with 40, the
        0.99 quantile is about their maximum).
    p : float
        Probability of the threshold, in (0, 1). 0.999: one false alarm in a thousand healthy records if the
        healthy rows are Gaussian.

    Attributes
    ----------
    features_, log_features_ : tuple of str
    location_ : ndarray, shape (n_features,)
        Mean of the transformed healthy rows.
    precision_ : ndarray, shape (n_features, n_features)
        Inverse of the Ledoit-Wolf covariance.
    scale_ : ndarray, shape (n_features,)
        Standard deviation (ddof=1) of each transformed feature over the healthy rows (the z-score unit).
    shrinkage_ : float
        Ledoit-Wolf shrinkage coefficient.
    threshold_ : float
    n_rows_ : int
    """

    def __init__(
        self,
        features: Sequence[str] = NOVELTY_FEATURES,
        *,
        log_features: Sequence[str] | None = None,
        threshold: str = "chi2",
        p: float = 0.999,
    ) -> None:
        self.features = features
        self.log_features = log_features
        self.threshold = threshold
        self.p = p

    def _check_params(self) -> tuple[tuple[str, ...], tuple[str, ...]]:
        names = tuple(str(f) for f in self.features)
        if not names or len(set(names)) != len(names):
            raise ModelError(f"features must be distinct names, got {list(names)}")
        if self.log_features is None:
            logs = tuple(f for f in names if _base(f) in _LOG_FEATURES)
        else:
            logs = tuple(str(f) for f in self.log_features)
            unknown = [f for f in logs if f not in names]
            if unknown:
                raise ModelError(f"log_features {unknown} are not among the features {list(names)}")
        if self.threshold not in ("chi2", "quantile"):
            raise ModelError(f"threshold must be 'chi2' or 'quantile', got {self.threshold!r}")
        if not (isinstance(self.p, (int, float)) and 0.0 < self.p < 1.0):
            raise ModelError(f"p must be in (0, 1), got {self.p!r}")
        return names, logs

    def _transform(self, X: np.ndarray, error=InvalidSignal) -> np.ndarray:
        logs = self._log_mask
        if np.any(X[:, logs] <= 0):
            bad = [f for j, f in enumerate(self.features_) if logs[j] and np.any(X[:, j] <= 0)]
            raise error(f"the log-transformed features {bad} must be > 0")
        out = X.copy()
        out[:, logs] = np.log(X[:, logs])
        return out

    def fit(self, rows, *, feature_names: Sequence[str] | None = None) -> NoveltyDetector:
        """Fit the location, covariance and threshold on healthy rows.

        Parameters
        ----------
        rows : sequence of mappings, or array_like of shape (n_rows, n_columns)
            Healthy feature rows; an array needs ``feature_names`` (its column names) unless its columns are
            exactly ``features``.
        feature_names : sequence of str, optional

        Returns
        -------
        self

        Raises
        ------
        ModelError
            Fewer than 2 rows, a missing or non-finite feature, a log feature <= 0, or a feature that is
            constant over the rows (its z-score would be undefined).
        """
        names, logs = self._check_params()
        self.features_ = names
        self.log_features_ = logs
        self._log_mask = np.array([f in logs for f in names])
        X = _table(rows, feature_names, names, "NoveltyDetector.fit")
        if X.shape[0] < 2:
            raise ModelError(f"NoveltyDetector.fit: needs at least 2 healthy rows, got {X.shape[0]}")
        Z = self._transform(X, ModelError)
        scale = Z.std(axis=0, ddof=1)
        if np.any(scale <= 0):
            flat = [f for f, s in zip(names, scale, strict=True) if s <= 0]
            raise ModelError(f"NoveltyDetector.fit: the features {flat} are constant over the healthy rows")
        lw = LedoitWolf().fit(Z)
        self.location_ = Z.mean(axis=0)
        self.precision_ = lw.precision_
        self.scale_ = scale
        self.shrinkage_ = float(lw.shrinkage_)
        self.n_rows_ = int(X.shape[0])
        if self.threshold == "chi2":
            self.threshold_ = float(math.sqrt(chi2.ppf(self.p, len(names))))
        else:
            self.threshold_ = float(np.quantile(self._distances(Z), self.p))
        return self

    def _check_fitted(self) -> None:
        if not hasattr(self, "precision_"):
            raise ModelError("the NoveltyDetector is not fitted (call fit or from_dict first)")

    def _distances(self, Z: np.ndarray) -> np.ndarray:
        D = Z - self.location_
        return np.sqrt(np.maximum(np.einsum("ni,ij,nj->n", D, self.precision_, D), 0.0))

    def distances(self, rows, *, feature_names: Sequence[str] | None = None) -> np.ndarray:
        """Distances of many rows, shape (n_rows,) (same input forms as :meth:`fit`)."""
        self._check_fitted()
        X = _table(rows, feature_names, self.features_, "NoveltyDetector.distances")
        return self._distances(self._transform(X))

    def z_scores(self, rows, *, feature_names: Sequence[str] | None = None) -> np.ndarray:
        """Signed z-scores of many rows, shape (n_rows, n_features), columns in ``features_`` order."""
        self._check_fitted()
        X = _table(rows, feature_names, self.features_, "NoveltyDetector.z_scores")
        return (self._transform(X) - self.location_) / self.scale_

    def score(self, features: Mapping[str, float]) -> Novelty:
        """Novelty of one record.

        Parameters
        ----------
        features : mapping of str to float
            Must hold every name in ``features_`` (other keys are ignored).

        Returns
        -------
        Novelty

        Raises
        ------
        InvalidSignal
            A feature is missing, not finite, or a log feature is <= 0.
        """
        self._check_fitted()
        z = self._transform(_row(features, self.features_)[None, :])
        score = float(self._distances(z)[0])
        contrib = (z[0] - self.location_) / self.scale_
        return Novelty(
            score=score,
            threshold=self.threshold_,
            changed=bool(score > self.threshold_),
            contributions={f: float(v) for f, v in zip(self.features_, contrib, strict=True)},
        )

    def to_dict(self) -> dict[str, Any]:
        """JSON types: the parameters and the fitted location, precision, scale and threshold."""
        self._check_fitted()
        return {
            "kind": "NoveltyDetector",
            "version": _VERSION,
            "features": list(self.features_),
            "log_features": list(self.log_features_),
            "threshold_method": self.threshold,
            "p": float(self.p),
            "location": self.location_.tolist(),
            "precision": self.precision_.tolist(),
            "scale": self.scale_.tolist(),
            "shrinkage": self.shrinkage_,
            "threshold": self.threshold_,
            "n_rows": self.n_rows_,
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> NoveltyDetector:
        """Read :meth:`to_dict` back; ModelError naming the field if anything is missing or inconsistent."""
        kind = "NoveltyDetector"
        _check_header(data, kind)
        names = _names(data, "features", kind)
        out = cls(
            names,
            log_features=_names(data, "log_features", kind),
            threshold=_field(data, "threshold_method", kind),
            p=_field(data, "p", kind),
        )
        names, logs = out._check_params()
        m = len(names)
        out.features_, out.log_features_ = names, logs
        out._log_mask = np.array([f in logs for f in names])
        out.location_ = _array(data, "location", kind, (m,))
        out.precision_ = _array(data, "precision", kind, (m, m))
        out.scale_ = _array(data, "scale", kind, (m,))
        if np.any(out.scale_ <= 0):
            raise ModelError(f"{kind}.from_dict: scale must be > 0")
        out.shrinkage_ = float(_array(data, "shrinkage", kind, ()))
        out.threshold_ = float(_array(data, "threshold", kind, ()))
        n_rows = _field(data, "n_rows", kind)
        if isinstance(n_rows, bool) or not isinstance(n_rows, int) or n_rows < 2:
            raise ModelError(f"{kind}.from_dict: n_rows must be an integer >= 2, got {n_rows!r}")
        out.n_rows_ = n_rows
        return out
