"""``gearcm serve`` (the REST service under uvicorn) and ``gearcm diagnose FILE`` (one recording, offline)."""

from __future__ import annotations

import argparse
import copy
import io
import ipaddress
import json
import os
from pathlib import Path

from service.exceptions import InputNotFound, InvalidInput

__all__ = ["register", "log_config", "check_exposure", "is_loopback"]


def log_config(level: str = "info") -> dict:
    """uvicorn's logging configuration plus the ``gearcm`` loggers (default model, jobs, request log)."""
    from uvicorn.config import LOGGING_CONFIG

    config = copy.deepcopy(LOGGING_CONFIG)
    config["loggers"]["gearcm"] = {"handlers": ["default"], "level": level.upper(), "propagate": False}
    return config


def is_loopback(host: str) -> bool:
    """Whether ``host`` is a loopback address (127.0.0.0/8, ::1) or ``localhost``; any other name or address,
    0.0.0.0 and :: included, may be reachable from the network."""
    name = host.strip().strip("[]").lower()
    if name == "localhost" or name.endswith(".localhost"):
        return True
    try:
        return ipaddress.ip_address(name).is_loopback
    except ValueError:
        return False


def check_exposure(settings) -> None:
    """InvalidInput (one line) when the service would listen beyond this machine with no API key, unless
    GEARCM_TRUSTED_NETWORK says every client that can reach it is trusted."""
    if settings.api_key is not None or settings.trusted_network or is_loopback(settings.host):
        return
    raise InvalidInput(
        f"refusing to serve on {settings.host}:{settings.port} without an API key: anyone who can reach that "
        "address could use the service. Set GEARCM_API_KEY, bind a loopback address (--host 127.0.0.1), or set "
        "GEARCM_TRUSTED_NETWORK=true if every client that can reach it is trusted"
    )


def _serve(a: argparse.Namespace) -> int:
    import uvicorn

    from service.api.app import check_data_dir
    from service.settings import ENV_PREFIX, load_settings

    # Flags override the environment; the worker processes read their settings from it.
    for flag, var in (("host", "HOST"), ("port", "PORT"), ("workers", "WORKERS"), ("data_dir", "DATA_DIR")):
        value = getattr(a, flag)
        if value is not None:
            os.environ[ENV_PREFIX + var] = str(value)
    settings = load_settings()
    check_exposure(settings)  # before anything binds or is created
    check_data_dir(settings)  # one line naming the directory, not a traceback from the workers
    uvicorn.run(
        "service.api.app:create_app",
        factory=True,
        host=settings.host,
        port=settings.port,
        workers=settings.workers,
        log_config=log_config(a.log_level),
        log_level=a.log_level,
        access_log=a.access_log,
        timeout_graceful_shutdown=30,
        limit_concurrency=settings.max_connections,
        timeout_keep_alive=settings.keep_alive_timeout_s,
    )
    return 0


def load_diagnoser(model: str | None, data_dir: str | None):
    """A :class:`~service.diagnosis.Diagnoser` for the CLI: a model folder (``gearcm train --out``), a model
    id of the service's data directory, or its active model."""
    from service.diagnosis import Diagnoser
    from service.models import DEFAULT_TEETH, LoadedModel, ModelRegistry
    from service.settings import load_settings

    settings = load_settings(**({"data_dir": data_dir} if data_dir else {}))
    if model and Path(model).exists():
        from service.models.training import load_model_dir

        folder = Path(model) if Path(model).is_dir() else Path(model).parent
        teeth = DEFAULT_TEETH
        info = folder / "service.json"
        if info.is_file():
            teeth = int(json.loads(info.read_text()).get("teeth_pinion", 55))
        from service.models.envelope import Envelope

        card_file = folder / "model_card.json"
        card = json.loads(card_file.read_text()) if card_file.is_file() else {}
        loaded = LoadedModel(folder.name, load_model_dir(model), card, teeth, Envelope.from_card(card))
        return Diagnoser(ModelRegistry(settings.models_dir), settings.max_signal_samples).pin(loaded)
    registry = ModelRegistry(settings.models_dir)
    d = Diagnoser(registry, settings.max_signal_samples)
    if model:
        d.pin(registry.load(model))
    elif d.refresh(force=True) is None:
        raise InvalidInput(
            f"no model in {settings.models_dir}: give --model MODEL_DIR (gearcm train) "
            "or start `gearcm serve` once"
        )
    return d


