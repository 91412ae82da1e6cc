"""``POST /v1/diagnose``: one signal in (JSON, raw bytes or MCAP), its diagnosis out; logged to MCAP.

The raw-bytes path is the fast one: the body becomes a numpy view without a copy and without pydantic; the
features and the model take a millisecond or two, so they run on the event loop (long signals go to a
thread). An MCAP upload is unpacked under :func:`service.api.limits.heavy`: one of GEARCM_DECODE_SLOTS slots
(taken before the body is read) and one decoding budget.

The answer's ``logged`` says what became of its request-log entry: ``queued`` (handed to the writer thread;
lost if the process dies before it is written, within milliseconds), ``durable`` (GEARCM_LOG_SYNC: written
and fsync'd before the answer) or ``not_logged`` (``recording_id`` null: logging is off, the queue was full,
or the write failed; ``GET /health`` counts and explains).
"""

from __future__ import annotations

import concurrent.futures
import queue
import time
from typing import Any

import numpy as np
import orjson
from fastapi import APIRouter, Request
from fastapi.concurrency import run_in_threadpool
from starlette.responses import Response

from service.api import limits
from service.api.deps import Services, ServicesDep
from service.api.errors import PROBLEM_RESPONSES, problem_doc
from service.api.schemas import BINARY, MCAP_TYPES, DiagnoseRequest, DiagnoseResponse, body_model, content_type
from service.api.signals import (
    NUMBER_PARSERS,
    SIGNAL_QUERY,
    mcap_signal,
    parse_query,
    query_doc,
    unsupported_type,
    wait_logged,
)
from service.diagnosis import DiagnosisReport, SignalInput, raw_signal
from service.diagnosis.signal import default_unit
from service.recording import LogEntry

router = APIRouter(prefix="/v1", tags=["diagnosis"])

#: Signals longer than this are analysed in a worker thread instead of on the event loop.
INLINE_SAMPLES = 200_000


_REQUEST_BODY = {
    "required": True,
    "description": "The signal: JSON, raw little-endian samples (parameters in the query), or an MCAP "
    "recording (raw body or a multipart upload in the field `file`; rate, quantity and operating point come "
    "from the file).",
    "content": {
        "application/json": {"schema": DiagnoseRequest.model_json_schema()},
        "application/octet-stream": {"schema": BINARY},
        "application/x-mcap": {"schema": BINARY},
        "multipart/form-data": {"schema": {"type": "object", "properties": {"file": BINARY}, "required": ["file"]}},
    },
}


_QUERY_DOC = query_doc(SIGNAL_QUERY)


def _query(request: Request) -> dict[str, Any]:
    """The diagnose query parameters (:data:`service.api.signals.SIGNAL_QUERY`), checked like FastAPI would."""
    return parse_query(request, SIGNAL_QUERY, NUMBER_PARSERS)


def _answer(result: DiagnosisReport, recording_id: str | None, logged: str, channel: str | None = None) -> Response:
    body = result.to_dict()
    body["recording_id"] = recording_id
    body["logged"] = logged
    if channel is not None:
        body["channel"] = channel
    return Response(orjson.dumps(body), media_type="application/json")


