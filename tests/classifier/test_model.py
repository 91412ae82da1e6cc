"""Tests of GearStateModel, evaluate and the skops persistence, on a synthetic feature table.

The table has four overlapping Gaussian clusters (one per state) in the space of FEATURE_NAMES: the states are
separated along two directions by 3 standard deviations, so a good classifier is right about 90 % of the time
but not always, which is what makes a calibration check meaningful. The crack length (m) and log10 wear cycles
shift two further features linearly, so the severity regressors have something to learn.
"""

from __future__ import annotations

import dataclasses
import io
import json
import os

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal
from sklearn.base import clone
from threadpoolctl import threadpool_limits

from classifier import (
    FEATURE_NAMES,
    PAPER_FEATURES,
    STATES,
    Diagnosis,
    GearStateModel,
    ModelError,
    QuantityMismatch,
    Severity,
    evaluate,
    load_model,
    save_model,
    write_model_card,
)
from classifier.exceptions import InvalidSignal

D = len(FEATURE_NAMES)
CENTRES_2D = {"normal": (0.0, 0.0), "cracked": (3.0, 0.0), "worn": (0.0, 3.0), "compound": (3.0, 3.0)}


def make_table(n: int, seed: int):
    """(X, y, crack_length_m, wear_cycles_log10) with the structure described in the module docstring."""
    rng = np.random.default_rng(seed)
    y = np.array(STATES)[rng.integers(0, 4, n)]
    X = rng.standard_normal((n, D))
    X[:, :2] += np.array([CENTRES_2D[s] for s in y])
    cracked = np.isin(y, ["cracked", "compound"])
    worn = np.isin(y, ["worn", "compound"])
    crack = np.where(cracked, rng.uniform(0.5e-3, 2.0e-3, n), np.nan)
    wear = np.where(worn, rng.uniform(6.0, 8.0, n), np.nan)
    X[cracked, 2] += 4.0 * crack[cracked] / 1e-3
    X[worn, 3] += 4.0 * (wear[worn] - 6.0)
    return X, y, crack, wear


@pytest.fixture(scope="module")
def table():
    return make_table(2000, seed=0), make_table(1000, seed=1)


@pytest.fixture(scope="module")
def model(table):
    (X, y, crack, wear), _ = table
    return GearStateModel(quantity="displacement").fit(X, y, crack_length_m=crack, wear_cycles_log10=wear)


def test_fit_predict_and_class_order(model, table):
    """The classes come in STATES order; held-out accuracy is near the Bayes rate of the clusters (about 0.87
    for unit-variance clusters 3 apart along two axes: each axis is decided right with probability Φ(1.5))."""
    _, (X, y, _, _) = table
    assert tuple(model.classes_) == STATES
    pred = model.predict(X)
    assert pred.shape == (X.shape[0],) and set(pred) <= set(STATES)
    assert np.mean(pred == y) > 0.80
    assert model.fast_path_


def test_probabilities_sum_to_one_and_are_calibrated(model, table):
    """Rows sum to 1; the multi-class Brier score beats the prior's (1 − Σπ², the score of always predicting
    the class frequencies) by far; and the mean top probability is within 0.05 of the accuracy (about 3 standard
    errors of an accuracy on 1000 rows), which an over-confident model would fail."""
    _, (X, y, _, _) = table
    p = model.predict_proba(X)
    assert p.shape == (X.shape[0], 4)
    assert_allclose(p.sum(axis=1), 1.0, rtol=1e-12)
    onehot = (y[:, None] == model.classes_[None, :]).astype(float)
    brier = np.mean(np.sum((p - onehot) ** 2, axis=1))
    prior = onehot.mean(axis=0)
    brier_prior = 1.0 - np.sum(prior**2)
    assert brier < 0.5 * brier_prior
    accuracy = np.mean(model.classes_[p.argmax(axis=1)] == y)
    assert abs(p.max(axis=1).mean() - accuracy) < 0.05


