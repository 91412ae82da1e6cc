"""Condition features of one vibration record, and a scikit-learn transformer that computes them.

Definitions, with the preprocessing (regular / residual / difference signal) of every TSA indicator and the
sources, are in ``docs/features.md``. In short, on a signal ``x`` (displacement in m or acceleration in m/s^2):

- ``rms``: sqrt(mean(x²)) over the raw signal, mean included (as the source paper, Table 2)
- ``kurtosis``: Pearson kurtosis m4/m2² of the mean-removed signal (3 for Gaussian noise)
- ``peak_to_peak``: max(x) − min(x)
- ``crest_factor``: max|x − x̄| / RMS(x − x̄), i.e. of the mean-removed signal

and on the time-synchronous average (TSA) over the pinion revolution, Z = ``teeth``, H = ``mesh_harmonics``:

- ``tsa_crest_factor``: crest factor of the regular signal (TSA minus its mean)
- ``fm0``: peak-to-peak(TSA) / sum of the amplitudes at orders h·Z, h = 1..H (Stewart 1977)
- ``fm4``: normalised kurtosis of the difference signal (Stewart 1977)
- ``na4``: normalised kurtosis of the residual signal, single-record form (Zakrajsek et al. 1993)
- ``m6a``, ``m8a``: 6th and 8th normalised moments of the difference signal (Martin 1989)
- ``energy_ratio``: RMS(difference) / RMS(mesh harmonics h·Z, h = 1..H) (Swansson 1980)
- ``sideband_level_db``: 20·log10 of the summed amplitudes at h·Z ± k, k = 1..n_sideband, h = 1..H, over the
  summed mesh-harmonic amplitudes (dB re the mesh harmonics)
- ``sideband_rms``: RMS of those sideband components (signal unit): the square root of the sideband energy
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from sklearn.base import BaseEstimator, TransformerMixin
from sklearn.utils.validation import check_is_fitted, validate_data

from .exceptions import InvalidSignal
from .tsa import TSA, time_synchronous_average

__all__ = [
    "FEATURE_NAMES",
    "CLASSIC_FEATURES",
    "PAPER_FEATURES",
    "TIME_FEATURES",
    "FEATURE_SETS",
    "SHAFT_ORDERS_REMOVED",
    "extract_features",
    "feature_units",
    "tsa_features",
    "GearFeatures",
]

#: Every feature :func:`extract_features` returns, in this order.
FEATURE_NAMES: tuple[str, ...] = (
    "rms",
    "kurtosis",
    "peak_to_peak",
    "crest_factor",
    "tsa_crest_factor",
    "fm0",
    "fm4",
    "na4",
    "m6a",
    "m8a",
    "energy_ratio",
    "sideband_level_db",
    "sideband_rms",
    "sideband_level_all_db",
    "residual_level_db",
    "residual_snr_db",
    "sync_share",
    "tooth_energy_ratio",
    "mesh_share_1",
    "mesh_share_2",
    "mesh_share_3",
    "mesh_share_4",
    "mesh_share_5",
    "mesh_share_6",
    "shaft_speed_hz",
)

#: The 13 features of the first model version (the paper's three, the raw-signal crest factor and the classical
#: TSA indicators), in their original order at the start of :data:`FEATURE_NAMES`.
CLASSIC_FEATURES: tuple[str, ...] = FEATURE_NAMES[:13]

#: Mesh harmonics whose share of the mesh energy is a feature (``mesh_share_1..MESH_SHARES``).
MESH_SHARES = 6

#: The three features of the source paper (Table 2).
PAPER_FEATURES: tuple[str, ...] = ("rms", "kurtosis", "peak_to_peak")

#: The features of the raw record alone (no TSA): they need neither the shaft speed nor the teeth, and work at any
#: sample rate. ``extract_features(..., feature_set="time")`` returns these, in this order.
TIME_FEATURES: tuple[str, ...] = FEATURE_NAMES[:4]

#: The values of ``extract_features(..., feature_set=...)``: every feature, or the raw-record features only.
FEATURE_SETS: tuple[str, ...] = ("all", "time")

#: Shaft orders 1..SHAFT_ORDERS_REMOVED are removed from the residual and difference signals.
SHAFT_ORDERS_REMOVED = 2

_SIGNAL_UNIT_FEATURES = frozenset({"rms", "peak_to_peak", "sideband_rms"})
#: Floor of ``sideband_level_db`` (a ratio of 1e-12), so that a sideband-free record stays finite.
_DB_FLOOR = -240.0


def feature_units(quantity_unit: str) -> dict[str, str]:
    """Unit of every feature, given the unit of the signal.

    Parameters
    ----------
    quantity_unit : str
        Unit of the signal samples, e.g. ``"m"`` or ``"m/s^2"``.

    Returns
    -------
    dict[str, str]
        Feature name -> unit: ``quantity_unit`` for ``rms``, ``peak_to_peak`` and ``sideband_rms``, ``"dB"`` for
        the ``*_db`` features, ``"Hz"`` for ``shaft_speed_hz``, ``"1"`` (dimensionless) for the others. In
        :data:`FEATURE_NAMES` order.
    """
    units = {}
    for name in FEATURE_NAMES:
        if name in _SIGNAL_UNIT_FEATURES:
            units[name] = quantity_unit
        elif name.endswith("_db"):
            units[name] = "dB"
        elif name.endswith("_hz"):
            units[name] = "Hz"
        else:
            units[name] = "1"
    return units


def _check_signal(x: np.ndarray, sample_rate_hz: float) -> tuple[np.ndarray, float]:
    x = np.asarray(x)
    if x.ndim != 1:
        raise InvalidSignal(f"signal must be 1-D, got shape {x.shape}")
    if not np.issubdtype(x.dtype, np.number) or np.issubdtype(x.dtype, np.complexfloating):
        raise InvalidSignal(f"signal must be real numbers, got dtype {x.dtype}")
    x = x.astype(np.float64, copy=False)
    try:
        fs = float(sample_rate_hz)
    except (TypeError, ValueError):
        raise InvalidSignal(f"sample_rate_hz must be a number, got {sample_rate_hz!r}") from None
    if not (np.isfinite(fs) and fs > 0):
        raise InvalidSignal(f"sample_rate_hz must be a finite number > 0, got {sample_rate_hz!r}")
    if x.shape[0] < 2:
        raise InvalidSignal(f"signal has {x.shape[0]} samples; at least one pinion revolution is needed")
    bad = ~np.isfinite(x)
    if bad.any():
        n_nan = int(np.isnan(x).sum())
        first = int(np.flatnonzero(bad)[0])
        raise InvalidSignal(
            f"signal contains {n_nan} NaN and {int(bad.sum()) - n_nan} Inf samples (first at index {first})"
        )
    return x, fs


def _check_gear(teeth: int, n_sideband: int, mesh_harmonics: int) -> None:
    if int(mesh_harmonics) != mesh_harmonics or mesh_harmonics < 1:
        raise InvalidSignal(f"mesh_harmonics must be an integer >= 1, got {mesh_harmonics!r}")
    if int(n_sideband) != n_sideband or n_sideband < 1:
        raise InvalidSignal(f"n_sideband must be an integer >= 1, got {n_sideband!r}")
    if int(teeth) != teeth or teeth < 2 * n_sideband + SHAFT_ORDERS_REMOVED + 2:
        raise InvalidSignal(
            f"teeth={teeth!r}: need an integer > 2·n_sideband + {SHAFT_ORDERS_REMOVED + 1} = "
            f"{2 * n_sideband + SHAFT_ORDERS_REMOVED + 1} so that the sidebands of neighbouring mesh harmonics "
            "and the removed shaft orders do not overlap"
        )


def _moments(v: np.ndarray) -> tuple[float, float, float, float]:
    """Central moments m2, m4, m6, m8 of ``v``."""
    d = v - v.mean()
    d2 = d * d
    d4 = d2 * d2
    return float(d2.mean()), float(d4.mean()), float((d4 * d2).mean()), float((d4 * d4).mean())


def _time_features(x: np.ndarray) -> tuple[dict[str, float], float]:
    """The raw-signal features and the variance of ``x``."""
    mean = float(x.mean())
    hi = float(x.max())
    lo = float(x.min())
    d = x - mean
    d2 = d * d
    m2 = float(d2.mean())
    if not m2 > 0:
        raise InvalidSignal(f"signal is constant (value {mean:.6g}, zero variance): no vibration to analyse")
    m4 = float(np.mean(d2 * d2))
    return {
        "rms": float(np.sqrt(m2 + mean * mean)),
        "kurtosis": m4 / (m2 * m2),
        "peak_to_peak": hi - lo,
        "crest_factor": max(hi - mean, mean - lo) / np.sqrt(m2),
    }, m2


def tsa_features(
    tsa: TSA,
    *,
    teeth: int = 55,
    n_sideband: int = 3,
    mesh_harmonics: int = 3,
    signal_variance: float | None = None,
) -> dict[str, float]:
    """Gear condition indicators of a time-synchronous average.

    Parameters
    ----------
    tsa : TSA
        The average over one pinion revolution (:func:`classifier.tsa.time_synchronous_average`).
    teeth : int
        Teeth on the gear the TSA is synchronous with (the pinion): the mesh frequency is shaft order ``teeth``.
    n_sideband : int
        Sidebands ``h·teeth ± k``, ``k = 1..n_sideband``, counted in the sideband features.
    mesh_harmonics : int
        Mesh harmonics ``h = 1..mesh_harmonics`` used by ``fm0``, ``energy_ratio``, ``sideband_level_db`` and
        ``sideband_rms``.
    signal_variance : float, optional
        Variance of the raw record the TSA was computed from (mean removed). When given, the indicators that
        use every mesh harmonic in band, the noise estimate and the speed are returned as well.

    Returns
    -------
    dict[str, float]
        ``tsa_crest_factor``, ``fm0``, ``fm4``, ``na4``, ``m6a``, ``m8a``, ``energy_ratio``,
        ``sideband_level_db``, ``sideband_rms``; with ``signal_variance`` also ``sideband_level_all_db``,
        ``residual_level_db``, ``residual_snr_db``, ``sync_share``, ``tooth_energy_ratio``,
        ``mesh_share_1..6`` and ``shaft_speed_hz`` (definitions in ``docs/features.md``).

    Raises
    ------
    InvalidSignal
        The highest sideband of the highest mesh harmonic is above the recording's Nyquist order.
    """
    _check_gear(teeth, n_sideband, mesh_harmonics)
    z, h_max, k_max = int(teeth), int(mesh_harmonics), int(n_sideband)
    top = h_max * z + k_max
    if top > tsa.max_order:
        raise InvalidSignal(
            f"mesh harmonic {h_max} with {k_max} sidebands reaches shaft order {top}, above the recording's "
            f"Nyquist order {tsa.nyquist_order:.1f} (shaft speed {tsa.shaft_hz:.4g} Hz); lower mesh_harmonics "
            "or record at a higher sample rate"
        )
    m = tsa.points_per_rev
    spec = tsa.spectrum
    amp = np.abs(spec) * (2.0 / m)

    mesh = z * np.arange(1, h_max + 1)
    sb = (mesh[:, None] + np.concatenate([-np.arange(1, k_max + 1), np.arange(1, k_max + 1)])[None, :]).ravel()
    mesh_sum = float(amp[mesh].sum())
    sb_amp = amp[sb]

    # Residual: TSA without DC, shaft orders 1..SHAFT_ORDERS_REMOVED and every mesh harmonic in band.
    all_mesh = z * np.arange(1, tsa.max_order // z + 1)
    res_spec = spec.copy()
    res_spec[: SHAFT_ORDERS_REMOVED + 1] = 0.0
    res_spec[all_mesh] = 0.0
    residual = np.fft.irfft(res_spec, m)
    # Difference: residual without the first-order sidebands h·Z ± 1 of every mesh harmonic in band.
    res_spec[all_mesh - 1] = 0.0
    res_spec[np.minimum(all_mesh + 1, m // 2)] = 0.0
    difference = np.fft.irfft(res_spec, m)

    regular = tsa.average - spec[0].real / m
    reg_hi, reg_lo = float(regular.max()), float(regular.min())
    reg_rms = float(np.sqrt(np.mean(regular * regular)))

    # Guards for degenerate (noise-free, synthetic) inputs: denominators never fall below 1e-12 of the TSA scale.
    scale = max(reg_rms, float(np.abs(tsa.average).max()), np.finfo(float).tiny)
    tiny = 1e-12 * scale

    d2, d4, d6, d8 = _moments(difference)
    r2, r4, _, _ = _moments(residual)
    d2g = max(d2, tiny * tiny)
    r2g = max(r2, tiny * tiny)
    mesh_rms = float(np.sqrt(0.5 * np.sum(amp[mesh] ** 2)))
    ratio = float(sb_amp.sum()) / max(mesh_sum, tiny)
    out = {
        "tsa_crest_factor": max(reg_hi, -reg_lo) / max(reg_rms, tiny),
        "fm0": (reg_hi - reg_lo) / max(mesh_sum, tiny),
        "fm4": d4 / (d2g * d2g),
        "na4": r4 / (r2g * r2g),
        "m6a": d6 / (d2g * d2g * d2g),
        "m8a": d8 / (d2g * d2g * d2g * d2g),
        "energy_ratio": float(np.sqrt(d2)) / max(mesh_rms, tiny),
        "sideband_level_db": max(20.0 * float(np.log10(max(ratio, 1e-300))), _DB_FLOOR),
        "sideband_rms": float(np.sqrt(0.5 * np.sum(sb_amp * sb_amp))),
    }
    if signal_variance is None:
        return out

    out.update(_in_band_indicators(tsa, amp, all_mesh, difference, r2, reg_rms, scale, z, k_max, signal_variance))
    return out


def _in_band_indicators(
    tsa: TSA,
    amp: np.ndarray,
    all_mesh: np.ndarray,
    difference: np.ndarray,
    r2: float,
    reg_rms: float,
    scale: float,
    z: int,
    k_max: int,
    signal_variance: float,
) -> dict[str, float]:
    """The indicators that need the raw record's variance (see :func:`tsa_features`)."""
    m = tsa.points_per_rev
    # Indicators over every mesh harmonic in band (the crack's response is largest where a mesh harmonic meets a
    # resonance, e.g. the 7th at 500 r/min for the paper's pair), and a noise estimate.
    power = amp * amp  # 2 x the mean square of each order's component
    all_power = float(power[all_mesh].sum())
    k = np.arange(1, k_max + 1)
    sb_all = (all_mesh[:, None] + np.concatenate([-k, k])[None, :]).ravel()
    sb_all = sb_all[(sb_all > SHAFT_ORDERS_REMOVED) & (sb_all <= tsa.max_order)]
    floor = 1e-24 * scale * scale
    reg_var = reg_rms * reg_rms
    n_rev = tsa.n_revolutions
    # Non-synchronous (noise) variance of the record: var(x) = var(sync) + s², var(TSA) = var(sync) + s²/N.
    noise_var = max(float(signal_variance) - reg_var, 0.0) * n_rev / max(n_rev - 1, 1)
    # The part of it left in the residual: s²/N spread over the Nyquist band, minus the removed orders.
    res_orders = max(tsa.max_order - SHAFT_ORDERS_REMOVED - all_mesh.shape[0], 1)
    res_noise = noise_var / n_rev * res_orders / max(tsa.nyquist_order, 1.0)
    # Energy of the difference signal in every window of one tooth pitch (round(m/Z) angle samples), at every
    # start angle (circular): the maximum does not depend on where the revolution starts.
    w = max(1, round(m / z))
    dd = (difference - difference.mean()) ** 2
    c = np.concatenate(([0.0], np.cumsum(np.concatenate((dd, dd[:w])))))
    tooth = c[w : w + m] - c[:m]
    shares = np.zeros(MESH_SHARES)
    n_in = min(MESH_SHARES, all_mesh.shape[0])
    shares[:n_in] = np.sqrt(power[all_mesh[:n_in]] / max(all_power, floor))
    return {
        "sideband_level_all_db": 10.0
        * float(np.log10(max(float(power[sb_all].sum()), floor) / max(all_power, floor))),
        "residual_level_db": 10.0 * float(np.log10(max(r2, floor) / max(reg_var, floor))),
        "residual_snr_db": 10.0 * float(np.log10(max(r2, floor) / max(res_noise, floor))),
        "sync_share": reg_var / max(float(signal_variance), reg_var, floor),
        "tooth_energy_ratio": float(tooth.max()) / max(float(np.median(tooth)), floor),
        **{f"mesh_share_{h + 1}": float(shares[h]) for h in range(MESH_SHARES)},
        "shaft_speed_hz": float(tsa.shaft_hz),
    }


