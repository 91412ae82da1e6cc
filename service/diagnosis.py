"""The diagnosis pipeline of the service: samples → checks → features → model → diagnosis dict.

Also where the service keeps its models: ``models/<id>/`` holds ``model.skops`` and ``model_card.json``
(+ ``.md``); ``models/active.json`` names the model that diagnoses. :class:`Diagnoser` notices a change of
the active model (made by any worker process) within a second and loads the new one.

Units are converted here, at the edge: a request may give displacement in m, mm, um (µm) or nm and
acceleration in m/s^2, mm/s^2 or g; the features are computed in the SI unit the model was trained on.
"""

from __future__ import annotations

import logging
import math
import os
import re
import shutil
import tempfile
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any

import numpy as np
import orjson

from classifier import (
    GearStateModel,
    extract_features,
    feature_units,
    load_model,
    save_model,
    write_model_card,
)
from classifier.exceptions import QuantityMismatch
from service.exceptions import InvalidInput, LimitExceeded, ModelUnavailable, NotFound
from service.recording import ChannelInfo, RecordingReader
from service.recording import schemas as s

__all__ = [
    "UNITS",
    "DTYPES",
    "Diagnosis",
    "LoadedModel",
    "ModelRegistry",
    "Diagnoser",
    "RecordedSignal",
    "samples_from_bytes",
    "check_signal",
    "to_si",
    "operating_point",
    "pick_channel",
    "signal_from_recording",
]

log = logging.getLogger("gearcm.diagnosis")

#: Quantity -> unit -> factor to the SI unit (the first entry).
UNITS: dict[str, dict[str, float]] = {
    "displacement": {"m": 1.0, "mm": 1e-3, "um": 1e-6, "µm": 1e-6, "nm": 1e-9},
    "acceleration": {"m/s^2": 1.0, "m/s2": 1.0, "mm/s^2": 1e-3, "g": 9.80665},
}
#: Raw body dtypes (little-endian).
DTYPES: dict[str, np.dtype] = {"float32": np.dtype("<f4"), "float64": np.dtype("<f8")}
#: Pinion teeth assumed when a model card does not say (the ``paper`` preset).
DEFAULT_TEETH = 55
_MODEL_FILE = "model.skops"
_CARD_FILE = "model_card.json"
_ACTIVE_FILE = "active.json"
#: Written by the service next to the card: the dataset job and the pinion teeth of its gear preset.
_SERVICE_FILE = "service.json"
_ID = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.\-]{0,127}$")


# -- input checks --------------------------------------------------------------------------------------------


def samples_from_bytes(body: bytes, dtype: str) -> np.ndarray:
    """Raw little-endian samples, without a copy (a read-only view of ``body``)."""
    dt = DTYPES.get(str(dtype))
    if dt is None:
        raise InvalidInput(f"dtype must be one of {', '.join(DTYPES)}, got {dtype!r}")
    if len(body) == 0:
        raise InvalidInput("the body is empty: send the samples as raw little-endian bytes")
    if len(body) % dt.itemsize:
        raise InvalidInput(
            f"the body has {len(body)} bytes, not a multiple of {dt.itemsize} "
            f"(the size of one {dtype} sample)"
        )
    return np.frombuffer(body, dtype=dt)


def _positive(name: str, value: float) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise InvalidInput(f"{name} must be a number, got {value!r}") from None
    if not (math.isfinite(v) and v > 0):
        raise InvalidInput(f"{name} must be a finite number > 0, got {value!r}")
    return v