def test_fast_path_matches_scikit_learn(model, table):
    """The packed-tree path gives the scikit-learn probabilities and severities to 1e-9 on new rows."""
    _, (X, _, _, _) = table
    Xf = X[:, model._cols]
    with threadpool_limits(limits=1):  # scikit-learn's OpenMP prediction is slow on a busy machine
        assert_allclose(model._proba_fast(Xf), model.classifier_.predict_proba(Xf), atol=1e-9)
        assert_allclose(model._fast_reg["crack"].raw(Xf)[:, 0], model.crack_regressor_.predict(Xf), atol=1e-12)
        assert_allclose(model._fast_reg["wear"].raw(Xf)[:, 0], model.wear_regressor_.predict(Xf), atol=1e-9)


def test_ood_flags_far_points_and_few_training_points(model, table):
    """The threshold is the 99.5 % quantile of the training scores, so 0.5 % of the training rows and about as
    many fresh in-distribution rows (≤ 3 %) are flagged; rows 20 standard deviations away are all flagged and
    diagnosed as "unknown"."""
    (X_train, _, _, _), (X_test, _, _, _) = table
    assert np.mean(model.is_ood(X_train)) <= 0.01
    assert np.mean(model.is_ood(X_test)) <= 0.03
    far = X_test[:50] + 20.0
    assert np.all(model.is_ood(far))
    d = model.diagnose(dict(zip(FEATURE_NAMES, far[0], strict=True)), "displacement")
    assert isinstance(d, Diagnosis)
    assert d.state == "unknown" and d.ood and d.ood_score > d.ood_threshold
    assert d.predicted_state in STATES
    assert d.severity == Severity(crack_length_m=None, wear_cycles_log10=None)


def test_diagnose_one_record(model, table):
    """diagnose gives the state, probabilities per state, and only the severities of the faults of that state."""
    _, (X, y, crack, _) = table
    row = int(np.flatnonzero((y == "cracked") & (model.predict(X) == "cracked") & ~model.is_ood(X))[0])
    d = model.diagnose(dict(zip(FEATURE_NAMES, X[row], strict=True)), "displacement", unit="m")
    assert d.state == "cracked" and not d.ood
    assert list(d.probabilities) == list(STATES)
    assert_allclose(sum(d.probabilities.values()), 1.0, rtol=1e-12)
    assert d.severity.wear_cycles_log10 is None
    assert 0.0 <= d.severity.crack_length_m < 5e-3
    json.dumps(d.to_dict())  # JSON-serialisable in its dict form
    with pytest.raises(dataclasses.FrozenInstanceError):
        d.state = "normal"  # a result is immutable


def test_quantity_and_unit_mismatch(model, table):
    """Features of another quantity (or unit) are refused with QuantityMismatch, a ValueError."""
    _, (X, _, _, _) = table
    features = dict(zip(FEATURE_NAMES, X[0], strict=True))
    with pytest.raises(QuantityMismatch, match="trained on quantity 'displacement', got 'acceleration'"):
        model.diagnose(features, "acceleration")
    with pytest.raises(QuantityMismatch, match="unit 'm', got 'mm'"):
        model.diagnose(features, "displacement", unit="mm")
    assert issubclass(QuantityMismatch, ValueError)


def test_diagnose_refuses_missing_or_non_finite_features(model, table):
    """A missing or NaN feature is an InvalidSignal naming the feature."""
    _, (X, _, _, _) = table
    features = dict(zip(FEATURE_NAMES, X[0], strict=True))
    with pytest.raises(InvalidSignal, match=r"\['fm4'\] are missing"):
        model.diagnose({k: v for k, v in features.items() if k != "fm4"}, "displacement")
    with pytest.raises(InvalidSignal, match=r"\['rms'\] are not finite"):
        model.diagnose({**features, "rms": float("nan")}, "displacement")