def extract_features(
    x: np.ndarray,
    sample_rate_hz: float,
    *,
    shaft_hz: float | None = None,
    tacho: np.ndarray | None = None,
    teeth: int = 55,
    n_sideband: int = 3,
    mesh_harmonics: int = 3,
    feature_set: str = "all",
    return_tsa: bool = False,
) -> dict[str, float] | tuple[dict[str, float], TSA | None]:
    """The condition features of one record: all of them, or the raw-record ones only.

    Parameters
    ----------
    x : array_like, shape (n_samples,)
        Signal samples of one measured quantity (displacement in m or acceleration in m/s^2), finite.
    sample_rate_hz : float
        Sample rate (Hz), > 0.
    shaft_hz : float, optional
        Constant pinion shaft speed (Hz). Needed unless ``tacho`` is given.
    tacho : array_like, shape (n_samples,), optional
        Once-per-pinion-revolution tachometer channel sampled with ``x``; takes precedence over ``shaft_hz``.
    teeth : int
        Pinion teeth (the mesh frequency is shaft order ``teeth``).
    n_sideband : int
        Sidebands ``h·teeth ± k``, ``k = 1..n_sideband``, in the sideband features.
    mesh_harmonics : int
        Mesh harmonics used by ``fm0``, ``energy_ratio`` and the sideband features. The TSA is resampled to the
        smallest power of two ≥ ``8·teeth·mesh_harmonics`` and ≥ the samples per revolution.
    feature_set : {"all", "time"}
        ``"all"``: every feature of :data:`FEATURE_NAMES`. ``"time"``: only :data:`TIME_FEATURES`, from the raw
        record; ``shaft_hz``, ``tacho``, ``teeth``, ``n_sideband`` and ``mesh_harmonics`` are then not used, and
        any sample rate and record length (≥ 2 samples) works.
    return_tsa : bool
        Also return the record's time-synchronous average, so that a caller that needs it too (e.g.
        :meth:`classifier.AngleAverage.add`, ``tsa=``) does not compute it again.

    Returns
    -------
    dict[str, float]
        Feature name -> value, in :data:`FEATURE_NAMES` (or :data:`TIME_FEATURES`) order; units from
        :func:`feature_units`.
    (dict[str, float], TSA or None)
        With ``return_tsa``: the features and the TSA they were computed from
        (:func:`classifier.tsa.time_synchronous_average` with ``min_points_per_rev = 8·teeth·mesh_harmonics``);
        None for ``"time"``.

    Raises
    ------
    InvalidSignal
        An unknown ``feature_set``; NaN/Inf samples, a non-positive sample rate or a constant signal; with
        ``"all"`` also no shaft speed and no tacho, fewer samples than one pinion revolution, a tacho with fewer
        than 2 pulses, or mesh harmonics above Nyquist.
    """
    if not isinstance(feature_set, str) or feature_set not in FEATURE_SETS:
        raise InvalidSignal(f"feature_set must be one of {FEATURE_SETS}, got {feature_set!r}")
    x, fs = _check_signal(x, sample_rate_hz)
    if feature_set == "time":
        out = _time_features(x)[0]
        return (out, None) if return_tsa else out
    _check_gear(teeth, n_sideband, mesh_harmonics)
    out, variance = _time_features(x)
    tsa = time_synchronous_average(
        x, fs, shaft_hz=shaft_hz, tacho=tacho, min_points_per_rev=8 * int(teeth) * int(mesh_harmonics)
    )
    out.update(
        tsa_features(
            tsa,
            teeth=teeth,
            n_sideband=n_sideband,
            mesh_harmonics=mesh_harmonics,
            signal_variance=variance,
        )
    )
    return (out, tsa) if return_tsa else out


