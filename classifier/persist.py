"""Save and load a :class:`~classifier.model.GearStateModel` with skops (never pickle), and write its model card.

Loading is safe against untrusted files: the file's types are listed with ``skops.io.get_untrusted_types``
before anything is constructed, and only types from scikit-learn, numpy and this package are accepted. A file
that names any other type (for instance ``builtins.eval`` or ``os.system``) is refused with :class:`ModelError`.
"""

from __future__ import annotations

import json
import os
import platform
import tempfile
from datetime import UTC, datetime
from importlib import metadata
from pathlib import Path
from typing import BinaryIO

import numpy as np
import skops.io as sio

from .exceptions import ModelError
from .features import feature_units
from .model import GearStateModel

__all__ = ["TRUSTED_MODULES", "save_model", "load_model", "model_card", "write_model_card"]

#: Top-level modules whose types a model file may name.
TRUSTED_MODULES: frozenset[str] = frozenset({"sklearn", "numpy", "classifier"})


def save_model(model: GearStateModel, path: str | os.PathLike | BinaryIO) -> None:
    """Write a fitted model in the skops format.

    Parameters
    ----------
    model : GearStateModel
        Fitted model.
    path : path or binary stream
        Destination. A path is written atomically (to a temporary file in the same folder, then renamed), so
        a reader never sees half a file.

    Raises
    ------
    ModelError
        The model is not a fitted :class:`GearStateModel`, or it cannot be serialised.
    """
    if not isinstance(model, GearStateModel) or not hasattr(model, "classes_"):
        raise ModelError(f"expected a fitted GearStateModel, got {type(model).__name__}")
    try:
        data = sio.dumps(model, compression=8)  # zipfile.ZIP_DEFLATED
    except Exception as exc:  # skops raises a variety of types for unsupported objects
        raise ModelError(f"cannot serialise the model: {exc}") from exc
    if hasattr(path, "write"):
        path.write(data)
        return
    target = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=target.parent)
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
        os.replace(tmp, target)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def _is_trusted(type_name: str) -> bool:
    return type_name.split(".", 1)[0] in TRUSTED_MODULES


def load_model(path: str | os.PathLike | BinaryIO) -> GearStateModel:
    """Read a model written by :func:`save_model`, refusing files that name untrusted types.

    Parameters
    ----------
    path : path or binary stream

    Returns
    -------
    GearStateModel

    Raises
    ------
    ModelError
        The file cannot be read, is not a skops file, names a type outside :data:`TRUSTED_MODULES`, or does
        not hold a :class:`GearStateModel`.
    """
    try:
        data = path.read() if hasattr(path, "read") else Path(path).read_bytes()
    except OSError as exc:
        raise ModelError(f"cannot read model file {path}: {exc}") from exc
    try:
        untrusted = sio.get_untrusted_types(data=data)
    except Exception as exc:
        raise ModelError(f"not a skops model file: {exc}") from exc
    refused = sorted(t for t in untrusted if not _is_trusted(t))
    if refused:
        raise ModelError(f"model file names untrusted types {refused}; only {sorted(TRUSTED_MODULES)} are accepted")
    try:
        model = sio.loads(data, trusted=list(untrusted))
    except Exception as exc:
        raise ModelError(f"cannot load the model: {exc}") from exc
    if not isinstance(model, GearStateModel):
        raise ModelError(f"model file holds a {type(model).__name__}, not a GearStateModel")
    return model


def _versions() -> dict[str, str]:
    out = {"python": platform.python_version()}
    for dist in ("gearcm", "numpy", "scipy", "scikit-learn", "skops"):
        try:
            out[dist] = metadata.version(dist)
        except metadata.PackageNotFoundError:
            out[dist] = "not installed"
    return out


def _jsonable(obj):
    if isinstance(obj, dict):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return _jsonable(obj.tolist())
    if isinstance(obj, np.generic):
        return obj.item()
    return obj


def _estimator(model: GearStateModel) -> str:
    return getattr(model, "estimator", "hgb")  # models saved before the estimator parameter are "hgb"


def _classifier_text(model: GearStateModel) -> str:
    if _estimator(model) == "logistic":
        return f"signed log + StandardScaler + LogisticRegression(C={model.logistic_c})"
    return (
        "StandardScaler + HistGradientBoostingClassifier("
        f"max_iter={model.max_iter}, learning_rate={model.learning_rate}, max_leaf_nodes={model.max_leaf_nodes})"
    )