def test_severity_regressors_learn_the_targets(model, table):
    """The crack length moves one feature by 4 standard deviations per mm, the wear by 4 per decade, so the MAE
    should be far below the spread of the targets (uniform over 1.5 mm and 2 decades: MAE of a constant guess
    0.375 mm and 0.5)."""
    _, (X, y, crack, wear) = table
    m = evaluate(model, X, y, crack_length_m=crack, wear_cycles_log10=wear)
    assert m["crack_length_mae_m"] < 0.5 * 0.375e-3
    assert m["wear_cycles_log10_mae"] < 0.5 * 0.5


def test_evaluate_metrics_and_confusion_matrix(model, table):
    """evaluate returns a JSON-serialisable dict whose 4x4 confusion matrix is in STATES order, rows the true
    states, and sums to the number of rows."""
    _, (X, y, crack, wear) = table
    m = evaluate(model, X, y, crack_length_m=crack, wear_cycles_log10=wear)
    json.dumps(m)
    assert m["labels"] == list(STATES)
    cm = np.array(m["confusion_matrix"])
    assert cm.shape == (4, 4) and cm.sum() == X.shape[0]
    assert_array_equal(cm.sum(axis=1), [np.sum(y == s) for s in STATES])
    assert set(m["f1_per_class"]) == set(STATES)
    assert 0.8 < m["macro_f1"] <= 1.0 and 0.8 < m["accuracy"] <= 1.0
    assert_allclose(m["accuracy"], np.trace(cm) / cm.sum())


def test_paper_features_only(table):
    """A model restricted to PAPER_FEATURES uses only those columns, whatever else the table holds."""
    (X, y, _, _), _ = table
    m = GearStateModel(features=PAPER_FEATURES, max_iter=20).fit(X, y)
    assert m.features_ == PAPER_FEATURES
    assert_array_equal(m._cols, [FEATURE_NAMES.index(f) for f in PAPER_FEATURES])
    X2 = X.copy()
    X2[:, 3:] = 0.0  # columns the model does not use
    assert_array_equal(m.predict(X2), m.predict(X))
    assert m.crack_regressor_ is None and m.wear_regressor_ is None


def test_fit_refuses_bad_tables(table):
    """Unknown labels, a single state, a column-count mismatch and an unknown quantity are ModelErrors."""
    (X, y, _, _), _ = table
    with pytest.raises(ModelError, match=r"unknown states \['broken'\]"):
        GearStateModel().fit(X, np.where(y == "worn", "broken", y))
    with pytest.raises(ModelError, match="at least 2 states"):
        GearStateModel().fit(X, np.full(X.shape[0], "normal"))
    with pytest.raises(ModelError, match=f"{D} columns but 2 feature names"):
        GearStateModel().fit(X, y, feature_names=["a", "b"])
    with pytest.raises(ModelError, match="quantity must be one of"):
        GearStateModel(quantity="velocity").fit(X, y)


def test_small_datasets_calibrate_or_raise_model_error():
    """Fewer than 5 calibration rows per state used to let scikit-learn's ValueError of its 5-fold split escape.

    With 10 rows per state the calibration split holds 2-3 per state: the model fits (fewer folds, same
    calibrator, since the calibrated pipeline is frozen). With 5 per state some state gets a single calibration
    row, and too few rows for the split itself: both are ModelErrors that say what is missing.
    """
    rng = np.random.default_rng(3)
    for per_state, ok in ((10, True), (5, False), (3, False)):
        y = np.repeat(np.array(STATES), per_state)
        X = rng.standard_normal((y.shape[0], D))
        X[:, :2] += np.array([CENTRES_2D[s] for s in y])
        if ok:
            m = GearStateModel().fit(X, y)
            assert m.training_summary_["n_calibration"] >= 8
            proba = m.predict_proba(X)
            assert_allclose(proba.sum(axis=1), 1.0)
            assert m.fast_path_
        else:
            with pytest.raises(ModelError, match="calibration split"):
                GearStateModel().fit(X, y)


