"""Request and response models of the API, and the media types of recordings.

What two routes share lives here, so that no route imports another; so do the diagnosis models, which the
service's clients know best (the diagnose route itself only parses, delegates and answers).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Annotated, Any, Literal
from urllib.parse import urlencode

from fastapi import Query, Request, Response
from fastapi.exceptions import RequestValidationError
from pydantic import BaseModel, Field, ValidationError

from service.jobs.store import DEFAULT_PAGE, MAX_PAGE

__all__ = [
    "BINARY",
    "DiagnoseRequest",
    "DiagnoseResponse",
    "MCAP_MEDIA",
    "MCAP_TYPES",
    "SPEC_EXAMPLE",
    "FileOut",
    "JobOut",
    "DEFAULT_PAGE",
    "PAGE_HEADERS_DOC",
    "PageLimit",
    "PageOffset",
    "body_model",
    "job_page",
    "page_headers",
    "content_type",
    "wants_mcap",
]

#: The media type the service answers recordings with; it accepts both of :data:`MCAP_TYPES`.
MCAP_MEDIA = "application/x-mcap"
MCAP_TYPES = ("application/x-mcap", "application/mcap")
#: OpenAPI schema of a binary body.
BINARY = {"type": "string", "format": "binary"}

SPEC_EXAMPLE = {
    "name": "demo",
    "n_signals": 40,
    "states": {"normal": 1, "cracked": 1, "worn": 1, "compound": 1},
    "crack_length_mm": [0.5, 3.0],
    "crack_angle_deg": [30, 60],
    "wear_cycles": [1e6, 1e8],
    "speed_rpm": [400, 600],
    "torque_nm": [50, 90],
    "snr_db": [None, 30, 20],
    "duration_s": 1.0,
    "sample_rate_hz": 20000,
    "seed": 0,
    "shard_size": 10,
}


class JobOut(BaseModel):
    """A job and its progress."""

    id: str
    kind: str = Field(description="dataset or training")
    state: str = Field(description="queued, running, succeeded, failed, cancelled or interrupted")
    progress: float = Field(description="Fraction done, 0..1")
    done: int = Field(description="Units done (signals, for a dataset job)")
    total: int
    counts: dict[str, Any] = Field(description="Signals per state so far")
    errors: list[str]
    result: dict[str, Any]
    spec: dict[str, Any]
    created_ns: int
    updated_ns: int
    started_ns: int | None
    finished_ns: int | None
    cancel_requested: bool
    attempts: int = Field(description="Starts of the job: 1, plus one per resume after a restart")

    model_config = {
        "json_schema_extra": {
            "examples": [
                {
                    "id": "d20250101T120000-3f9a1c",
                    "kind": "dataset",
                    "state": "running",
                    "progress": 0.5,
                    "done": 20,
                    "total": 40,
                    "counts": {"normal": 5, "cracked": 5, "worn": 5, "compound": 5},
                    "errors": [],
                    "result": {},
                    "spec": SPEC_EXAMPLE,
                    "created_ns": 1735732800000000000,
                    "updated_ns": 1735732805000000000,
                    "started_ns": 1735732800100000000,
                    "finished_ns": None,
                    "cancel_requested": False,
                    "attempts": 1,
                }
            ]
        }
    }


class FileOut(BaseModel):
    name: str = Field(description="Path relative to the job folder, e.g. shards/shard-00000.mcap")
    bytes: int


class DiagnoseRequest(BaseModel):
    """A signal to diagnose, as JSON."""

    samples: list[float] = Field(description="Samples of one channel, in time order", min_length=1)
    sample_rate_hz: float = Field(gt=0, description="Sampling rate (Hz)")
    speed_rpm: float = Field(gt=0, description="Pinion speed (r/min), constant over the signal")
    torque_nm: float | None = Field(None, description="Pinion torque (N m), logged with the request")
    quantity: str = Field("displacement", description="Measured quantity: displacement or acceleration")
    unit: str | None = Field(None, description="Unit of the samples (default the SI unit of the quantity)")

    model_config = {
        "json_schema_extra": {
            "examples": [
                {
                    "samples": [2.61e-6, 2.64e-6, 2.70e-6, 2.66e-6],
                    "sample_rate_hz": 20000,
                    "speed_rpm": 500,
                    "torque_nm": 70,
                    "quantity": "displacement",
                    "unit": "m",
                }
            ]
        }
    }


class FeatureValue(BaseModel):
    value: float
    unit: str


class Severity(BaseModel):
    crack_length_m: float | None = Field(description="Estimated crack length (m); null unless cracked/compound")
    wear_cycles_log10: float | None = Field(description="Estimated log10 wear cycles; null unless worn/compound")


class SignalInfo(BaseModel):
    n_samples: int
    duration_s: float
    revolutions: float = Field(description="Pinion revolutions in the signal")
    quantity: str
    unit: str = Field(description="SI unit the features were computed in")


class DiagnoseResponse(BaseModel):
    state: str = Field(description="normal, cracked, worn, compound, or unknown when out of distribution")
    predicted_state: str = Field(description="Most probable state, even when the input is out of distribution")
    probabilities: dict[str, float] = Field(description="Calibrated probability of each state")
    severity: Severity
    ood: bool = Field(description="True if the signal is outside the model's envelope or unlike its training data")
    ood_score: float
    ood_threshold: float
    ood_reason: str | None = Field(
        None,
        description="Why the answer is unknown: the input outside the trained envelope with its value and range "
        "(e.g. 'speed_rpm 1000 outside the trained 350–650 r/min'), or the feature distance above its threshold",
    )
    model_version: str = Field(description="Id of the model that made the diagnosis")
    features: dict[str, FeatureValue] = Field(description="Condition features with their units")
    signal: SignalInfo
    recording_id: str | None = Field(
        description="Request log (GET /v1/recordings/{id}) with this request and answer; null if not logged"
    )
    logged: Literal["durable", "queued", "not_logged"] = Field(
        description="The request-log entry: `durable` (written and fsync'd before this answer, GEARCM_LOG_SYNC), "
        "`queued` (handed to the log writer; lost if the process dies in the next milliseconds) or "
        "`not_logged` (recording_id is null)"
    )
    channel: str | None = Field(None, description="Channel diagnosed, for MCAP uploads")

    model_config = {
        "json_schema_extra": {
            "examples": [
                {
                    "state": "cracked",
                    "predicted_state": "cracked",
                    "probabilities": {"normal": 0.02, "cracked": 0.95, "worn": 0.01, "compound": 0.02},
                    "severity": {"crack_length_m": 0.0021, "wear_cycles_log10": None},
                    "ood": False,
                    "ood_score": 2.1,
                    "ood_threshold": 5.7,
                    "model_version": "default-s0",
                    "features": {
                        "rms": {"value": 2.65e-6, "unit": "m"},
                        "kurtosis": {"value": 3.2, "unit": "1"},
                    },
                    "signal": {
                        "n_samples": 20000,
                        "duration_s": 1.0,
                        "revolutions": 8.33,
                        "quantity": "displacement",
                        "unit": "m",
                    },
                    "recording_id": "requests-20250101T120000Z-p7-0001",
                    "logged": "queued",
                }
            ]
        }
    }


def content_type(request: Request) -> str:
    """The request's media type, lower case, without parameters ("" if none)."""
    return request.headers.get("content-type", "").split(";", 1)[0].strip().lower()


