"""Train and evaluate gear-state models on dataset folders (what ``gearcm train`` and ``gearcm evaluate`` run).

Glue between the files a dataset job writes (``features.parquet``, ``manifest.json``; see
:mod:`service.datasets`) and :mod:`classifier`: it reads the table, holds out a stratified test split, fits a
:class:`~classifier.model.GearStateModel` (which itself holds out a calibration split of its training rows),
and writes a model folder::

    MODEL_DIR/model.skops        the fitted model (skops, loaded with a trusted-types check)
    MODEL_DIR/model_card.json    features, training data, held-out metrics, confusion matrix, spec hash
    MODEL_DIR/model_card.md      the same for people

The training spec hash is the sha256 of the dataset's canonical spec JSON (``DatasetSpec.canonical_json``),
recomputed from the manifest and checked against the hash stored there.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from service.exceptions import InputNotFound, InvalidDataset

__all__ = [
    "MODEL_FILE",
    "DatasetTable",
    "load_dataset",
    "train",
    "evaluate_model",
    "load_model_dir",
    "FEATURE_SETS",
]

MODEL_FILE = "model.skops"
FEATURE_SETS = ("all", "classic", "paper", "time")
#: Held-out share of the dataset for the model card's metrics (the model also holds out calibration rows).
TEST_FRACTION = 0.2


@dataclass(frozen=True)
class DatasetTable:
    """The feature table of a dataset folder.

    Attributes
    ----------
    folder : Path
    manifest : dict
        ``manifest.json``.
    columns : dict[str, ndarray]
        Every column of ``features.parquet``, shape (n_rows,) each.
    feature_names : tuple of str
        The feature columns, in table order.
    quantity, unit : str
        Measured quantity and unit the features were computed on.
    spec_sha256 : str
        Hash of the dataset's canonical spec.
    """

    folder: Path
    manifest: dict
    columns: dict[str, np.ndarray]
    feature_names: tuple[str, ...]
    quantity: str
    unit: str
    spec_sha256: str

    @property
    def n_rows(self) -> int:
        return int(self.columns["index"].shape[0])

    def X(self) -> np.ndarray:
        """Feature matrix, shape (n_rows, n_features), columns in :attr:`feature_names` order."""
        return np.column_stack([self.columns[f].astype(np.float64) for f in self.feature_names])

    @property
    def states(self) -> np.ndarray:
        return self.columns["state"].astype(str)

    @property
    def crack_length_m(self) -> np.ndarray:
        """Crack length (m); NaN where the state has no crack."""
        has = np.isin(self.states, ("cracked", "compound"))
        return np.where(has, self.columns["crack_length_m"].astype(float), np.nan)

    @property
    def wear_cycles_log10(self) -> np.ndarray:
        """log10 of the wear cycles; NaN where the state has no wear."""
        cycles = self.columns["wear_cycles"].astype(float)
        has = np.isin(self.states, ("worn", "compound")) & (cycles > 0)
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.where(has, np.log10(np.where(has, cycles, 1.0)), np.nan)

    def snr_db(self) -> np.ndarray:
        """SNR of each row (dB); NaN for noiseless rows."""
        return self.columns["snr_db"].astype(float)


def load_dataset(folder: str | os.PathLike) -> DatasetTable:
    """Read ``features.parquet`` and ``manifest.json`` of a dataset folder.

    Raises
    ------
    InputNotFound
        The folder or one of the files is missing.
    InvalidDataset
        The table lacks columns, holds non-finite features, or the manifest's spec hash does not match its
        spec.
    """
    import pyarrow.parquet as pq

    from service.datasets import DatasetSpec

    root = Path(folder)
    table_path, manifest_path = root / "features.parquet", root / "manifest.json"
    for p in (table_path, manifest_path):
        if not p.is_file():
            raise InputNotFound(f"{p}: no such file; is {root} a finished dataset folder (gearcm generate)?")
    manifest = json.loads(manifest_path.read_text(encoding="utf-8"))
    spec_hash = DatasetSpec.from_dict(manifest["spec"]).sha256
    if spec_hash != manifest.get("spec_sha256"):
        raise InvalidDataset(
            f"{manifest_path}: spec_sha256 {manifest.get('spec_sha256')} does not match its spec "
            f"({spec_hash}); the manifest was edited or written by another version"
        )
    try:
        table = pq.read_table(table_path)
    except Exception as exc:  # pyarrow raises ArrowInvalid, OSError, ... for damaged files
        raise InvalidDataset(f"{table_path}: cannot be read ({exc})") from exc
    names = tuple(manifest.get("feature_names", ()))
    required = ("index", "state", "crack_length_m", "wear_cycles", "speed_rpm", "torque_nm", "snr_db", *names)
    missing = [c for c in required if c not in table.column_names]
    if missing or not names:
        raise InvalidDataset(f"{table_path}: lacks columns {missing or ['(feature names)']}")
    columns = {c: table.column(c).to_numpy(zero_copy_only=False) for c in table.column_names}
    columns["snr_db"] = np.array([np.nan if v is None else v for v in table.column("snr_db").to_pylist()])
    data = DatasetTable(root, manifest, columns, names, manifest["quantity"], manifest["unit"], spec_hash)
    bad = ~np.isfinite(data.X()).all(axis=1)
    if bad.any():
        raise InvalidDataset(
            f"{table_path}: {int(bad.sum())} rows have non-finite features (first index "
            f"{int(data.columns['index'][bad][0])})"
        )
    return data


def _feature_list(features: str) -> tuple[str, ...] | None:
    from classifier import CLASSIC_FEATURES, PAPER_FEATURES, TIME_FEATURES

    if features == "all":
        return None
    if features == "time":
        return tuple(TIME_FEATURES)
    if features == "paper":
        return tuple(PAPER_FEATURES)
    if features == "classic":
        return tuple(CLASSIC_FEATURES)
    raise InvalidDataset(f"features must be one of {FEATURE_SETS}, got {features!r}")


def _split(states: np.ndarray, fraction: float, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Stratified train/test row indices."""
    from sklearn.model_selection import train_test_split

    rows = np.arange(states.shape[0])
    try:
        train_rows, test_rows = train_test_split(rows, test_size=fraction, stratify=states, random_state=seed)
    except ValueError as exc:
        counts = {s: int((states == s).sum()) for s in np.unique(states)}
        raise InvalidDataset(
            f"cannot hold out a stratified {fraction:.0%} test split from {counts}: {exc}"
        ) from None
    return np.sort(train_rows), np.sort(test_rows)