def test_calibration_with_fewer_folds_equals_the_default():
    """On a dataset large enough for 5 folds, the calibrated probabilities do not depend on the fold count."""
    (X, y, _, _), (Xt, _, _, _) = make_table(400, seed=5), make_table(50, seed=6)
    m = GearStateModel().fit(X, y)
    pipe = m.classifier_.calibrated_classifiers_[0].estimator
    from sklearn.calibration import CalibratedClassifierCV

    two = CalibratedClassifierCV(pipe, method="temperature", cv=2).fit(*_calibration_rows(m, X, y))
    assert_allclose(two.predict_proba(Xt), m.classifier_.predict_proba(Xt), atol=1e-9)


def _calibration_rows(m, X, y):
    from sklearn.model_selection import train_test_split

    index = {str(c): k for k, c in enumerate(m.classes_)}
    code = np.array([index[s] for s in y])
    _, X_cal, _, c_cal = train_test_split(
        X, code, test_size=m.calibration_fraction, stratify=code, random_state=m.random_state
    )
    return X_cal, c_cal


def test_estimator_api():
    """__init__ only stores parameters, so get_params/clone work as for any scikit-learn estimator."""
    m = GearStateModel(features=PAPER_FEATURES, quantity="acceleration", max_iter=7)
    c = clone(m)
    assert c.get_params() == m.get_params()
    assert not hasattr(c, "classes_")


# ----------------------------------------------------------------------------------------------- persistence
def test_save_load_round_trip_gives_identical_predictions(model, table, tmp_path):
    """A model saved with skops and loaded back predicts bit-identically, to a stream or to a file."""
    _, (X, _, _, _) = table
    buf = io.BytesIO()
    save_model(model, buf)
    buf.seek(0)
    loaded = load_model(buf)
    assert_array_equal(loaded.predict_proba(X), model.predict_proba(X))
    path = tmp_path / "model.skops"
    save_model(model, path)
    assert not list(tmp_path.glob("*.tmp"))
    again = load_model(path)
    assert_array_equal(again.predict(X), model.predict(X))
    assert_array_equal(again.predict_severity(X)["crack_length_m"], model.predict_severity(X)["crack_length_m"])
    assert again.diagnose(dict(zip(FEATURE_NAMES, X[0], strict=True)), "displacement") == model.diagnose(
        dict(zip(FEATURE_NAMES, X[0], strict=True)), "displacement"
    )


@pytest.mark.parametrize("payload, name", [(os.system, "system"), (eval, "builtins.eval")])
def test_load_refuses_untrusted_types(table, payload, name):
    """A file naming a type outside sklearn/numpy/classifier (here a function that would run commands or code
    if the model ever called it) is refused before anything is constructed."""
    (X, y, _, _), _ = table
    m = GearStateModel(max_iter=5).fit(X[:400], y[:400])
    m.hook_ = payload
    buf = io.BytesIO()
    save_model(m, buf)
    buf.seek(0)
    with pytest.raises(ModelError, match=f"untrusted types.*{name}"):
        load_model(buf)


def test_load_refuses_garbage_and_non_models(tmp_path):
    """Bytes that are not a skops file, and a skops file that holds something other than a GearStateModel, are
    ModelErrors; so is a missing file."""
    bad = tmp_path / "bad.skops"
    bad.write_bytes(b"not a zip file")
    with pytest.raises(ModelError, match="not a skops model file"):
        load_model(bad)
    import skops.io as sio

    other = tmp_path / "array.skops"
    sio.dump(np.arange(3), other)
    with pytest.raises(ModelError, match="not a GearStateModel"):
        load_model(other)
    with pytest.raises(ModelError, match="cannot read"):
        load_model(tmp_path / "missing.skops")


