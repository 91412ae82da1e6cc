"""Tests of HealthyBaseline and NoveltyDetector against analytic expectations.

- The Mahalanobis distance of a point shifted by v from a Gaussian with covariance Σ is sqrt(vᵀ Σ⁻¹ v); with many
  rows the Ledoit-Wolf estimate is close to the sample covariance (shrinkage → 0), so the fitted distance is
  within a few percent of it.
- The "quantile" threshold is the quantile of the training distances by definition; the "chi2" threshold is
  sqrt(chi2.ppf(p, k)), and for Gaussian rows the distance² is chi-square with k degrees of freedom, so fresh
  Gaussian rows are flagged at a rate close to 1 − p.
- The reference of HealthyBaseline at an operating point is the median of the rows nearest to it in speed and
  torque normalised by their spans: built on a grid whose rows at each point have known values, the reference
  and the relative features are exact.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy.stats import chi2

from classifier import (
    LOG_RATIO_FEATURES,
    NOVELTY_FEATURES,
    HealthyBaseline,
    InvalidSignal,
    ModelError,
    Novelty,
    NoveltyDetector,
)

RAW = ("kurtosis", "crest_factor")  # features the detector does not log-transform by default


def gaussian_rows(n: int, cov: np.ndarray, seed: int) -> np.ndarray:
    return np.random.default_rng(seed).multivariate_normal(np.zeros(cov.shape[0]), cov, size=n)


# ---------------------------------------------------------------------------------------------- NoveltyDetector
def test_distance_of_a_shifted_gaussian_is_the_analytic_mahalanobis():
    """Σ = [[1, 0.5], [0.5, 1]], v = (1, 1): vᵀ Σ⁻¹ v = 2 / 1.5, so d = 1.1547; v = (1, −1): d² = 2 / 0.5 = 4,
    d = 2. With 20 000 rows the covariance is estimated to about 1 %; rtol 3 %."""
    cov = np.array([[1.0, 0.5], [0.5, 1.0]])
    X = gaussian_rows(20_000, cov, seed=0) + np.array([3.0, 5.0])
    det = NoveltyDetector(RAW).fit(X, feature_names=RAW)
    assert det.shrinkage_ < 0.01
    for v, expected in (((1.0, 1.0), np.sqrt(2 / 1.5)), ((1.0, -1.0), 2.0)):
        row = {"kurtosis": 3.0 + v[0], "crest_factor": 5.0 + v[1]}
        nov = det.score(row)
        assert isinstance(nov, Novelty)
        assert_allclose(nov.score, expected, rtol=0.03)
        # the contributions are the marginal z-scores: each feature moved by 1 standard deviation
        assert_allclose([nov.contributions["kurtosis"], nov.contributions["crest_factor"]], v, atol=0.05)


def test_level_features_are_compared_on_a_log_scale():
    """rms and peak-to-peak are log-normal with log-sd 0.1 here, the features independent; a record at exp(+0.5)
    times the median rms and the median everything else is 5 log-standard deviations up in rms (z +5, atol 0.2
    for the 2000-row estimate of the sd), 0 in the others (|z| < 0.15), and its distance is 5 (rtol 5 %), above
    the chi-square threshold for 4 features (4.30)."""
    rng = np.random.default_rng(1)
    n = 2000
    rows = np.column_stack(
        [
            np.exp(rng.normal(np.log(2.0), 0.1, n)),  # rms
            rng.normal(3.0, 0.1, n),  # kurtosis
            np.exp(rng.normal(np.log(9.0), 0.1, n)),  # peak_to_peak
            rng.normal(4.0, 0.1, n),  # crest_factor
        ]
    )
    det = NoveltyDetector().fit(rows, feature_names=NOVELTY_FEATURES)
    assert det.log_features_ == ("rms", "peak_to_peak")
    nov = det.score({"rms": 2.0 * np.exp(0.5), "kurtosis": 3.0, "peak_to_peak": 9.0, "crest_factor": 4.0})
    assert_allclose(nov.contributions["rms"], 5.0, atol=0.2)
    for f in ("kurtosis", "peak_to_peak", "crest_factor"):
        assert abs(nov.contributions[f]) < 0.15
    assert_allclose(nov.score, 5.0, rtol=0.05)
    assert nov.changed and nov.score > nov.threshold


def test_quantile_threshold_is_the_quantile_of_the_training_distances():
    """threshold="quantile", p=0.9: the threshold is np.quantile of the training rows' distances, so at most 10 %
    of them lie above it (exactly 20 of 200 here, up to interpolation: 19 or 20)."""
    X = gaussian_rows(200, np.eye(2), seed=2)
    det = NoveltyDetector(RAW, threshold="quantile", p=0.9).fit(X, feature_names=RAW)
    d = det.distances(X, feature_names=RAW)
    assert det.threshold_ == pytest.approx(float(np.quantile(d, 0.9)), rel=1e-12)
    assert int(np.sum(d > det.threshold_)) in (19, 20)


def test_chi2_threshold_and_its_false_alarm_rate():
    """threshold="chi2": sqrt(chi2.ppf(p, k)); sqrt(chi2.ppf(0.999, 4)) = 4.2973. For Gaussian healthy rows
    (4 features, 5000 training rows) fresh rows are flagged at rate 1 − p = 0.01 for p = 0.99: 20 000 rows give
    a standard error of 0.0007; the estimated covariance adds a little, so the tolerance is 0.004."""
    det = NoveltyDetector(("a", "b", "c", "d"), log_features=()).fit(
        gaussian_rows(5000, np.eye(4), seed=3), feature_names=("a", "b", "c", "d")
    )
    assert det.threshold_ == pytest.approx(4.2973, abs=1e-4)
    assert det.threshold_ == pytest.approx(np.sqrt(chi2.ppf(0.999, 4)), rel=1e-12)
    det99 = NoveltyDetector(("a", "b", "c", "d"), log_features=(), p=0.99).fit(
        gaussian_rows(5000, np.eye(4), seed=3), feature_names=("a", "b", "c", "d")
    )
    fresh = gaussian_rows(20_000, np.eye(4), seed=4)
    rate = float(np.mean(det99.distances(fresh, feature_names=("a", "b", "c", "d")) > det99.threshold_))
    assert abs(rate - 0.01) < 0.004


def test_detector_round_trips_through_json():
    """to_dict is plain JSON; from_dict gives the same scores bit for bit (for a record far outside the rows,
    rms 10 against 1.0-3.9, so that the answer is "changed")."""
    rows = [{"rms": 1.0 + 0.1 * k, "kurtosis": 3.0 + 0.01 * k**2, "peak_to_peak": 5.0 + np.sin(k),
             "crest_factor": 4.0 + 0.05 * np.cos(k)} for k in range(30)]  # fmt: skip
    det = NoveltyDetector().fit(rows)
    again = NoveltyDetector.from_dict(json.loads(json.dumps(det.to_dict())))
    probe = {"rms": 10.0, "kurtosis": 4.0, "peak_to_peak": 7.0, "crest_factor": 4.5, "other": 1.0}
    assert again.score(probe) == det.score(probe)
    assert json.loads(json.dumps(det.score(probe).to_dict()))["changed"] is True


def test_detector_errors_name_the_problem():
    """Bad rows and broken dicts are ModelErrors naming the feature or field; bad records InvalidSignal."""
    good = [{"rms": 1.0 + 0.1 * k, "kurtosis": 3.0 + 0.1 * k, "peak_to_peak": 4.0 + 0.2 * k,
             "crest_factor": 3.5 + 0.03 * k * k} for k in range(10)]  # fmt: skip
    with pytest.raises(ModelError, match="at least 2 healthy rows"):
        NoveltyDetector().fit(good[:1])
    with pytest.raises(ModelError, match=r"\['kurtosis'\] are constant"):
        NoveltyDetector().fit([{**r, "kurtosis": 3.0} for r in good])
    with pytest.raises(ModelError, match=r"row 2 lacks the features \['crest_factor'\]"):
        NoveltyDetector().fit([r if i != 2 else {k: v for k, v in r.items() if k != "crest_factor"}
                               for i, r in enumerate(good)])  # fmt: skip
    with pytest.raises(ModelError, match=r"\['rms'\] must be > 0"):
        NoveltyDetector().fit([{**r, "rms": -1.0} if i == 0 else r for i, r in enumerate(good)])
    with pytest.raises(ModelError, match="threshold must be"):
        NoveltyDetector(threshold="max").fit(good)
    with pytest.raises(ModelError, match="p must be in"):
        NoveltyDetector(p=1.0).fit(good)
    with pytest.raises(ModelError, match="not fitted"):
        NoveltyDetector().score(good[0])
    det = NoveltyDetector().fit(good)
    with pytest.raises(InvalidSignal, match=r"\['kurtosis'\] are missing"):
        det.score({k: v for k, v in good[0].items() if k != "kurtosis"})
    with pytest.raises(InvalidSignal, match=r"\['rms'\] are not finite"):
        det.score({**good[0], "rms": float("nan")})
    d = det.to_dict()
    with pytest.raises(ModelError, match="'precision' is missing"):
        NoveltyDetector.from_dict({k: v for k, v in d.items() if k != "precision"})
    with pytest.raises(ModelError, match=r"location has shape \(3,\), expected \(4,\)"):
        NoveltyDetector.from_dict({**d, "location": d["location"][:3]})
    with pytest.raises(ModelError, match="kind is 'HealthyBaseline'"):
        NoveltyDetector.from_dict({**d, "kind": "HealthyBaseline"})
    with pytest.raises(ModelError, match="version 2"):
        NoveltyDetector.from_dict({**d, "version": 2})


# ---------------------------------------------------------------------------------------------- HealthyBaseline
SPEEDS, TORQUES = (400.0, 500.0, 600.0), (500.0, 850.0)


def grid_baseline(k_nearest: int = 3) -> HealthyBaseline:
    """3 rows at every point of the speed x torque grid; at (s, t) the rows have rms = s·t/1e5 · (0.9, 1, 1.1)
    (median s·t/1e5), kurtosis = 3 + s/1000 + (−0.1, 0, 0.1) (median 3 + s/1000) and sideband_level_db = −t/50."""
    rows, speed, torque = [], [], []
    for s in SPEEDS:
        for t in TORQUES:
            for j, f in enumerate((0.9, 1.0, 1.1)):
                rows.append({"rms": s * t / 1e5 * f, "kurtosis": 3 + s / 1000 + 0.1 * (j - 1),
                             "sideband_level_db": -t / 50})  # fmt: skip
                speed.append(s)
                torque.append(t)
    return HealthyBaseline(k_nearest=k_nearest).fit(rows, speed, torque)


def test_nearest_operating_point_uses_the_spans():
    """Spans: speed 200 r/min, torque 350 N·m. (480, 820) is (0.1, 0.086) from (500, 850) and (0.4, 0.9) from
    (400, 500): its 3 nearest rows are those of (500, 850). (590, 520) is nearest to (600, 500)."""
    b = grid_baseline()
    assert set(zip(b.speed_rpm_[b.nearest(480, 820)], b.torque_nm_[b.nearest(480, 820)], strict=True)) == {
        (500.0, 850.0)
    }
    assert_allclose(b.distances(480, 820)[b.nearest(480, 820)[0]], np.hypot(20 / 200, 30 / 350), rtol=1e-12)
    assert set(zip(b.speed_rpm_[b.nearest(590, 520)], b.torque_nm_[b.nearest(590, 520)], strict=True)) == {
        (600.0, 500.0)
    }
    ref = b.reference(480, 820)
    assert_allclose([ref["rms"], ref["kurtosis"], ref["sideband_level_db"]], [500 * 850 / 1e5, 3.5, -17.0])


def test_relative_features_are_log_ratios_and_differences():
    """At (500, 850) the reference rms is 4.25: a record with twice that is +ln 2; kurtosis 4.0 against 3.5 is
    +0.5; a sideband level of −11 dB against −17 dB is +6 dB; the reference itself is 0 everywhere."""
    b = grid_baseline()
    rel = b.relative({"rms": 8.5, "kurtosis": 4.0, "sideband_level_db": -11.0, "fm4": 9.0}, 500, 850)
    assert set(rel) == {"rms", "kurtosis", "sideband_level_db"}
    assert_allclose([rel["rms"], rel["kurtosis"], rel["sideband_level_db"]], [np.log(2.0), 0.5, 6.0], rtol=1e-12)
    zero = b.relative(b.reference(500, 850), 500, 850)
    assert_allclose(list(zero.values()), 0.0, atol=1e-15)
    assert "rms" in LOG_RATIO_FEATURES and "sideband_level_db" not in LOG_RATIO_FEATURES


def test_a_constant_axis_does_not_count_and_k_nearest_takes_the_closest_rows():
    """All rows at torque 0 (unknown load): only speed decides. Rows at speeds 100..1000 with rms = speed/100:
    the 3 nearest to 430 r/min are 400, 500, 300 (nearest first), whose median rms is 4."""
    speeds = np.arange(100.0, 1001.0, 100.0)
    b = HealthyBaseline(k_nearest=3).fit(
        np.column_stack([speeds / 100]), speeds, np.zeros(10), feature_names=["a1.rms"]
    )
    assert_allclose(b.speed_rpm_[b.nearest(430, 123.0)], [400, 500, 300])
    assert b.reference(430, 0.0) == {"a1.rms": 4.0}
    assert_allclose(b.relative({"a1.rms": 8.0}, 430, 0.0)["a1.rms"], np.log(2.0), rtol=1e-12)  # prefixed name


def test_baseline_round_trips_through_json_and_reports_errors():
    """to_dict/from_dict keep every row; bad input is a ModelError (fit, from_dict) or InvalidSignal (record)."""
    b = grid_baseline()
    again = HealthyBaseline.from_dict(json.loads(json.dumps(b.to_dict())))
    probe = {"rms": 3.0, "kurtosis": 3.3, "sideband_level_db": -10.0}
    assert again.relative(probe, 455, 700) == b.relative(probe, 455, 700)
    with pytest.raises(ModelError, match="no healthy rows"):
        HealthyBaseline().fit([], [], [])
    with pytest.raises(ModelError, match="speed_rpm must be 2 finite values"):
        HealthyBaseline().fit([{"rms": 1.0}, {"rms": 2.0}], [1.0], [1.0, 2.0])
    with pytest.raises(ModelError, match="k_nearest must be an integer"):
        HealthyBaseline(k_nearest=0).fit([{"rms": 1.0}], [1.0], [1.0])
    with pytest.raises(ModelError, match=r"\['rms'\] must be > 0"):
        HealthyBaseline().fit([{"rms": 0.0}], [1.0], [1.0])
    with pytest.raises(InvalidSignal, match=r"\['kurtosis'\] are missing"):
        b.relative({"rms": 1.0, "sideband_level_db": 0.0}, 500, 500)
    with pytest.raises(InvalidSignal, match="must be > 0 for a log-ratio"):
        b.relative({**probe, "rms": -1.0}, 500, 500)
    with pytest.raises(InvalidSignal, match="operating point must be finite"):
        b.relative(probe, float("nan"), 500)
    d = b.to_dict()
    with pytest.raises(ModelError, match=r"rows has shape \(18, 2\), expected \(18, 3\)"):
        HealthyBaseline.from_dict({**d, "rows": [r[:2] for r in d["rows"]]})
    with pytest.raises(ModelError, match="'torque_nm' is missing"):
        HealthyBaseline.from_dict({k: v for k, v in d.items() if k != "torque_nm"})
    with pytest.raises(ModelError, match="not fitted"):
        HealthyBaseline().relative(probe, 1, 1)
