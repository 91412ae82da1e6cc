"""The models the service holds, and which one is active.

``models/<id>/`` holds ``model.skops``, ``model_card.json`` (+ ``.md``) and ``service.json`` (what the service
needs beyond the card: the pinion teeth of the training gear); ``models/active.json`` names the model that
diagnoses. Any worker process may change it; :class:`~service.diagnosis.Diagnoser` notices within a second.

Activating, adding and deleting a model hold an ``flock`` on ``models/.registry.lock``, so the active model
cannot be deleted by one process while another activates it.
"""

from __future__ import annotations

import contextlib
import fcntl
import logging
import os
import shutil
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TypeVar

import orjson

from classifier import GearStateModel, load_model, save_model, write_model_card
from service.exceptions import Conflict, InvalidInput, NotFound
from service.storage import ID_PATTERN, check_id, remove_tree

from .envelope import Envelope

__all__ = ["DEFAULT_TEETH", "MODEL_FILE", "LoadedModel", "ModelRegistry"]

log = logging.getLogger("gearcm.diagnosis")
T = TypeVar("T")

#: Pinion teeth assumed when a model card does not say (the ``paper`` preset).
DEFAULT_TEETH = 55
MODEL_FILE = "model.skops"
_CARD_FILE = "model_card.json"
_ACTIVE_FILE = "active.json"
#: Written by the service next to the card: the dataset job and the pinion teeth of its gear preset.
_SERVICE_FILE = "service.json"
#: Prefix of the folders where models are made before they join the registry (:meth:`ModelRegistry.build`).
STAGING_PREFIX = ".training-"
#: Longest model id.
_MAX_ID = 128
_LOCK_FILE = ".registry.lock"
#: Ids a model may not have: path segments of the API (``/v1/models/active``, ``/v1/models/jobs``) and files
#: of the models folder.
RESERVED_IDS = frozenset({"active", "jobs", _ACTIVE_FILE})


@dataclass(frozen=True)
class LoadedModel:
    """A model ready to diagnose: its id, the fitted model, its card, the pinion teeth it assumes, and the
    operating envelope it was trained on (:class:`~service.models.envelope.Envelope`)."""

    id: str
    model: GearStateModel
    card: dict
    teeth: int
    envelope: Envelope = field(default_factory=Envelope)

    @property
    def quantity(self) -> str:
        return self.model.quantity

    @property
    def unit(self) -> str:
        return self.model.unit_


def _valid(model_id: str) -> bool:
    return len(model_id) <= _MAX_ID and ID_PATTERN.match(model_id) is not None and ".." not in model_id


def _check_id(model_id: str) -> str:
    return check_id(model_id, "model", max_length=_MAX_ID)


class ModelRegistry:
    """The models held by the service, in ``models_dir``."""

    def __init__(self, models_dir: str | os.PathLike):
        self.dir = Path(models_dir)
        self.dir.mkdir(parents=True, exist_ok=True)
        for trash in self.dir.glob(".deleting-*"):  # a deletion cut short by a crash
            shutil.rmtree(trash, ignore_errors=True)

    @contextlib.contextmanager
    def _locked(self):
        """Hold the registry's lock (across processes) while changing which models exist or which is active."""
        fd = os.open(self.dir / _LOCK_FILE, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX)
            yield
        finally:
            os.close(fd)

    def path(self, model_id: str) -> Path:
        p = self.dir / _check_id(model_id)
        if not (p / MODEL_FILE).is_file():
            raise NotFound(f"no model {model_id!r}")
        return p

    def ids(self) -> list[str]:
        return sorted(p.name for p in self.dir.iterdir() if (p / MODEL_FILE).is_file() and _valid(p.name))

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
        return model_id if isinstance(model_id, str) and _valid(model_id) else None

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
        model = load_model(path / MODEL_FILE)
        card = self.card(model_id)
        try:
            teeth = int(orjson.loads((path / _SERVICE_FILE).read_bytes())["teeth_pinion"])
        except (OSError, orjson.JSONDecodeError, KeyError, TypeError, ValueError):
            teeth = DEFAULT_TEETH
        return LoadedModel(model_id, model, card, teeth, Envelope.from_card(card))

    def activate(self, model_id: str) -> None:
        """Make a model the active one (after checking it loads)."""
        self.load(model_id)
        with self._locked():
            self.path(model_id)  # still there
            tmp = self.dir / f".{_ACTIVE_FILE}.{os.getpid()}.tmp"
            tmp.write_bytes(orjson.dumps({"id": model_id, "activated_ns": time.time_ns()}))
            os.replace(tmp, self.dir / _ACTIVE_FILE)
        log.info("model %s is now active", model_id)

    def delete(self, model_id: str) -> None:
        """Delete a model's folder; Conflict if it is the active model, NotFound if there is none."""
        with self._locked():
            path = self.path(model_id)
            if self.active_id() == model_id:
                raise Conflict(
                    f"model {model_id} is the active model; activate another one (PUT /v1/models/active) "
                    "before deleting it"
                )
            remove_tree(path)
        log.info("model %s deleted", model_id)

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
            save_model(model, tmp / MODEL_FILE)
            write_model_card(
                model, metrics, tmp, training_spec_hash=training_spec_hash, dataset_info=dataset_info
            )
            os.replace(tmp, target)
        except BaseException:
            shutil.rmtree(tmp, ignore_errors=True)
            raise
        return target

    def build(
        self, model_id: str, staging: str, make: Callable[[Path], T], *, check: Callable[[], None] | None = None
    ) -> T:
        """Make a model folder in the staging folder ``.training-<staging>`` of the registry, then move it in as
        ``model_id``.

        ``make(folder)`` writes the model there and returns what the caller wants back (a card); ``check`` runs
        between the two (a job's cancel check). The staging folder is emptied first (left by an earlier
        attempt) and removed whatever happens, so a failed or cancelled job leaves nothing behind.
        """
        tmp = self.dir / f"{STAGING_PREFIX}{staging}"
        if tmp.exists():
            shutil.rmtree(tmp, ignore_errors=True)
        try:
            out = make(tmp)
            if check is not None:
                check()
            self.add_dir(model_id, tmp)
        finally:
            if tmp.exists():  # the model did not move into the registry
                shutil.rmtree(tmp, ignore_errors=True)
        return out

    def add_dir(self, model_id: str, folder: str | os.PathLike) -> Path:
        """Move a folder holding ``model.skops`` (and a card) into the registry as ``model_id``."""
        folder = Path(folder)
        if not (folder / MODEL_FILE).is_file():
            raise InvalidInput(f"{folder} holds no {MODEL_FILE}")
        if model_id in RESERVED_IDS:
            raise InvalidInput(f"model id {model_id!r} is reserved ({', '.join(sorted(RESERVED_IDS))})")
        target = self.dir / _check_id(model_id)
        with self._locked():
            if target.exists():
                raise Conflict(f"model {model_id!r} exists already")
            try:
                os.replace(folder, target)
            except OSError as exc:  # e.g. a folder of that name appeared meanwhile
                raise Conflict(f"model {model_id!r} cannot be stored: {exc.strerror}") from None
        return target