def test_model_card(model, table, tmp_path):
    """The card holds the features with units, the quantity, classes, training summary, held-out metrics with the
    confusion matrix, the OOD threshold and software versions, as JSON and as Markdown."""
    _, (X, y, crack, wear) = table
    metrics = evaluate(model, X, y, crack_length_m=crack, wear_cycles_log10=wear)
    json_path, md_path = write_model_card(
        model, metrics, tmp_path / "card", training_spec_hash="abc123", dataset_info={"source": "synthetic"}
    )
    card = json.loads(json_path.read_text())
    assert card["quantity"] == "displacement" and card["unit"] == "m"
    assert card["classes"] == list(STATES)
    assert [f["name"] for f in card["features"]] == list(FEATURE_NAMES)
    assert {f["name"]: f["unit"] for f in card["features"]}["rms"] == "m"
    assert card["training_spec_hash"] == "abc123"
    assert card["training_data"]["n_samples"] == 2000
    assert card["training_data"]["dataset"] == {"source": "synthetic"}
    assert card["metrics_held_out"]["confusion_matrix"] == metrics["confusion_matrix"]
    assert card["ood_threshold"] == model.ood_threshold_
    assert {"python", "numpy", "scikit-learn", "skops"} <= set(card["software"])
    md = md_path.read_text()
    assert "Confusion matrix" in md and "| compound |" in md and "abc123" in md


# ----------------------------------------------------------------------------------------- logistic estimator
@pytest.fixture(scope="module")
def logistic(table):
    (X, y, crack, wear), _ = table
    return GearStateModel(estimator="logistic").fit(X, y, crack_length_m=crack, wear_cycles_log10=wear)


def test_logistic_classifies_and_calibrates(logistic, table):
    """The clusters are Gaussian with equal covariances, so the Bayes classifier is linear: the logistic model
    reaches the Bayes rate of about 0.87 (see test_fit_predict_and_class_order; > 0.80 for the signed-log
    distortion of the inputs), and its temperature-scaled probabilities pass the same reliability check as the
    trees' (mean top probability within 0.05 of the accuracy)."""
    _, (X, y, _, _) = table
    assert tuple(logistic.classes_) == STATES
    p = logistic.predict_proba(X)
    assert_allclose(p.sum(axis=1), 1.0, rtol=1e-12)
    accuracy = np.mean(logistic.classes_[p.argmax(axis=1)] == y)
    assert accuracy > 0.80
    assert abs(p.max(axis=1).mean() - accuracy) < 0.05
    assert logistic.crack_regressor_ is not None  # the severity regressors are trees with either estimator


def test_logistic_fast_path_matches_scikit_learn(logistic, table):
    """The folded coefficients give the scikit-learn pipeline's calibrated probabilities to 1e-9 on new rows
    (they agree to rounding, ~1e-15), and diagnose uses them."""
    _, (X, _, _, _) = table
    assert logistic.fast_path_ and logistic._fast_cls is None
    Xf = X[:, logistic._cols]
    assert_allclose(logistic._proba_fast(Xf), logistic.classifier_.predict_proba(Xf), atol=1e-9)
    d = logistic.diagnose(dict(zip(FEATURE_NAMES, X[0], strict=True)), "displacement")
    assert_allclose(list(d.probabilities.values()), logistic.classifier_.predict_proba(Xf[:1])[0], atol=1e-9)


def test_logistic_binary_fast_path():
    """Two states: one decision value d, logits (−d, d) as CalibratedClassifierCV builds them."""
    (X, y, _, _) = make_table(600, seed=7)
    keep = np.isin(y, ["normal", "cracked"])
    m = GearStateModel(estimator="logistic").fit(X[keep], y[keep])
    assert tuple(m.classes_) == ("normal", "cracked") and m.fast_path_
    Xf = X[:, m._cols]
    assert_allclose(m._proba_fast(Xf), m.classifier_.predict_proba(Xf), atol=1e-9)