def wants_mcap(request: Request, fmt: str | None) -> bool:
    """Whether to answer with MCAP: ``?format=`` if given, else the Accept header."""
    if fmt is not None:
        return fmt == "mcap"
    accept = request.headers.get("accept", "")
    return any(t in accept for t in MCAP_TYPES)


def body_model(model: type[BaseModel], body: bytes) -> Any:
    """Parse a JSON body read by hand into ``model``, with FastAPI's 422 (``loc`` starting with ``body``)."""
    try:
        return model.model_validate_json(body)
    except ValidationError as exc:
        raise RequestValidationError(
            [{**e, "loc": ("body", *e.get("loc", ()))} for e in exc.errors(include_input=False)]
        ) from None


# -- pages of a job listing (GET /v1/datasets, GET /v1/models/jobs) -----------------------------------------

#: OpenAPI ``headers`` of a listing's 200 answer.
PAGE_HEADERS_DOC = {
    "X-Total-Count": {
        "description": "Number of jobs in the whole listing (the body holds at most `limit` of them)",
        "schema": {"type": "integer", "minimum": 0},
    },
    "Link": {
        "description": 'RFC 8288 links to the neighbouring pages: rel="next", "prev", "first", "last" '
        "(only those that exist)",
        "schema": {"type": "string"},
    },
}


def page_headers(
    path: str, total: int, limit: int, offset: int, query: Mapping[str, str | None] | None = None
) -> dict[str, str]:
    """``X-Total-Count`` and ``Link`` (RFC 8288: next, prev, first, last) of the page ``offset, limit``;
    ``query``: filters every link keeps (e.g. the time range of a history; None values are left out)."""
    kept = "".join(f"{urlencode({k: v}, safe=':')}&" for k, v in (query or {}).items() if v is not None)

    def link(rel: str, at: int) -> str:
        return f'<{path}?{kept}limit={limit}&offset={at}>; rel="{rel}"'

    links = []
    if offset + limit < total:
        links.append(link("next", offset + limit))
    if offset > 0:
        links.append(link("prev", max(0, offset - limit)))
    links.append(link("first", 0))
    links.append(link("last", max(0, (total - 1) // limit * limit)))
    return {"X-Total-Count": str(total), "Link": ", ".join(links)}


#: The ``limit`` and ``offset`` query parameters of a job listing.
PageLimit = Annotated[int, Query(ge=1, le=MAX_PAGE, description="Jobs per page")]
PageOffset = Annotated[int, Query(ge=0, le=10**12, description="Jobs to skip (newest first)")]


def job_page(jobs: Any, kind: str, request: Request, response: Response, limit: int, offset: int) -> list[JobOut]:
    """One page of the jobs of ``kind``, newest first, with ``X-Total-Count`` and ``Link`` set on ``response``."""
    response.headers.update(page_headers(request.url.path, jobs.count(kind), limit, offset))
    return [JobOut(**j.to_dict()) for j in jobs.list(kind, limit=limit, offset=offset)]