@router.post(
    "/diagnose",
    summary="Diagnose one signal",
    response_model=None,
    responses={
        200: {"model": DiagnoseResponse, "description": "The diagnosis"},
        **PROBLEM_RESPONSES,
        415: problem_doc("Unsupported content type"),
        503: problem_doc(
            "No model is ready yet (the default model trains on the first start), or every slot for MCAP "
            "uploads is busy (GEARCM_DECODE_SLOTS); see Retry-After"
        ),
    },
    openapi_extra={"requestBody": _REQUEST_BODY, "parameters": _QUERY_DOC},
)
async def diagnose(request: Request, services: ServicesDep) -> Response:
    """Diagnose a signal: state, calibrated probabilities, features with units, severity, OOD flag.

    - `application/octet-stream`: raw little-endian `float32`/`float64` samples; `sample_rate_hz`,
      `speed_rpm`, `dtype`, `quantity` (and `unit`, `torque_nm`) in the query. The fast path.
    - `application/json`: a `DiagnoseRequest`.
    - `application/x-mcap` or `multipart/form-data` (field `file`): a gearcm recording; one channel is
      diagnosed whole (at most the service's signal limit), with the operating point from its
      `/operating_state`.

    Every request and its answer are logged to the MCAP request log; `recording_id` names the log file and
    `logged` says whether the entry is already on disk (`durable`, with GEARCM_LOG_SYNC) or on its way
    (`queued`, the default).
    """
    received_ns = time.time_ns()
    q = _query(request)
    diagnoser = services.diagnoser
    model = diagnoser.current()
    ctype = content_type(request)
    if ctype in MCAP_TYPES or ctype == "multipart/form-data":
        # the slot is taken before the body is read: waiting requests hold no memory
        async with limits.heavy():
            sig = await mcap_signal(
                request,
                ctype,
                max_samples=diagnoser.max_signal_samples,
                quantity=model.quantity,
                channel=q["channel"],
                speed_rpm=q["speed_rpm"],
                torque_nm=q["torque_nm"],
            )
            result = await _diagnose(diagnoser, sig, model)
    else:
        sig = await _signal(request, ctype, q)
        result = await _diagnose(diagnoser, sig, model)
    recording_id, logged = await _log(services, received_ns, sig, result)
    return _answer(result, recording_id, logged, sig.channel)


async def _diagnose(diagnoser, sig: SignalInput, model) -> DiagnosisReport:
    args = (sig.samples, sig.sample_rate_hz, sig.speed_rpm, sig.quantity, sig.unit)
    if sig.samples.shape[0] > INLINE_SAMPLES:
        return await run_in_threadpool(diagnoser.diagnose, *args, model=model, torque_nm=sig.torque_nm)
    return diagnoser.diagnose(*args, model=model, torque_nm=sig.torque_nm)


async def _log(
    services: Services, received_ns: int, sig: SignalInput, result: DiagnosisReport
) -> tuple[str | None, str]:
    """Hand the entry to the request log; ``(recording_id, logged)`` (see the module docstring)."""
    log = services.request_log
    if log is None:
        return None, "not_logged"
    entry = LogEntry(
        received_ns,
        sig.samples,
        float(sig.sample_rate_hz),
        result.quantity,
        sig.unit.strip(),
        float(sig.speed_rpm),
        None if sig.torque_nm is None else float(sig.torque_nm),
        result.features,
        result.units,
        result.log_diagnosis(),
    )
    if log.sync:
        entry.durable = concurrent.futures.Future()
    try:
        recording_id = log.submit_nowait(entry)
    except queue.Full:  # wait for room off the event loop
        recording_id = await run_in_threadpool(log.submit, entry)
    if recording_id is None:
        return None, "not_logged"
    logged = await wait_logged(entry, services.settings.log_sync_timeout_s)
    return (None, logged) if logged == "not_logged" else (recording_id, logged)


async def _signal(request: Request, ctype: str, q: dict[str, Any]) -> SignalInput:
    """The signal of a raw or JSON request (415 for any other content type)."""
    if ctype == "application/octet-stream":
        return raw_signal(
            await request.body(),
            dtype=q["dtype"],
            sample_rate_hz=q["sample_rate_hz"],
            speed_rpm=q["speed_rpm"],
            torque_nm=q["torque_nm"],
            quantity=q["quantity"],
            unit=q["unit"],
        )
    if ctype == "application/json":
        req = body_model(DiagnoseRequest, await request.body())
        x = np.asarray(req.samples, dtype=np.float64)
        unit = req.unit or default_unit(req.quantity)
        return SignalInput(x, req.sample_rate_hz, req.speed_rpm, req.torque_nm, req.quantity, unit)
    raise unsupported_type(ctype)
