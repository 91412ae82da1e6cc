"""What the routes that take a signal share: the query parameters of a raw body, MCAP uploads, the log wait.

``POST /v1/diagnose`` and ``POST /v1/assets/{id}/records`` take a signal in the same three forms (raw
little-endian samples with their parameters in the query, JSON, an MCAP recording). Their query parameters are
declared once here as a table (type, JSON-schema extras, description) and parsed without pydantic: on the raw
fast path FastAPI's per-parameter validation would cost about as much as computing the features. A bad value
is a 422 whose ``loc`` is ``("query", name)``, as FastAPI would answer.
"""

from __future__ import annotations

import asyncio
import io
from collections.abc import Callable, Mapping
from typing import Any

from fastapi import Request
from fastapi.concurrency import run_in_threadpool
from fastapi.exceptions import RequestValidationError
from starlette.exceptions import HTTPException

from service.api.uploads import form_file
from service.diagnosis import SignalInput, recorded_signal
from service.diagnosis.signal import (
    SAMPLE_RATE_HZ,
    SPEED_RPM,
    TORQUE_NM,
    checked_sample_rate,
    checked_speed,
    checked_torque,
)
from service.exceptions import InvalidInput

__all__ = [
    "QuerySpec",
    "SIGNAL_QUERY",
    "NUMBER_PARSERS",
    "bad_query",
    "query_doc",
    "parse_query",
    "unsupported_type",
    "mcap_signal",
    "wait_logged",
]

#: name -> (JSON type, JSON-schema extras, description) of each query parameter of a route.
QuerySpec = dict[str, tuple[str, dict[str, Any], str]]

#: The query parameters of a signal, as ``POST /v1/diagnose`` documents them (a route may reword them).
SIGNAL_QUERY: QuerySpec = {
    "sample_rate_hz": (
        "number",
        {"minimum": SAMPLE_RATE_HZ[0], "maximum": SAMPLE_RATE_HZ[1]},
        "Sampling rate (Hz); raw bodies",
    ),
    "speed_rpm": (
        "number",
        {"exclusiveMinimum": SPEED_RPM[0], "maximum": SPEED_RPM[1]},
        "Pinion speed (r/min); raw bodies; overrides an MCAP's",
    ),
    "torque_nm": (
        "number",
        {"minimum": -TORQUE_NM, "maximum": TORQUE_NM},
        "Pinion torque (N m), logged with the request",
    ),
    "dtype": (
        "string",
        {"enum": ["float32", "float64"], "default": "float32"},
        "Raw sample type (little-endian)",
    ),
    "quantity": ("string", {}, "displacement or acceleration (raw bodies; default displacement)"),
    "unit": ("string", {}, "Unit of the samples, e.g. m, um, m/s^2, g (default the SI unit of the quantity)"),
    "channel": ("string", {}, "Channel of an MCAP upload (default: the first of the model's quantity)"),
}

#: The one validated path (service.diagnosis.signal) for each number of a signal's query.
NUMBER_PARSERS: dict[str, Callable[[Any], Any]] = {
    "sample_rate_hz": checked_sample_rate,
    "speed_rpm": checked_speed,
    "torque_nm": checked_torque,
}


def bad_query(name: str, msg: str, kind: str = "value_error") -> RequestValidationError:
    """A 422 for the query parameter ``name``, shaped like FastAPI's own."""
    return RequestValidationError([{"loc": ("query", name), "msg": msg, "type": kind}])


def query_doc(spec: QuerySpec) -> list[dict[str, Any]]:
    """The OpenAPI ``parameters`` of a query table."""
    return [
        {"name": k, "in": "query", "required": False, "description": d, "schema": {"type": t, **extra}}
        for k, (t, extra, d) in spec.items()
    ]


def parse_query(request: Request, spec: QuerySpec, parsers: Mapping[str, Callable[[Any], Any]]) -> dict[str, Any]:
    """The query parameters of ``spec``: parsed by ``parsers`` where it has one (an InvalidInput becomes a 422
    naming the parameter), checked against an ``enum``, else the text; the default (or None) when absent."""
    raw = request.query_params
    out: dict[str, Any] = {}
    for name, (_, extra, _) in spec.items():
        value = raw.get(name)
        if value is None:
            out[name] = extra.get("default")
        elif name in parsers:
            try:
                out[name] = parsers[name](value)
            except InvalidInput as e:
                raise bad_query(name, str(e)) from None
        elif "enum" in extra and value not in extra["enum"]:
            raise bad_query(name, f"Input should be {' or '.join(map(repr, extra['enum']))}", "literal_error")
        else:
            out[name] = value
    return out


def unsupported_type(ctype: str) -> HTTPException:
    """The 415 of a signal route for a body that is none of its forms."""
    return HTTPException(
        415,
        f"unsupported content type {ctype or '(none)'!r}: send application/octet-stream, application/json, "
        "application/x-mcap or multipart/form-data",
    )


async def mcap_signal(
    request: Request,
    ctype: str,
    *,
    max_samples: int,
    quantity: str | None,
    channel: str | None,
    speed_rpm: float | None,
    torque_nm: float | None,
) -> SignalInput:
    """The signal of an MCAP upload (raw body or multipart), read in a worker thread; the caller holds the
    decoding slot (:func:`service.api.limits.heavy`)."""
    stream = (await form_file(request)).file if ctype == "multipart/form-data" else io.BytesIO(await request.body())
    return await run_in_threadpool(
        recorded_signal,
        stream,
        max_samples=max_samples,
        quantity=quantity,
        channel=channel,
        speed_rpm=speed_rpm,
        torque_nm=torque_nm,
    )


async def wait_logged(entry, timeout_s: float) -> str:
    """``durable``, ``queued`` or ``not_logged``: what became of a request-log entry handed to the writer.

    An entry without a ``durable`` future (GEARCM_LOG_SYNC off) is ``queued``; with one, the answer waits for
    the write up to ``timeout_s`` (GEARCM_LOG_SYNC_TIMEOUT_S) and is ``queued`` if it has not finished by then.
    """
    if entry.durable is None:
        return "queued"
    try:
        written = await asyncio.wait_for(asyncio.shield(asyncio.wrap_future(entry.durable)), timeout_s)
    except TimeoutError:
        return "queued"  # still on its way
    return "durable" if written else "not_logged"