def _diagnose(a: argparse.Namespace) -> int:
    from service.diagnosis import signal_from_recording

    path = Path(a.file)
    if not path.is_file():
        raise InputNotFound(f"{path}: no such file")
    diagnoser = load_diagnoser(a.model, a.data_dir)
    model = diagnoser.current()
    if path.suffix.lower() in (".csv", ".gz"):
        from service.recording import import_csv

        if a.sample_rate_hz is None:
            raise InvalidInput("a CSV needs --sample-rate-hz")
        buf = io.BytesIO()
        import_csv(
            path,
            buf,
            sample_rate_hz=a.sample_rate_hz,
            channels=[a.channel] if a.channel else None,
            quantity=a.quantity or model.quantity,
            unit=a.unit or model.unit,
        )
        buf.seek(0)
        source = buf
    else:
        source = path
    rec = signal_from_recording(
        source, max_samples=diagnoser.max_signal_samples, channel=a.channel, quantity=model.quantity
    )
    speed = a.speed_rpm or rec.speed_rpm
    if speed is None:
        raise InvalidInput(f"{path.name} has no operating state: give --speed-rpm")
    result = diagnoser.diagnose(
        rec.samples,
        rec.sample_rate_hz,
        speed,
        rec.quantity,
        a.unit or rec.unit,
        model=model,
        torque_nm=rec.torque_nm,
    )
    out = result.to_dict()
    out["channel"] = rec.channel
    if a.json:
        print(json.dumps(out, indent=2))
        return 0
    probs = ", ".join(f"{k} {v:.3f}" for k, v in out["probabilities"].items())
    sev = out["severity"]
    print(
        f"{path.name}: channel {rec.channel}, {result.n_samples} samples ({result.duration_s:.3g} s, "
        f"{result.revolutions:.1f} revolutions at {speed:g} r/min)"
    )
    print(f"state: {out['state']} (most probable: {out['predicted_state']}; probabilities {probs})")
    if sev["crack_length_m"] is not None:
        print(f"estimated crack length: {sev['crack_length_m'] * 1e3:.2f} mm")
    if sev["wear_cycles_log10"] is not None:
        print(f"estimated wear: 10^{sev['wear_cycles_log10']:.2f} cycles")
    print(
        f"out of distribution: {'yes' if out['ood'] else 'no'} (score {out['ood_score']:.3g}, threshold "
        f"{out['ood_threshold']:.3g}); model {out['model_version']}"
    )
    return 0


def register(sub) -> None:
    p = sub.add_parser("serve", help="run the REST service (uvicorn; settings from GEARCM_* variables)")
    p.add_argument("--host", help="address to bind (default GEARCM_HOST or 127.0.0.1)")
    p.add_argument("--port", type=int, help="port (default GEARCM_PORT or 8000)")
    p.add_argument("--workers", type=int, help="uvicorn worker processes (default GEARCM_WORKERS or 1)")
    p.add_argument("--data-dir", help="data directory (default GEARCM_DATA_DIR or ./data)")
    p.add_argument("--log-level", default="info", choices=("debug", "info", "warning", "error"))
    p.add_argument(
        "--access-log",
        action="store_true",
        help="log every HTTP request line (off: the MCAP request log already records every diagnosis)",
    )
    p.set_defaults(func=_serve)

    d = sub.add_parser("diagnose", help="diagnose one recording (MCAP, or CSV with --sample-rate-hz)")
    d.add_argument("file", help="a gearcm MCAP recording, or a CSV (one column per channel)")
    d.add_argument("--channel", help="channel to diagnose (default: the first of the model's quantity)")
    d.add_argument("--speed-rpm", type=float, help="pinion speed (r/min); default from the recording")
    d.add_argument("--sample-rate-hz", type=float, help="sampling rate of a CSV (Hz)")
    d.add_argument("--quantity", help="quantity of a CSV's samples (default the model's)")
    d.add_argument("--unit", help="unit of the samples, e.g. m, um, m/s^2, g (default the model's)")
    d.add_argument("--model", help="model folder (gearcm train --out) or model id (default the active model)")
    d.add_argument("--data-dir", help="data directory holding the models (default GEARCM_DATA_DIR or ./data)")
    d.add_argument("--json", action="store_true", help="print the diagnosis as JSON")
    d.set_defaults(func=_diagnose)
