"""Diagnosis of one signal with the active model: checks, SI units, features, the model's answer."""

from __future__ import annotations

import dataclasses
import logging
import math
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from classifier import (
    STATES,
    TIME_FEATURES,
    TSA,
    Diagnosis,
    QuantityMismatch,
    Severity,
    extract_features,
    feature_units,
)
from service.exceptions import InvalidInput, ModelUnavailable
from service.models.registry import LoadedModel, ModelRegistry

from .signal import check_amplitude, check_signal, to_si

__all__ = ["DiagnosisReport", "Diagnoser", "checked_features"]

log = logging.getLogger("gearcm.diagnosis")

#: The state answered for a record the model cannot judge (classifier's ``unknown``).
UNKNOWN = "unknown"


def checked_features(x: np.ndarray, fs: float, *, return_tsa: bool = False, **options):
    """``classifier.extract_features(x, fs, **options)`` with float values, or InvalidInput when the signal is
    numerically degenerate (a floating-point error, or a feature that is not finite: e.g. an exactly periodic
    signal, or one far below any sensor's resolution). With ``return_tsa``: ``(features, tsa)``."""
    try:
        with np.errstate(over="ignore", under="ignore", divide="ignore", invalid="ignore"):
            feats, tsa = extract_features(x, fs, return_tsa=True, **options)
    except (ZeroDivisionError, OverflowError, FloatingPointError) as e:
        raise InvalidInput(
            f"the features of this signal cannot be computed ({type(e).__name__}: {e}): it is "
            "numerically degenerate (e.g. exactly periodic, or far below any sensor's resolution)"
        ) from None
    feats = {k: float(v) for k, v in feats.items()}
    bad = sorted(k for k, v in feats.items() if not math.isfinite(v))
    if bad:
        raise InvalidInput(
            f"the features {', '.join(bad)} of this signal are not finite: it is numerically degenerate "
            "(e.g. exactly periodic, or far below any sensor's resolution)"
        )
    return (feats, tsa) if return_tsa else feats


@dataclass(frozen=True)
class DiagnosisReport:
    """The answer for one signal: the model's diagnosis and what it was computed from.

    Attributes
    ----------
    diagnosis : classifier.Diagnosis
        The model's answer, with probabilities over all four states.
    model_version : str
        Id of the model that made it.
    features, units : dict
        Feature values (in the model's SI unit) and their units.
    n_samples : int
    duration_s : float
    revolutions : float
        Pinion revolutions in the signal.
    quantity, unit : str
        Quantity and SI unit the features were computed in.
    tsa : classifier.TSA or None
        The signal's time-synchronous average the features were computed from, when asked for
        (``Diagnoser.diagnose(..., keep_tsa=True)``) and the feature set has one; not in :meth:`to_dict`.
    """

    diagnosis: Diagnosis
    model_version: str
    features: dict
    units: dict
    n_samples: int
    duration_s: float
    revolutions: float
    quantity: str
    unit: str
    tsa: TSA | None = field(default=None, repr=False, compare=False)

    def to_dict(self) -> dict[str, Any]:
        """The answer of ``POST /v1/diagnose`` (without the recording id)."""
        return {
            **self.diagnosis.to_dict(),
            "model_version": self.model_version,
            "features": {k: {"value": v, "unit": self.units.get(k, "1")} for k, v in self.features.items()},
            "signal": {
                "n_samples": self.n_samples,
                "duration_s": self.duration_s,
                "revolutions": self.revolutions,
                "quantity": self.quantity,
                "unit": self.unit,
            },
        }

    def log_diagnosis(self) -> dict:
        """The diagnosis as the ``gearcm.Diagnosis.v1`` message takes it: ``state`` is the most probable state,
        ``reported_state`` what the service answered (``unknown`` when out of distribution)."""
        d = self.diagnosis
        return {
            "state": d.predicted_state,
            "reported_state": d.state,
            "probabilities": dict(d.probabilities),
            "ood": d.ood,
            "severity": d.severity.to_dict(),
            "model_version": self.model_version,
        }