def check_signal(
    x: np.ndarray, sample_rate_hz: float, speed_rpm: float, max_samples: int
) -> tuple[float, float]:
    """Check a signal before analysis; returns ``(sample_rate_hz, speed_rpm)`` as floats.

    Raises LimitExceeded above ``max_samples``; InvalidInput for a bad rate or speed, an empty signal, NaN or
    Inf samples, or fewer samples than one pinion revolution.
    """
    fs = _positive("sample_rate_hz", sample_rate_hz)
    rpm = _positive("speed_rpm", speed_rpm)
    n = int(x.shape[0]) if x.ndim == 1 else -1
    if n < 0:
        raise InvalidInput(f"samples must be a flat list, got shape {x.shape}")
    if n > max_samples:
        raise LimitExceeded(f"the signal has {n} samples; this service accepts at most {max_samples}")
    if n == 0:
        raise InvalidInput("the signal is empty")
    finite = np.isfinite(x)
    if not finite.all():
        bad = ~finite
        n_nan = int(np.isnan(x).sum())
        raise InvalidInput(
            f"the signal has {n_nan} NaN and {int(bad.sum()) - n_nan} Inf samples "
            f"(first at index {int(np.argmax(bad))}); every sample must be finite"
        )
    rev = 60.0 / rpm
    need = fs * rev  # samples per revolution; may overflow to inf for absurd inputs
    if not n >= need - 1e-9 * need:
        raise InvalidInput(
            f"the signal is too short: {n} samples ({n / fs:.4g} s) at {fs:g} Hz, "
            "but one pinion revolution at "
            f"{rpm:g} r/min takes {rev:.4g} s ({need:.6g} samples)"
        )
    return fs, rpm


def to_si(x: np.ndarray, quantity: str, unit: str) -> tuple[np.ndarray, str, str]:
    """Samples in the SI unit of their quantity; returns ``(samples, quantity, si_unit)``."""
    q = str(quantity).strip().lower()
    units = UNITS.get(q)
    if units is None:
        raise InvalidInput(f"quantity must be one of {', '.join(UNITS)}, got {quantity!r}")
    factor = units.get(str(unit).strip())
    if factor is None:
        raise InvalidInput(f"unit of {q} must be one of {', '.join(units)}, got {unit!r}")
    si = next(iter(units))
    return (x if factor == 1.0 else x * factor), q, si


# -- models --------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class LoadedModel:
    """A model ready to diagnose: its id, the fitted model, its card and the pinion teeth it assumes."""

    id: str
    model: GearStateModel
    card: dict
    teeth: int

    @property
    def quantity(self) -> str:
        return self.model.quantity

    @property
    def unit(self) -> str:
        return self.model.unit_


def _check_id(model_id: str) -> str:
    if not isinstance(model_id, str) or not _ID.match(model_id):
        raise NotFound(f"no model {model_id!r}")
    return model_id