def _calibration_fraction(states: np.ndarray, default: float = 0.25) -> float:
    """The model's calibration share: the default, raised for small datasets so that every state keeps at
    least 5 calibration rows (scikit-learn's CalibratedClassifierCV splits them 5-fold; fewer raise)."""
    smallest = min(int((states == s).sum()) for s in np.unique(states))
    return float(min(0.7, max(default, 5.5 / max(smallest, 1))))


def _dataset_info(data: DatasetTable, rows: int) -> dict[str, Any]:
    spec = data.manifest["spec"]
    return {
        "name": data.manifest["name"],
        "folder": str(data.folder),
        "spec_sha256": data.spec_sha256,
        "rows": rows,
        "ranges": {
            k: spec[k]
            for k in (
                "crack_length_mm",
                "crack_angle_deg",
                "wear_cycles",
                "speed_rpm",
                "torque_nm",
                "snr_db",
                "duration_s",
                "sample_rate_hz",
            )
        },
        "seed": spec["seed"],
        "feature_channel": data.manifest.get("feature_channel"),
    }


def train(
    dataset: str | os.PathLike | DatasetTable,
    out_dir: str | os.PathLike,
    *,
    features: str = "all",
    quantity: str | None = None,
    test_fraction: float = TEST_FRACTION,
    seed: int = 0,
    **model_params: Any,
) -> dict[str, Any]:
    """Fit a gear-state model on a dataset folder and write the model folder.

    Parameters
    ----------
    dataset : path or DatasetTable
        A finished dataset folder.
    out_dir : path
        Model folder to write (``model.skops``, ``model_card.json``, ``model_card.md``).
    features : {"all", "classic", "paper", "time"}
        Every feature of the table, the 13 classic ones (``classifier.CLASSIC_FEATURES``: the first model
        version's), the paper's three (RMS, kurtosis, peak-to-peak), or the four time-domain ones
        (``classifier.TIME_FEATURES``: no tooth count or shaft speed needed, any sample rate).
    quantity : {"displacement", "acceleration"}, optional
        Checked against the dataset's quantity (a dataset holds the features of one quantity).
    test_fraction : float
        Stratified share of the rows held out for the card's metrics.
    seed : int
        Seed of the split and of the model.
    **model_params
        Further :class:`~classifier.model.GearStateModel` parameters (``max_iter``, ...).

    Returns
    -------
    dict
        The model card.
    """
    from classifier import GearStateModel, QuantityMismatch, evaluate, save_model, write_model_card

    data = dataset if isinstance(dataset, DatasetTable) else load_dataset(dataset)
    if quantity is not None and quantity != data.quantity:
        raise QuantityMismatch("quantity", data.quantity, quantity)
    X, y = data.X(), data.states
    crack, wear = data.crack_length_m, data.wear_cycles_log10
    train_rows, test_rows = _split(y, test_fraction, seed)
    model_params.setdefault("calibration_fraction", _calibration_fraction(y[train_rows]))
    model = GearStateModel(
        features=_feature_list(features),
        quantity=data.quantity,
        unit=data.unit,
        random_state=seed,
        **model_params,
    )
    model.fit(
        X[train_rows],
        y[train_rows],
        feature_names=data.feature_names,
        crack_length_m=crack[train_rows],
        wear_cycles_log10=wear[train_rows],
    )
    metrics = evaluate(
        model, X[test_rows], y[test_rows], crack_length_m=crack[test_rows], wear_cycles_log10=wear[test_rows]
    )
    metrics["split"] = {
        "train_rows": int(train_rows.size),
        "test_rows": int(test_rows.size),
        "test_fraction": test_fraction,
        "seed": seed,
    }
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    save_model(model, out / MODEL_FILE)
    info = _dataset_info(data, int(train_rows.size))
    info["feature_set"] = features
    json_path, _ = write_model_card(
        model, metrics, out, training_spec_hash=data.spec_sha256, dataset_info=info
    )
    return json.loads(json_path.read_text(encoding="utf-8"))