class GearFeatures(TransformerMixin, BaseEstimator):
    """Scikit-learn transformer: raw records in, condition features out.

    Input layout: ``X`` is a 2-D float array of shape ``(n_signals, 1 + n_samples)``. Column 0 is the pinion
    shaft speed (Hz) of each record (constant over the record); columns ``1..n_samples`` are its samples, all
    records sampled at ``sample_rate_hz``. A tachometer channel cannot be passed through this layout; use
    :func:`extract_features` for variable-speed records.

    Parameters
    ----------
    sample_rate_hz : float
        Sample rate of every record (Hz).
    teeth : int
        Pinion teeth.
    features : sequence of str, optional
        Features to output, in this order; default all of :data:`FEATURE_NAMES`.
    n_sideband : int
        See :func:`extract_features`.
    mesh_harmonics : int
        See :func:`extract_features`.

    Attributes
    ----------
    n_features_in_ : int
        ``1 + n_samples`` seen in :meth:`fit`.
    feature_names_out_ : ndarray of str, shape (n_features,)
        Names of the output columns.
    """

    def __init__(
        self,
        sample_rate_hz: float = 20000.0,
        teeth: int = 55,
        features: Sequence[str] | None = None,
        n_sideband: int = 3,
        mesh_harmonics: int = 3,
    ) -> None:
        self.sample_rate_hz = sample_rate_hz
        self.teeth = teeth
        self.features = features
        self.n_sideband = n_sideband
        self.mesh_harmonics = mesh_harmonics

    def _check_params(self) -> tuple[str, ...]:
        names = FEATURE_NAMES if self.features is None else tuple(self.features)
        unknown = [n for n in names if n not in FEATURE_NAMES]
        if unknown or not names:
            raise ValueError(f"unknown features {unknown}; choose from {FEATURE_NAMES}")
        fs = float(self.sample_rate_hz)
        if not (np.isfinite(fs) and fs > 0):
            raise ValueError(f"sample_rate_hz must be a finite number > 0, got {self.sample_rate_hz!r}")
        _check_gear(self.teeth, self.n_sideband, self.mesh_harmonics)
        return names

    def fit(self, X, y=None):
        """Validate the parameters and the input layout.

        Parameters
        ----------
        X : array_like, shape (n_signals, 1 + n_samples)
            Column 0 shaft speed (Hz), then the samples.
        y : ignored

        Returns
        -------
        self
        """
        names = self._check_params()
        validate_data(self, X, dtype=np.float64, ensure_min_features=2)
        self.feature_names_out_ = np.asarray(names, dtype=object)
        return self

    def transform(self, X):
        """Features of every record.

        Parameters
        ----------
        X : array_like, shape (n_signals, 1 + n_samples)

        Returns
        -------
        ndarray, shape (n_signals, n_features)
        """
        check_is_fitted(self)
        X = validate_data(self, X, dtype=np.float64, reset=False)
        names = tuple(self.feature_names_out_)
        out = np.empty((X.shape[0], len(names)))
        for i, row in enumerate(X):
            try:
                f = extract_features(
                    row[1:],
                    self.sample_rate_hz,
                    shaft_hz=row[0],
                    teeth=self.teeth,
                    n_sideband=self.n_sideband,
                    mesh_harmonics=self.mesh_harmonics,
                )
            except InvalidSignal as exc:
                raise InvalidSignal(f"record {i}: {exc}") from None
            out[i] = [f[n] for n in names]
        return out

    def get_feature_names_out(self, input_features=None):
        """Names of the output features, shape (n_features,)."""
        check_is_fitted(self)
        return self.feature_names_out_.copy()

    def __sklearn_tags__(self):
        tags = super().__sklearn_tags__()
        tags.input_tags.allow_nan = False
        tags.requires_fit = True
        return tags