class ModelRegistry:
    """The models held by the service, in ``models_dir``."""

    def __init__(self, models_dir: str | os.PathLike):
        self.dir = Path(models_dir)
        self.dir.mkdir(parents=True, exist_ok=True)

    def path(self, model_id: str) -> Path:
        p = self.dir / _check_id(model_id)
        if not (p / _MODEL_FILE).is_file():
            raise NotFound(f"no model {model_id!r}")
        return p

    def ids(self) -> list[str]:
        return sorted(p.name for p in self.dir.iterdir() if (p / _MODEL_FILE).is_file() and _ID.match(p.name))

    def card(self, model_id: str) -> dict:
        try:
            return orjson.loads((self.path(model_id) / _CARD_FILE).read_bytes())
        except (OSError, orjson.JSONDecodeError):
            return {}

    def active_id(self) -> str | None:
        try:
            model_id = orjson.loads((self.dir / _ACTIVE_FILE).read_bytes())["id"]
        except (OSError, orjson.JSONDecodeError, KeyError, TypeError):
            return None
        return model_id if isinstance(model_id, str) and _ID.match(model_id) else None

    def summary(self, model_id: str, active: str | None = None) -> dict[str, Any]:
        card = self.card(model_id)
        metrics = card.get("metrics_held_out") or {}
        return {
            "id": model_id,
            "active": model_id == (self.active_id() if active is None else active),
            "created_utc": card.get("created_utc"),
            "quantity": card.get("quantity"),
            "unit": card.get("unit"),
            "classes": card.get("classes"),
            "features": [f.get("name") for f in card.get("features", [])],
            "accuracy": metrics.get("accuracy"),
            "macro_f1": metrics.get("macro_f1"),
            "training": (card.get("training_data") or {}).get("dataset"),
        }

    def list(self) -> list[dict[str, Any]]:
        active = self.active_id()
        return [self.summary(i, active) for i in self.ids()]

    def load(self, model_id: str) -> LoadedModel:
        path = self.path(model_id)
        model = load_model(path / _MODEL_FILE)
        card = self.card(model_id)
        try:
            teeth = int(orjson.loads((path / _SERVICE_FILE).read_bytes())["teeth_pinion"])
        except (OSError, orjson.JSONDecodeError, KeyError, TypeError, ValueError):
            teeth = DEFAULT_TEETH
        return LoadedModel(model_id, model, card, teeth)

    def activate(self, model_id: str) -> None:
        """Make a model the active one (after checking it loads)."""
        self.load(model_id)
        tmp = self.dir / f".{_ACTIVE_FILE}.{os.getpid()}.tmp"
        tmp.write_bytes(orjson.dumps({"id": model_id, "activated_ns": time.time_ns()}))
        os.replace(tmp, self.dir / _ACTIVE_FILE)
        log.info("model %s is now active", model_id)

    def add(
        self,
        model_id: str,
        model: GearStateModel,
        metrics: dict,
        *,
        training_spec_hash: str,
        dataset_info: dict,
    ) -> Path:
        """Store a fitted model with its card, atomically (a folder renamed into place)."""
        target = self.dir / _check_id(model_id)
        if target.exists():
            raise InvalidInput(f"model {model_id!r} exists already")
        tmp = Path(tempfile.mkdtemp(prefix=f".{model_id}.", dir=self.dir))
        try:
            save_model(model, tmp / _MODEL_FILE)
            write_model_card(
                model, metrics, tmp, training_spec_hash=training_spec_hash, dataset_info=dataset_info
            )
            os.replace(tmp, target)
        except BaseException:
            shutil.rmtree(tmp, ignore_errors=True)
            raise
        return target

    def add_dir(self, model_id: str, folder: str | os.PathLike) -> Path:
        """Move a folder holding ``model.skops`` (and a card) into the registry as ``model_id``."""
        folder = Path(folder)
        if not (folder / _MODEL_FILE).is_file():
            raise InvalidInput(f"{folder} holds no {_MODEL_FILE}")
        target = self.dir / _check_id(model_id)
        if target.exists():
            raise InvalidInput(f"model {model_id!r} exists already")
        os.replace(folder, target)
        return target


# -- diagnosis -----------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Diagnosis:
    """The answer for one signal.

    Attributes
    ----------
    diagnosis : dict
        As :meth:`classifier.GearStateModel.diagnose` returns it, probabilities over all four states, plus
        ``model_version``.
    features, units : dict
        Feature values (in the model's SI unit) and their units.
    n_samples : int
    duration_s : float
    revolutions : float
        Pinion revolutions in the signal.
    quantity, unit : str
        Quantity and SI unit the features were computed in.
    """

    diagnosis: dict
    features: dict
    units: dict
    n_samples: int
    duration_s: float
    revolutions: float
    quantity: str
    unit: str

    def to_dict(self) -> dict[str, Any]:
        d = self.diagnosis
        return {
            "state": d["state"],
            "predicted_state": d["predicted_state"],
            "probabilities": d["probabilities"],
            "severity": d["severity"],
            "ood": d["ood"],
            "ood_score": d["ood_score"],
            "ood_threshold": d["ood_threshold"],
            "model_version": d["model_version"],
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
            "state": d["predicted_state"],
            "reported_state": d["state"],
            "probabilities": d["probabilities"],
            "ood": d["ood"],
            "severity": d["severity"],
            "model_version": d["model_version"],
        }


