"""Train a gear-state model on labelled recordings (``gearcm train --recordings``, ``POST /v1/models`` with
``recording_ids``).

A labelled recording is a gearcm MCAP file whose ``gearcm.labels`` metadata names the gear's condition in
``state``: what ``gearcm import --label`` writes for a CSV, and what ``gearcm simulate`` writes for a simulated
signal. The labels map to :data:`classifier.STATES` through :data:`LABEL_STATES` (``healthy`` -> normal,
``broken`` -> cracked, ...). Every recording is cut into windows of one channel, each window gives one feature
row, and a :class:`classifier.GearStateModel` is fitted on all rows. The model folder is the one
:func:`service.models.training.train` writes, plus ``service.json``::

    MODEL_DIR/model.skops       the fitted model
    MODEL_DIR/model_card.json   the recordings (file, label, state, windows, sha256), window length, channel,
                                feature set, estimator and label mapping (under training_data.dataset), the
                                held-out metrics, and the envelope (``envelope``: sample rate, quantity,
                                unit, speeds and torques when the recordings say)
    MODEL_DIR/model_card.md
    MODEL_DIR/service.json      what the service needs to diagnose with it: the feature set, the pinion teeth
                                (None for the time-domain set, which needs none), the channel

The held-out metrics are by recording, never by window: windows of one recording share its session, sensor
mounting and operating point, so a window split would mostly measure how well the model remembers a file. The
recordings are split into grouped folds (all windows of a recording in one fold, the states spread over the
folds); each fold is predicted by a model fitted on the other folds.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import math
import os
import warnings
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import orjson

from service.exceptions import InputNotFound, InvalidInput

__all__ = [
    "LABEL_STATES",
    "RECORDING_FEATURE_SETS",
    "SERVICE_FILE",
    "RecordingWindows",
    "state_of_label",
    "recording_files",
    "read_recording",
    "train_from_recordings",
    "run_recordings_training",
]

#: Label (case and surrounding blanks ignored) -> gear state. The states' own names are labels too.
LABEL_STATES: dict[str, str] = {
    "normal": "normal",
    "healthy": "normal",
    "good": "normal",
    "ok": "normal",
    "cracked": "cracked",
    "crack": "cracked",
    "broken": "cracked",
    "chipped": "cracked",
    "worn": "worn",
    "compound": "compound",
}
#: Feature sets a model can be trained on from recordings: the time-domain four (no speed or teeth needed) or
#: all features (the TSA indicators need the shaft speed and the pinion teeth).
RECORDING_FEATURE_SETS: tuple[str, ...] = ("time", "all")
SERVICE_FILE = "service.json"
#: Most folds of the held-out estimate (fewer with fewer recordings).
MAX_FOLDS = 5


def state_of_label(label: Any, source: str) -> str:
    """The gear state of a recording label; InvalidInput naming ``source`` and the label if it is unknown."""
    key = str(label).strip().lower() if label is not None else ""
    if key not in LABEL_STATES:
        known = ", ".join(sorted(LABEL_STATES))
        raise InvalidInput(
            f"{source}: label {label!r} is not a known gear condition; use one of {known} (gearcm import --label ...)"
        )
    return LABEL_STATES[key]


def recording_files(paths: Iterable[str | os.PathLike]) -> list[Path]:
    """The recordings named by ``paths``: files as given, folders as their ``*.mcap`` files (sorted).

    Raises
    ------
    InputNotFound
        A path does not exist, a folder holds no ``.mcap`` file, or no path is given.
    InvalidInput
        A recording is named twice.
    """
    files: list[Path] = []
    for p in map(Path, paths):
        if p.is_dir():
            found = sorted(q for q in p.glob("*.mcap") if q.is_file())
            if not found:
                raise InputNotFound(f"{p}: the folder holds no .mcap recording")
            files += found
        elif p.is_file():
            files.append(p)
        else:
            raise InputNotFound(f"{p}: no such recording or folder")
    if not files:
        raise InputNotFound("no recordings given")
    seen: dict[Path, Path] = {}
    for f in files:
        key = f.resolve()
        if key in seen:
            raise InvalidInput(f"{f}: the recording is named twice")
        seen[key] = f
    return files


@dataclass(frozen=True)
class RecordingWindows:
    """The feature rows of the windows of one channel of one labelled recording.

    Attributes
    ----------
    path : Path
    name : str
        File name without ``.mcap``.
    label, state : str
        The recording's label and its gear state (:data:`LABEL_STATES`).
    channel, quantity, unit : str
    sample_rate_hz : float
    speed_rpm, torque_nm : float or None
        Operating point, when the recording's metadata says.
    start_time_ns : ndarray of int, shape (n_windows,)
    feature_names : tuple of str
    X : ndarray, shape (n_windows, n_features)
        Feature rows, columns in ``feature_names`` order.
    """

    path: Path
    name: str
    label: str
    state: str
    channel: str
    quantity: str
    unit: str
    sample_rate_hz: float
    speed_rpm: float | None
    torque_nm: float | None
    start_time_ns: np.ndarray
    feature_names: tuple[str, ...]
    X: np.ndarray

    @property
    def n_windows(self) -> int:
        return int(self.X.shape[0])


def _number(value: Any) -> float | None:
    try:
        v = float(value)
    except (TypeError, ValueError):
        return None
    return v if math.isfinite(v) else None


def _check_options(window_s: float, features: str, shaft_hz: float | None, teeth: int | None) -> None:
    if not isinstance(window_s, (int, float)) or not (math.isfinite(window_s) and window_s > 0):
        raise InvalidInput(f"window_s must be a finite number of seconds > 0, got {window_s!r}")
    if features not in RECORDING_FEATURE_SETS:
        raise InvalidInput(f"features must be one of {RECORDING_FEATURE_SETS}, got {features!r}")
    if shaft_hz is not None and not (math.isfinite(shaft_hz) and shaft_hz > 0):
        raise InvalidInput(f"shaft_hz must be a finite number > 0, got {shaft_hz!r}")
    if features == "all" and teeth is None:
        raise InvalidInput(
            "features='all' needs teeth (the pinion tooth count) for the TSA features; give it, or train on "
            "features='time', which needs neither teeth nor shaft speed"
        )
    if teeth is not None and (isinstance(teeth, bool) or not isinstance(teeth, int) or teeth < 1):
        raise InvalidInput(f"teeth must be a positive integer, got {teeth!r}")


def read_recording(
    path: str | os.PathLike,
    *,
    channel: str | None = None,
    window_s: float = 1.0,
    features: str = "time",
    shaft_hz: float | None = None,
    teeth: int | None = None,
) -> RecordingWindows:
    """Read one labelled recording and compute the features of its windows.

    Parameters
    ----------
    path : path
        A gearcm MCAP recording with a ``gearcm.labels`` ``state``.
    channel : str, optional
        Vibration channel; needed when the recording has more than one.
    window_s : float
        Window length (s), no overlap; the incomplete last window is dropped.
    features : {"time", "all"}
        ``"time"``: :data:`classifier.TIME_FEATURES`; ``"all"``: every feature, which needs ``teeth`` and the
        shaft speed (``shaft_hz``, else the recording's ``speed_rpm`` / 60).
    shaft_hz : float, optional
        Pinion shaft speed (Hz) for ``"all"``; overrides the recording's.
    teeth : int, optional
        Pinion teeth, for ``"all"``.

    Raises
    ------
    InvalidInput
        No or an unknown label, no or an ambiguous channel, no shaft speed for ``"all"``, a recording shorter
        than one window, or a window whose features cannot be computed (the message names the file and the
        window).
    """
    from classifier import FEATURE_NAMES, TIME_FEATURES, ClassifierError, extract_features
    from service.recording import RecordingReader
    from service.recording import schemas as s

    _check_options(window_s, features, shaft_hz, teeth)
    path = Path(path)
    name = path.name[: -len(".mcap")] if path.name.endswith(".mcap") else path.name
    with RecordingReader(path) as reader:
        meta = reader.metadata()
        labels, params = meta.get(s.METADATA_LABELS, {}), meta.get(s.METADATA_PARAMS, {})
        if labels.get("state") in (None, ""):
            raise InvalidInput(
                f"{path}: no label (the gearcm.labels metadata has no 'state'); import it with "
                "gearcm import --label healthy|broken|worn|..."
            )
        state = state_of_label(labels["state"], str(path))
        infos = {c.name: c for c in reader.channels()}
        if channel is None:
            if len(infos) != 1:
                raise InvalidInput(f"{path}: has the channels {sorted(infos)}; choose one (--channel)")
            channel = next(iter(infos))
        if channel not in infos:
            raise InvalidInput(f"{path}: no vibration channel {channel!r}; channels: {', '.join(sorted(infos))}")
        info = infos[channel]
        speed = _number(params.get("speed_rpm", labels.get("speed_rpm")))
        torque = _number(params.get("torque_nm", labels.get("torque_nm")))
        shaft = shaft_hz if shaft_hz is not None else (speed / 60.0 if speed else None)
        if features == "all" and shaft is None:
            raise InvalidInput(
                f"{path}: features='all' needs the shaft speed and the recording does not say it; give shaft_hz"
            )
        names = tuple(TIME_FEATURES) if features == "time" else tuple(FEATURE_NAMES)
        kwargs = {"feature_set": "time"} if features == "time" else {"shaft_hz": shaft, "teeth": teeth}
        rows, starts = [], []
        for k, (t0, window) in enumerate(reader.iter_windows(channel, window_s)):
            try:
                with np.errstate(over="ignore", under="ignore", divide="ignore", invalid="ignore"):
                    f = extract_features(window, info.sample_rate_hz, **kwargs)
            except ClassifierError as exc:
                raise InvalidInput(f"{path}: window {k} (at {t0} ns): {exc}") from None
            row = [float(f[n]) for n in names]
            bad = [n for n, v in zip(names, row, strict=True) if not math.isfinite(v)]
            if bad:
                raise InvalidInput(f"{path}: window {k} (at {t0} ns): the features {bad} are not finite")
            rows.append(row)
            starts.append(t0)
    if not rows:
        raise InvalidInput(
            f"{path}: channel {channel} is shorter than one window of {window_s:g} s (--window-s); no feature row"
        )
    return RecordingWindows(
        path=path,
        name=name,
        label=str(labels["state"]),
        state=state,
        channel=channel,
        quantity=info.quantity,
        unit=info.unit,
        sample_rate_hz=float(info.sample_rate_hz),
        speed_rpm=speed,
        torque_nm=torque,
        start_time_ns=np.array(starts, dtype=np.int64),
        feature_names=names,
        X=np.array(rows, dtype=np.float64),
    )


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def _check_consistent(recs: Sequence[RecordingWindows]) -> None:
    from classifier import QUANTITY_UNITS

    first = recs[0]
    for attr, what in (("quantity", "quantity"), ("unit", "unit"), ("sample_rate_hz", "sample rate (Hz)")):
        values = {getattr(r, attr) for r in recs}
        if len(values) > 1:
            detail = ", ".join(f"{r.name}: {getattr(r, attr)}" for r in recs)
            raise InvalidInput(f"the recordings differ in {what} ({detail}); a model is trained on one")
    if first.quantity not in QUANTITY_UNITS:
        raise InvalidInput(
            f"{first.path}: channel {first.channel} measures {first.quantity!r}; a model trains on "
            f"{' or '.join(QUANTITY_UNITS)}"
        )
    states = {r.state for r in recs}
    if len(states) < 2:
        raise InvalidInput(
            f"training needs recordings of at least 2 gear states; all {len(recs)} are {sorted(states)[0]} "
            f"({', '.join(r.name for r in recs)})"
        )


def _model(recs_y: np.ndarray, quantity: str, unit: str, estimator: str, seed: int):
    from classifier import GearStateModel
    from service.models.training import _calibration_fraction

    return GearStateModel(
        quantity=quantity,
        unit=unit,
        estimator=estimator,
        random_state=seed,
        calibration_fraction=_calibration_fraction(recs_y),
    )


def _folds(states: list[str], seed: int) -> list[np.ndarray]:
    """Recording indices of each held-out fold: grouped by recording, the states spread over the folds."""
    from sklearn.model_selection import StratifiedGroupKFold

    n = len(states)
    # StratifiedGroupKFold needs at least one state with a recording in every fold
    k = min(MAX_FOLDS, n, max(states.count(s) for s in set(states)))
    if k < 2:
        return []
    idx = np.arange(n)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # "The least populated class has only 1 member"
        splitter = StratifiedGroupKFold(n_splits=k, shuffle=True, random_state=seed)
        return [test for _, test in splitter.split(idx, np.array(states), groups=idx)]


def _held_out(recs: Sequence[RecordingWindows], estimator: str, seed: int) -> dict[str, Any]:
    """Metrics of grouped folds by recording (see the module docstring), in :func:`classifier.evaluate`'s keys
    plus ``log_loss`` (mean −ln of the probability of the true state, clipped at 1e-15), ``per_recording`` and
    ``split``."""
    from classifier import STATES, ClassifierError

    truth, pred, ood, true_proba = [], [], [], []
    per_recording, skipped = [], []
    folds = _folds([r.state for r in recs], seed)
    for fold in folds:
        held = set(fold.tolist())
        train = [r for i, r in enumerate(recs) if i not in held]
        X = np.vstack([r.X for r in train])
        y = np.concatenate([np.full(r.n_windows, r.state) for r in train])
        reason = None
        if len(set(y)) < 2:
            reason = f"the other recordings hold only the state {y[0]}"
        else:
            try:
                m = _model(y, recs[0].quantity, recs[0].unit, estimator, seed).fit(
                    X, y, feature_names=recs[0].feature_names
                )
            except ClassifierError as exc:
                reason = f"cannot fit on the other recordings: {exc}"
        for i in sorted(held):
            r = recs[i]
            if reason is not None:
                skipped.append({"recording": r.name, "reason": reason})
                continue
            proba, o = m.predict_proba(r.X), m.is_ood(r.X)
            p = m.classes_[np.argmax(proba, axis=1)]
            known = list(m.classes_).index(r.state) if r.state in m.classes_ else None
            truth.append(np.full(r.n_windows, r.state))
            pred.append(p)
            ood.append(o)
            true_proba.append(proba[:, known] if known is not None else np.zeros(r.n_windows))
            per_recording.append(
                {
                    "recording": r.name,
                    "state": r.state,
                    "windows": r.n_windows,
                    "accuracy": float(np.mean(p == r.state)),
                    "predicted": {str(s): float(np.mean(p == s)) for s in m.classes_},
                    "ood_fraction": float(np.mean(o)),
                    "states_in_training": [str(c) for c in m.classes_],
                }
            )
    split = {
        "by": "recording",
        "method": "StratifiedGroupKFold (one group per recording)",
        "folds": len(folds),
        "seed": seed,
        "not_evaluated": skipped,
    }
    if not truth:
        return {"n_samples": 0, "accuracy": None, "macro_f1": None, "per_recording": [], "split": split}
    t, p, o = np.concatenate(truth), np.concatenate(pred), np.concatenate(ood)
    pt = np.concatenate(true_proba)
    labels = [s for s in STATES if s in set(t) or s in set(p)]
    cm = np.array([[int(np.sum((t == a) & (p == b))) for b in labels] for a in labels])
    f1 = {}
    for k, s in enumerate(labels):
        if s in set(t):
            tp, fp, fn = cm[k, k], cm[:, k].sum() - cm[k, k], cm[k, :].sum() - cm[k, k]
            f1[s] = float(2 * tp / (2 * tp + fp + fn))
    return {
        "n_samples": int(t.shape[0]),
        "accuracy": float(np.trace(cm) / cm.sum()),
        "macro_f1": float(np.mean(list(f1.values()))),
        "f1_per_class": f1,
        "labels": labels,
        "confusion_matrix": cm.tolist(),
        "crack_length_mae_m": None,
        "wear_cycles_log10_mae": None,
        "ood_fraction": float(np.mean(o)),
        "log_loss": float(np.mean(-np.log(np.clip(pt, 1e-15, 1.0)))),
        "per_recording": per_recording,
        "split": split,
    }


def _range(values: list[float | None]) -> list[float] | None:
    known = [v for v in values if v is not None]
    return [min(known), max(known)] if known else None


def train_from_recordings(
    paths: Iterable[str | os.PathLike],
    out_dir: str | os.PathLike,
    *,
    channel: str | None = None,
    window_s: float = 1.0,
    features: str = "time",
    estimator: str = "logistic",
    shaft_hz: float | None = None,
    teeth: int | None = None,
    seed: int = 0,
) -> dict[str, Any]:
    """Fit a gear-state model on labelled recordings and write the model folder (see the module docstring).

    Parameters
    ----------
    paths : iterable of path
        Recordings (``.mcap``) and folders of recordings.
    out_dir : path
        Model folder to write.
    channel : str, optional
        Vibration channel of every recording; needed when they have more than one.
    window_s : float
        Window length (s), no overlap.
    features : {"time", "all"}
        :data:`classifier.TIME_FEATURES` (any sample rate, no speed or teeth), or every feature (needs
        ``teeth`` and the shaft speed: ``shaft_hz`` or each recording's ``speed_rpm``).
    estimator : {"logistic", "hgb"}
        The model's classifier (:class:`classifier.GearStateModel`); logistic regression by default, which
        extrapolates from a few recordings at a few operating points.
    shaft_hz : float, optional
        Pinion shaft speed (Hz) of every recording, for ``"all"``.
    teeth : int, optional
        Pinion teeth, for ``"all"``; written to ``service.json`` (None for ``"time"``).
    seed : int
        Seed of the folds and the model.

    Returns
    -------
    dict
        The model card.

    Raises
    ------
    InputNotFound
        A path does not exist.
    InvalidInput
        An option is out of range, a recording has no or an unknown label, the recordings differ in quantity,
        unit or sample rate, or they hold fewer than 2 gear states.
    """
    from classifier import ESTIMATORS, save_model, write_model_card

    _check_options(window_s, features, shaft_hz, teeth)
    if estimator not in ESTIMATORS:
        raise InvalidInput(f"estimator must be one of {ESTIMATORS}, got {estimator!r}")
    files = recording_files(paths)
    recs = [
        read_recording(f, channel=channel, window_s=window_s, features=features, shaft_hz=shaft_hz, teeth=teeth)
        for f in files
    ]
    _check_consistent(recs)
    first = recs[0]
    X = np.vstack([r.X for r in recs])
    y = np.concatenate([np.full(r.n_windows, r.state) for r in recs])
    metrics = _held_out(recs, estimator, seed)
    model = _model(y, first.quantity, first.unit, estimator, seed).fit(X, y, feature_names=first.feature_names)

    recordings = [
        {
            "name": r.name,
            "file": str(r.path),
            "sha256": _sha256(r.path),
            "label": r.label,
            "state": r.state,
            "channel": r.channel,
            "windows": r.n_windows,
            "speed_rpm": r.speed_rpm,
            "torque_nm": r.torque_nm,
        }
        for r in recs
    ]
    options = {
        "channel": first.channel,
        "window_s": float(window_s),
        "feature_set": features,
        "estimator": estimator,
        "shaft_hz": shaft_hz,
        "teeth": teeth,
        "seed": seed,
    }
    spec_hash = hashlib.sha256(
        json.dumps({"recordings": [(r["sha256"], r["label"]) for r in recordings], **options}, sort_keys=True).encode()
    ).hexdigest()
    envelope = {
        "sample_rate_hz": first.sample_rate_hz,
        "quantity": first.quantity,
        "unit": first.unit,
        "speed_rpm": _range([r.speed_rpm for r in recs]),
        "torque_nm": _range([r.torque_nm for r in recs]),
    }
    info = {"source": "recordings", "recordings": recordings, **options, "label_mapping": dict(LABEL_STATES)}
    info["envelope"] = envelope
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    save_model(model, out / "model.skops")
    json_path, _ = write_model_card(model, metrics, out, training_spec_hash=spec_hash, dataset_info=info)
    # The envelope also at the top of the card, where the service reads it (service.models.envelope).
    card = json.loads(json_path.read_text(encoding="utf-8"))
    card["envelope"] = envelope
    json_path.write_text(json.dumps(card, indent=2, sort_keys=True) + "\n", encoding="utf-8")
    service_info = {
        "source": "recordings",
        "feature_set": features,
        "teeth_pinion": teeth if features == "all" else None,
        "channel": first.channel,
        "window_s": float(window_s),
        "recordings": [r.name for r in recs],
    }
    (out / SERVICE_FILE).write_bytes(orjson.dumps(service_info, option=orjson.OPT_INDENT_2))
    return card


def run_recordings_training(job, ctx, settings, registry) -> dict[str, Any]:
    """The work of a ``training`` job whose spec has ``recording_ids`` (recordings of the service's catalog):
    :func:`train_from_recordings` into a temporary folder of the registry, then the model joins the registry (and
    becomes active if the spec says ``activate``). The temporary folder is removed whatever happens."""
    from service.jobs.kinds import finish_training, sweep_training_folders
    from service.recording import recording_path

    spec = job.spec
    paths = [recording_path(settings.recordings_dir, rid) for rid in spec["recording_ids"]]
    ctx.progress(0, 1)
    ctx.check()
    with contextlib.suppress(Exception):
        sweep_training_folders(registry.dir, ctx.store)
    model_id = spec.get("model_id") or f"m-{job.id}"

    def make(folder: Path) -> dict:
        return train_from_recordings(
            paths,
            folder,
            channel=spec.get("channel"),
            window_s=float(spec.get("window_s", 1.0)),
            features=spec.get("features", "time"),
            estimator=spec.get("estimator", "logistic"),
            shaft_hz=spec.get("shaft_hz"),
            teeth=spec.get("teeth"),
            seed=int(spec.get("seed", 0)),
        )

    result = finish_training(registry, model_id, registry.build(model_id, job.id, make, check=ctx.check), spec, ctx)
    return {**result, "recordings": len(paths)}