class Diagnoser:
    """Diagnoses signals with the active model of a :class:`ModelRegistry`.

    Parameters
    ----------
    registry : ModelRegistry
    max_signal_samples : int
        Longest signal accepted (LimitExceeded above).
    poll_s : float
        How often (at most) to look whether the active model changed.
    """

    def __init__(self, registry: ModelRegistry, max_signal_samples: int, *, poll_s: float = 1.0):
        self.registry = registry
        self.max_signal_samples = int(max_signal_samples)
        self.poll_s = float(poll_s)
        self._loaded: LoadedModel | None = None
        self._checked = 0.0
        self._lock = threading.Lock()
        self._pinned = False
        self.status = "no model yet"

    def pin(self, model: LoadedModel) -> Diagnoser:
        """Diagnose with this model from now on, whatever the registry says (the CLI's ``--model``)."""
        with self._lock:
            self._loaded, self._pinned, self.status = model, True, "ready"
        return self

    def refresh(self, force: bool = False) -> LoadedModel | None:
        """Load the active model if it changed; returns the model in use (None if there is none)."""
        now = time.monotonic()
        if self._pinned or (not force and now - self._checked < self.poll_s):
            return self._loaded
        with self._lock:
            self._checked = now
            active = self.registry.active_id()
            if active is None:
                ids = self.registry.ids()
                if ids and self._loaded is None:
                    active = ids[-1]
            if active is not None and (self._loaded is None or self._loaded.id != active):
                try:
                    self._loaded = self.registry.load(active)
                    self.status = "ready"
                    log.info("diagnosing with model %s", active)
                except Exception as exc:  # keep the model in use, if any
                    self.status = f"cannot load model {active}: {exc}"
                    log.error("cannot load model %s: %s", active, exc)
            return self._loaded

    def current(self) -> LoadedModel:
        m = self.refresh()
        if m is None:
            raise ModelUnavailable(
                f"no diagnosis model is available yet ({self.status}); "
                "the default model is trained on the first "
                "start, which takes about a minute; or train one with POST /v1/models"
            )
        return m

    @staticmethod
    def _ood_reason(m: LoadedModel, d: Diagnosis, fs: float, rpm: float, torque_nm: float | None) -> str | None:
        """Why the record is out of distribution: outside the envelope, else too far in feature space."""
        outside = m.envelope.reason(speed_rpm=rpm, torque_nm=torque_nm, sample_rate_hz=fs)
        if outside is not None:
            return outside
        if d.ood:
            return (
                f"features unlike the training data: distance {d.ood_score:.3g} above the threshold "
                f"{d.ood_threshold:.3g} (inside the trained envelope)"
            )
        return None

    def diagnose(
        self,
        samples: np.ndarray,
        sample_rate_hz: float,
        speed_rpm: float,
        quantity: str,
        unit: str,
        *,
        model: LoadedModel | None = None,
        torque_nm: float | None = None,
        feature_set: str | None = None,
        transform: Callable[[dict[str, float]], dict[str, float]] | None = None,
        keep_tsa: bool = False,
    ) -> DiagnosisReport:
        """Check the signal, compute its features and diagnose it.

        A signal outside the model's operating envelope (speed, torque when given, sample rate; see
        :class:`~service.models.envelope.Envelope`) is answered ``unknown`` with ``ood_reason`` naming the
        input, its value and the trained range. Inside it, the model's feature-space distance may still flag it
        (``ood_reason`` then gives the distance and the threshold).

        Parameters
        ----------
        samples : ndarray, shape (n_samples,)
            float32 or float64 samples in ``unit``.
        sample_rate_hz : float
        speed_rpm : float
            Pinion speed (r/min), constant over the signal.
        quantity, unit : str
            What was measured and in which unit (see :data:`service.diagnosis.signal.UNITS`).
        model : LoadedModel, optional
            Default: the active model.
        torque_nm : float, optional
            Pinion torque (N·m), if known; checked against the envelope.
        feature_set : {"all", "time"}, optional
            Features to compute (``classifier.extract_features``); "time" needs no tooth count and works at any
            sample rate. Default: "time" for a model that uses only ``classifier.TIME_FEATURES``, else "all".
        transform : callable, optional
            Applied to the features before the model sees them (an asset's baseline-relative features); the
            report keeps the features as measured.
        keep_tsa : bool
            Keep the signal's TSA in the report (:attr:`DiagnosisReport.tsa`), for a caller that needs it too (an
            asset's angle average, ``classifier.AngleAverage.add(..., tsa=)``), so that it is computed once.
        """
        m = model or self.current()
        fs, rpm = check_signal(samples, sample_rate_hz, speed_rpm, self.max_signal_samples)
        x, q, si = to_si(samples, quantity, unit)
        if q != m.quantity:
            raise QuantityMismatch("quantity", m.quantity, q)
        check_amplitude(x, q, si)
        if feature_set is None:
            feature_set = "time" if set(m.model.features_) <= set(TIME_FEATURES) else "all"
        feats, tsa = checked_features(
            x, fs, shaft_hz=rpm / 60.0, teeth=m.teeth, feature_set=feature_set, return_tsa=True
        )
        d = m.model.diagnose(feats if transform is None else transform(feats), q, unit=si if si == m.unit else None)
        probs = dict.fromkeys(STATES, 0.0)
        probs.update(d.probabilities)
        d = dataclasses.replace(d, probabilities=probs, ood_reason=self._ood_reason(m, d, fs, rpm, torque_nm))
        if d.ood_reason is not None:
            d = dataclasses.replace(d, state=UNKNOWN, ood=True, severity=Severity())
        n = int(samples.shape[0])
        return DiagnosisReport(
            d, m.id, feats, feature_units(si), n, n / fs, n / fs * rpm / 60.0, q, si, tsa if keep_tsa else None
        )