def test_logistic_extrapolates_a_load_trend():
    """Levels that scale with the load L: rms = 100·L·(1 healthy, 2 cracked), peak-to-peak = 600·L, so
    log(rms) − log(peak-to-peak) tells the states apart at any load, a linear rule in the log features (the signed
    log is log(x) to 1 % for these values > 100). Trained on loads 1-2 and tested on loads 3-4, beyond them: the
    logistic model is right on 99 % of the rows or more (1.00 over 20 seeds; with noise of 5 % per feature the
    classes are 10 standard deviations of their log-ratio apart). The trees are constant beyond the training
    range of peak-to-peak, so the hgb model is near chance there (0.46-0.56 over the same seeds; < 0.7 asserted)."""
    rng = np.random.default_rng(11)

    def rows(n, lo, hi):
        load = rng.uniform(lo, hi, n)
        y = np.where(rng.random(n) < 0.5, "normal", "cracked")
        rms = 100.0 * load * np.where(y == "cracked", 2.0, 1.0) * np.exp(rng.normal(0, 0.05, n))
        p2p = 600.0 * load * np.exp(rng.normal(0, 0.05, n))
        return np.column_stack([rms, p2p]), y

    X, y = rows(400, 1.0, 2.0)
    Xt, yt = rows(400, 3.0, 4.0)
    names = ["rms", "peak_to_peak"]
    m = GearStateModel(estimator="logistic", quantity="acceleration").fit(X, y, feature_names=names)
    assert np.mean(m.predict(Xt) == yt) >= 0.99
    trees = GearStateModel(quantity="acceleration").fit(X, y, feature_names=names)
    assert np.mean(trees.predict(Xt) == yt) < 0.7


def test_logistic_round_trip_and_card(logistic, table, tmp_path):
    """A logistic model saved with skops loads (its signed-log function is a classifier type, so trusted) and
    predicts bit-identically; its card names the estimator."""
    _, (X, y, _, _) = table
    save_model(logistic, tmp_path / "m.skops")
    again = load_model(tmp_path / "m.skops")
    assert again.estimator == "logistic" and again.fast_path_
    assert_array_equal(again.predict_proba(X), logistic.predict_proba(X))
    json_path, md_path = write_model_card(
        logistic, evaluate(logistic, X, y), tmp_path, training_spec_hash="h", dataset_info={}
    )
    card = json.loads(json_path.read_text())
    assert card["estimators"]["estimator"] == "logistic"
    assert "LogisticRegression(C=10.0)" in card["estimators"]["classifier"]
    assert "LogisticRegression" in md_path.read_text()


def test_models_saved_before_the_estimator_parameter_load_as_hgb(table):
    """A model file written before ``estimator`` existed lacks the new attributes; it loads as an hgb model with
    the same predictions (and a repr, which reads every parameter)."""
    (X, y, _, _), _ = table
    m = GearStateModel(max_iter=10).fit(X[:600], y[:600])
    expected = m.predict_proba(X)
    for name in ("estimator", "logistic_c", "_fast_linear", "_ood_log"):
        delattr(m, name)
    buf = io.BytesIO()
    save_model(m, buf)
    buf.seek(0)
    old = load_model(buf)
    assert old.estimator == "hgb" and old.fast_path_ and "GearStateModel" in repr(old)
    assert_array_equal(old.predict_proba(X), expected)


def test_estimator_parameters_are_checked(table):
    """An unknown estimator or a non-positive C is a ModelError naming the parameter."""
    (X, y, _, _), _ = table
    from classifier import ESTIMATORS

    assert ESTIMATORS == ("hgb", "logistic")
    with pytest.raises(ModelError, match="estimator must be one of"):
        GearStateModel(estimator="svm").fit(X, y)
    with pytest.raises(ModelError, match="logistic_c must be"):
        GearStateModel(estimator="logistic", logistic_c=0.0).fit(X, y)


def test_diagnosis_ood_reason(model, table):
    """The model leaves ood_reason None; a caller that knows the envelope sets it, and to_dict carries it."""
    _, (X, _, _, _) = table
    d = model.diagnose(dict(zip(FEATURE_NAMES, X[0], strict=True)), "displacement")
    assert d.ood_reason is None and d.to_dict()["ood_reason"] is None
    flagged = dataclasses.replace(d, ood=True, state="unknown", ood_reason="speed 900 r/min above 600")
    assert flagged.to_dict()["ood_reason"] == "speed 900 r/min above 600"