_STATES = ("normal", "cracked", "worn", "compound")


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

    def diagnose(
        self,
        samples: np.ndarray,
        sample_rate_hz: float,
        speed_rpm: float,
        quantity: str,
        unit: str,
        *,
        model: LoadedModel | None = None,
    ) -> Diagnosis:
        """Check the signal, compute its features and diagnose it.

        Parameters
        ----------
        samples : ndarray, shape (n_samples,)
            float32 or float64 samples in ``unit``.
        sample_rate_hz : float
        speed_rpm : float
            Pinion speed (r/min), constant over the signal.
        quantity, unit : str
            What was measured and in which unit (see :data:`UNITS`).
        model : LoadedModel, optional
            Default: the active model.
        """
        m = model or self.current()
        fs, rpm = check_signal(samples, sample_rate_hz, speed_rpm, self.max_signal_samples)
        x, q, si = to_si(samples, quantity, unit)
        if q != m.quantity:
            raise QuantityMismatch("quantity", m.quantity, q)
        feats = extract_features(x, fs, shaft_hz=rpm / 60.0, teeth=m.teeth)
        feats = {k: float(v) for k, v in feats.items()}
        d = m.model.diagnose(feats, q, unit=si if si == m.unit else None)
        probs = dict.fromkeys(_STATES, 0.0)
        probs.update(d["probabilities"])
        d["probabilities"] = probs
        d["model_version"] = m.id
        n = int(samples.shape[0])
        return Diagnosis(d, feats, feature_units(si), n, n / fs, n / fs * rpm / 60.0, q, si)


# -- signals from recordings ---------------------------------------------------------------------------------


@dataclass(frozen=True)
class RecordedSignal:
    """One channel of a recording, with the operating point found for it."""

    samples: np.ndarray
    sample_rate_hz: float
    channel: str
    quantity: str
    unit: str
    speed_rpm: float | None
    torque_nm: float | None


def operating_point(reader: RecordingReader) -> tuple[float | None, float | None]:
    """The first ``/operating_state`` of a recording, else the speed and torque in its labels or params."""
    for msg in reader.iter_topic(s.TOPIC_OPERATING_STATE):
        return _number(msg.data.get("speed_rpm")), _number(msg.data.get("torque_nm"))
    md = reader.metadata()
    labels = md.get(s.METADATA_LABELS, {})
    params = md.get(s.METADATA_PARAMS, {})
    op = params.get("operating") if isinstance(params.get("operating"), dict) else params
    speed = _number(labels.get("speed_rpm")) or _number(op.get("speed_rpm"))
    torque = _number(labels.get("torque_nm")) or _number(op.get("torque_nm"))
    return speed, torque


def _number(v: Any) -> float | None:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        return None
    return float(v)


def pick_channel(reader: RecordingReader, channel: str | None, quantity: str | None) -> ChannelInfo:
    """The named channel, else the first of the model's quantity, else the first that is not a tachometer."""
    infos = reader.channels()
    if not infos:
        raise InvalidInput(f"{reader.name}: the recording has no vibration channel")
    if channel is not None:
        for info in infos:
            if info.name == channel:
                return info
        raise InvalidInput(
            f"no channel {channel!r} in the recording; channels: {', '.join(i.name for i in infos)}"
        )
    for info in infos:
        if quantity is not None and info.quantity == quantity:
            return info
    return next((i for i in infos if i.quantity != "tachometer"), infos[0])


def signal_from_recording(
    stream: str | os.PathLike | IO[bytes],
    *,
    max_samples: int,
    channel: str | None = None,
    quantity: str | None = None,
) -> RecordedSignal:
    """Read one channel of an MCAP recording (a path or a seekable stream) for diagnosis.

    Raises CorruptRecording or ForeignRecording for a file that is not a readable gearcm recording,
    LimitExceeded if the channel holds more than ``max_samples`` samples.
    """
    with RecordingReader(stream) as reader:
        info = pick_channel(reader, channel, quantity)
        parts, n = [], 0
        for block in reader.iter_blocks(info.name):
            n += block.samples.shape[0]
            if n > max_samples:
                raise LimitExceeded(
                    f"channel {info.name} holds more than {max_samples} samples, "
                    "the most this service diagnoses at "
                    "once; use POST /v1/replay for long recordings"
                )
            parts.append(block.samples)
        speed, torque = operating_point(reader)
    x = np.concatenate(parts) if parts else np.empty(0)
    return RecordedSignal(x, info.sample_rate_hz, info.name, info.quantity, info.unit, speed, torque)