def load_model_dir(path: str | os.PathLike):
    """Load a model from a model folder (``MODEL_DIR/model.skops``) or a ``.skops`` file."""
    from classifier import load_model

    p = Path(path)
    file = p / MODEL_FILE if p.is_dir() else p
    if not file.is_file():
        raise InputNotFound(f"{file}: no such model file (gearcm train writes MODEL_DIR/{MODEL_FILE})")
    return load_model(file)


def _grouped(model, data: DatasetTable, key: np.ndarray, label) -> dict[str, Any]:
    from classifier import evaluate

    out = {}
    X, y = data.X(), data.states
    for value in sorted(set(key.tolist()), key=lambda v: (np.isnan(v), v)):
        rows = np.isnan(key) if np.isnan(value) else key == value
        m = evaluate(
            model,
            X[rows],
            y[rows],
            crack_length_m=data.crack_length_m[rows],
            wear_cycles_log10=data.wear_cycles_log10[rows],
        )
        out[label(value)] = {
            k: m[k]
            for k in (
                "n_samples",
                "accuracy",
                "macro_f1",
                "f1_per_class",
                "crack_length_mae_m",
                "wear_cycles_log10_mae",
                "ood_fraction",
            )
        }
    return out


def evaluate_model(
    model_path: str | os.PathLike, dataset: str | os.PathLike | DatasetTable
) -> dict[str, Any]:
    """Metrics of a trained model on a (separately generated) dataset: overall and per SNR.

    Returns
    -------
    dict
        JSON-serialisable report: ``model`` (path, training spec hash, features), ``dataset`` (name, spec
        hash, rows), ``metrics`` (:func:`classifier.evaluate` on every row, with the confusion matrix),
        ``by_snr_db`` (the same metrics per SNR value; ``"none"`` for noiseless rows) and
        ``same_spec_as_training`` (True if the model was trained on this very dataset, whose rows then include
        its training rows).
    """
    from classifier import QuantityMismatch, evaluate

    model = load_model_dir(model_path)
    data = dataset if isinstance(dataset, DatasetTable) else load_dataset(dataset)
    if data.quantity != model.quantity:
        raise QuantityMismatch("quantity", model.quantity, data.quantity)
    missing = [f for f in model.columns_ if f not in data.feature_names]
    if missing:
        raise InvalidDataset(f"{data.folder}: lacks the model's feature columns {missing}")
    X = np.column_stack([data.columns[f].astype(np.float64) for f in model.columns_])
    metrics = evaluate(
        model, X, data.states, crack_length_m=data.crack_length_m, wear_cycles_log10=data.wear_cycles_log10
    )
    card_path = (
        Path(model_path) if Path(model_path).is_dir() else Path(model_path).parent
    ) / "model_card.json"
    card = json.loads(card_path.read_text(encoding="utf-8")) if card_path.is_file() else {}
    trained_on = card.get("training_spec_hash")
    return {
        "model": {
            "path": str(model_path),
            "training_spec_hash": trained_on,
            "features": list(model.features_),
            "quantity": model.quantity,
        },
        "dataset": {
            "name": data.manifest["name"],
            "folder": str(data.folder),
            "spec_sha256": data.spec_sha256,
            "rows": data.n_rows,
        },
        "same_spec_as_training": trained_on == data.spec_sha256,
        "metrics": metrics,
        "by_snr_db": _grouped(model, data, data.snr_db(), lambda v: "none" if np.isnan(v) else f"{v:g}"),
    }
