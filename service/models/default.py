"""The default model: trained once, on the first start with no model, from a small seeded synthetic dataset."""

from __future__ import annotations

import fcntl
import logging
import os
import shutil
import time
from pathlib import Path

import orjson

from service.scenarios import DEFAULT_PRESET

__all__ = ["DEFAULT_DATASET", "DEFAULT_MODEL_ID", "ensure_default_model", "write_service_info"]

log = logging.getLogger("gearcm.jobs")


def write_service_info(model_dir: str | os.PathLike, dataset_spec: dict, dataset_id: str) -> None:
    """``service.json`` of a model folder: what the service needs beyond the card (the pinion teeth)."""
    import simcore

    preset = dataset_spec.get("preset", DEFAULT_PRESET)
    teeth = dataset_spec.get("gear", {}).get("teeth_pinion") or simcore.preset(preset).gear.teeth_pinion
    info = {"dataset_id": dataset_id, "preset": preset, "teeth_pinion": teeth}
    Path(model_dir, "service.json").write_bytes(orjson.dumps(info, option=orjson.OPT_INDENT_2))


#: The default model's training data: small, seeded, noisy enough to be useful on measured signals.
DEFAULT_DATASET = {
    "name": "default",
    "n_signals": 600,
    "seed": 0,
    "shard_size": 25,
    "duration_s": 1.0,
    "sample_rate_hz": 20000.0,
    "speed_rpm": [400.0, 600.0],
    "torque_nm": [500.0, 850.0],
    "snr_db": {"values": [None, 40, 30, 20]},
    "channels": ["displacement_y"],
    "quantity": "displacement",
}
DEFAULT_MODEL_ID = "default-s0"


def ensure_default_model(settings, registry, executor, diagnoser=None) -> str | None:
    """If the service holds no model at all, train the default one (about a minute on two cores).

    Only one process does it (an ``flock`` on ``models/.default.lock``); the others wait for it and then find
    the model. A crash midway is resumed on the next start (the dataset keeps its finished shards).
    """
    from service.datasets import DatasetSpec, generate
    from service.models.training import train

    fd = os.open(Path(registry.dir) / ".default.lock", os.O_RDWR | os.O_CREAT, 0o644)
    tmp = Path(registry.dir) / f".training-{DEFAULT_MODEL_ID}"
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
        if registry.ids():
            if registry.active_id() is None:
                registry.activate(registry.ids()[-1])
            return registry.active_id()
        spec = DatasetSpec.from_dict(DEFAULT_DATASET)
        log.warning(
            "no model yet: training the default model %s from a seeded synthetic dataset "
            "(%d signals, seed %d); "
            "POST /v1/diagnose answers 503 until it is ready",
            DEFAULT_MODEL_ID,
            spec.n_signals,
            spec.seed,
        )
        t0 = time.monotonic()
        out = Path(settings.datasets_dir) / DEFAULT_MODEL_ID
        generate(spec, out, executor=executor.get(), progress=False, limits=settings)
        log.info("default dataset ready in %.1f s; fitting the model", time.monotonic() - t0)
        if tmp.exists():  # left by a crash
            shutil.rmtree(tmp, ignore_errors=True)
        card = train(out, tmp, seed=0)
        write_service_info(tmp, spec.to_dict(), DEFAULT_MODEL_ID)
        registry.add_dir(DEFAULT_MODEL_ID, tmp)
        registry.activate(DEFAULT_MODEL_ID)
        m = card.get("metrics_held_out", {})
        log.warning(
            "default model %s ready in %.1f s (held-out accuracy %.3f)",
            DEFAULT_MODEL_ID,
            time.monotonic() - t0,
            m.get("accuracy", float("nan")),
        )
        return DEFAULT_MODEL_ID
    except Exception:
        log.exception("could not train the default model")
        return None
    finally:
        if tmp.exists():  # the model did not reach the registry
            shutil.rmtree(tmp, ignore_errors=True)
        os.close(fd)
        if diagnoser is not None:
            diagnoser.refresh(force=True)