def model_card(model: GearStateModel, metrics: dict, *, training_spec_hash: str, dataset_info: dict) -> dict:
    """The model card as a JSON-serialisable dict (see :func:`write_model_card`)."""
    if not hasattr(model, "classes_"):
        raise ModelError("the model is not fitted")
    units = feature_units(model.unit_)
    return _jsonable(
        {
            "model": "GearStateModel",
            "created_utc": datetime.now(UTC).isoformat(timespec="seconds"),
            "training_spec_hash": training_spec_hash,
            "quantity": model.quantity,
            "unit": model.unit_,
            "classes": list(model.classes_),
            "features": [{"name": f, "unit": units.get(f, "?")} for f in model.features_],
            "estimators": {
                "estimator": _estimator(model),
                "classifier": _classifier_text(model),
                "calibration": f"temperature scaling on a held-out {model.calibration_fraction:.0%} split",
                "severity": {
                    "crack_length_m": model.crack_regressor_ is not None,
                    "wear_cycles_log10": model.wear_regressor_ is not None,
                },
                "ood": "smallest Ledoit-Wolf Mahalanobis distance to a state, on standardised "
                + ("signed-log features" if _estimator(model) == "logistic" else "features"),
            },
            "ood_threshold": model.ood_threshold_,
            "ood_quantile": model.ood_quantile,
            "training_data": {**model.training_summary_, "dataset": dataset_info},
            "metrics_held_out": metrics,
            "software": _versions(),
        }
    )


def _markdown(card: dict) -> str:
    m = card["metrics_held_out"]
    lines = [
        f"# Model card: gear state ({card['quantity']}, {card['unit']})",
        "",
        f"- Created (UTC): {card['created_utc']}",
        f"- Training spec hash: `{card['training_spec_hash']}`",
        f"- Classes: {', '.join(card['classes'])}",
        f"- Classifier: {card['estimators']['classifier']}; {card['estimators']['calibration']}",
        f"- Out-of-distribution: {card['estimators']['ood']}; threshold {card['ood_threshold']:.4g} "
        f"({card['ood_quantile']:.1%} of the training scores)",
        "",
        "## Features",
        "",
        "| feature | unit |",
        "|---|---|",
        *(f"| {f['name']} | {f['unit']} |" for f in card["features"]),
        "",
        "## Training data",
        "",
        "```json",
        json.dumps(card["training_data"], indent=2, sort_keys=True),
        "```",
        "",
        "## Metrics on held-out data",
        "",
    ]
    for key in ("n_samples", "accuracy", "macro_f1", "crack_length_mae_m", "wear_cycles_log10_mae", "ood_fraction"):
        if key in m:
            val = m[key]
            lines.append(f"- {key}: {val:.4g}" if isinstance(val, float) else f"- {key}: {val}")
    if "f1_per_class" in m:
        lines.append("- F1 per class: " + ", ".join(f"{k} {v:.3f}" for k, v in m["f1_per_class"].items()))
    if "confusion_matrix" in m and "labels" in m:
        labels = m["labels"]
        lines += ["", "Confusion matrix (rows true, columns predicted):", ""]
        lines.append("| true \\ predicted | " + " | ".join(labels) + " |")
        lines.append("|---" * (len(labels) + 1) + "|")
        for lab, row in zip(labels, m["confusion_matrix"], strict=True):
            lines.append(f"| {lab} | " + " | ".join(str(v) for v in row) + " |")
    lines += ["", "## Software", "", *(f"- {k}: {v}" for k, v in card["software"].items()), ""]
    return "\n".join(lines)


def write_model_card(
    model: GearStateModel,
    metrics: dict,
    out_dir: str | os.PathLike,
    *,
    training_spec_hash: str,
    dataset_info: dict,
) -> tuple[Path, Path]:
    """Write ``model_card.json`` and ``model_card.md`` into ``out_dir``.

    Parameters
    ----------
    model : GearStateModel
        Fitted model.
    metrics : dict
        Held-out metrics, as returned by :func:`~classifier.model.evaluate`.
    out_dir : path
        Folder; created if missing.
    training_spec_hash : str
        Hash of the dataset/training specification the model was made from.
    dataset_info : dict
        JSON-serialisable description of the training data (source, seed, ranges, ...).

    Returns
    -------
    (Path, Path)
        Paths of the JSON and the Markdown card.
    """
    card = model_card(model, metrics, training_spec_hash=training_spec_hash, dataset_info=dataset_info)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    json_path = out / "model_card.json"
    md_path = out / "model_card.md"
    json_path.write_text(json.dumps(card, indent=2, sort_keys=True) + "\n", encoding="utf-8")
    md_path.write_text(_markdown(card), encoding="utf-8")
    return json_path, md_path
