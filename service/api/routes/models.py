"""Models: train one from a finished dataset job or from labelled recordings (a job), list them, choose the active
one, delete one."""

from __future__ import annotations

from typing import Any, Literal

from fastapi import APIRouter, Request, Response
from pydantic import BaseModel, Field, field_validator

from service import storage
from service.api.deps import DiagnoserDep, JobsDep, ModelsDep, SettingsDep
from service.api.errors import PROBLEM_RESPONSES, problem_doc
from service.api.schemas import DEFAULT_PAGE, PAGE_HEADERS_DOC, JobOut, PageLimit, PageOffset, job_page
from service.exceptions import Conflict
from service.models.registry import RESERVED_IDS
from service.recording import recording_path

router = APIRouter(prefix="/v1/models", tags=["models"])

_NOT_FOUND = {404: problem_doc("No such model, job or dataset")}
_CONFLICT = {409: problem_doc("The dataset job has not succeeded, or the job is already finished")}
_TRAIN_CONFLICT = {
    409: problem_doc(
        "The dataset job has not succeeded or its files were deleted, or a model (or a training job) with "
        "this model_id exists"
    )
}


class _NewModel(BaseModel):
    """What every training request has: the new model's id and whether it becomes active."""

    model_id: str | None = Field(
        None,
        pattern=r"^[A-Za-z0-9][A-Za-z0-9_.\-]{0,127}$",
        description="Id of the new model (default m-<job id>)",
    )
    activate: bool = Field(False, description="Make the model active when it is trained")

    @field_validator("model_id")
    @classmethod
    def _not_reserved(cls, value: str | None) -> str | None:
        if value in RESERVED_IDS:
            raise ValueError(f"{value!r} is reserved ({', '.join(sorted(RESERVED_IDS))})")
        return value


class TrainRequest(_NewModel):
    dataset_id: str = Field(description="Id of a succeeded dataset job")
    features: Literal["all", "paper"] = Field("all", description="All features, or the paper's three")
    seed: int = Field(0, ge=0, le=2**31 - 1, description="Seed of the split and the model")

    model_config = {
        "extra": "forbid",
        "json_schema_extra": {"examples": [{"dataset_id": "d20250101T120000-3f9a1c", "activate": True}]},
    }


class RecordingsTrainRequest(_NewModel):
    """Train on labelled recordings of the service (``GET /v1/recordings``), cut into windows of one channel."""

    recording_ids: list[str] = Field(
        min_length=1,
        max_length=1000,
        description="Ids of labelled recordings (gearcm import --label); at least 2 gear states among them",
    )
    channel: str | None = Field(
        None, min_length=1, max_length=200, description="Vibration channel (needed if the recordings have several)"
    )
    window_s: float = Field(1.0, gt=0, le=3600, description="Window length (s), no overlap")
    features: Literal["time", "all"] = Field(
        "time", description="rms, kurtosis, peak_to_peak, crest_factor (no speed or teeth needed), or all features"
    )
    estimator: Literal["logistic", "hgb"] = Field(
        "logistic", description="Logistic regression on the signed log of the features, or gradient-boosted trees"
    )
    shaft_hz: float | None = Field(
        None, gt=0, le=10000, description="features 'all': pinion shaft speed (Hz), if the recordings do not say it"
    )
    teeth: int | None = Field(None, ge=1, le=10000, description="features 'all': pinion teeth")
    seed: int = Field(0, ge=0, le=2**31 - 1, description="Seed of the held-out folds and the model")

    @field_validator("recording_ids")
    @classmethod
    def _distinct(cls, value: list[str]) -> list[str]:
        twice = sorted({v for v in value if value.count(v) > 1})
        if twice:
            raise ValueError(f"recordings named twice: {twice}")
        return value

    model_config = {
        "extra": "forbid",
        "json_schema_extra": {
            "examples": [
                {
                    "recording_ids": ["upload-healthy-load0", "upload-broken-load0"],
                    "channel": "a1",
                    "window_s": 0.5,
                    "activate": True,
                }
            ]
        },
    }


class ModelOut(BaseModel):
    id: str
    active: bool
    created_utc: str | None
    quantity: str | None
    unit: str | None
    classes: list[str] | None
    features: list[str | None]
    accuracy: float | None = Field(description="Held-out accuracy")
    macro_f1: float | None = Field(description="Held-out macro F1")
    training: dict[str, Any] | None = Field(description="The dataset the model was trained on")

    model_config = {
        "json_schema_extra": {
            "examples": [
                {
                    "id": "default-s0",
                    "active": True,
                    "created_utc": "2025-01-01T12:00:00+00:00",
                    "quantity": "displacement",
                    "unit": "m",
                    "classes": ["normal", "cracked", "worn", "compound"],
                    "features": ["rms", "kurtosis"],
                    "accuracy": 0.97,
                    "macro_f1": 0.97,
                    "training": {},
                }
            ]
        }
    }


class ActivateRequest(BaseModel):
    id: str = Field(description="Id of the model to diagnose with")

    model_config = {"extra": "forbid", "json_schema_extra": {"examples": [{"id": "default-s0"}]}}


@router.post(
    "",
    status_code=202,
    summary="Train a model from a finished dataset job or from labelled recordings",
    response_model=JobOut,
    responses={
        **PROBLEM_RESPONSES,
        **_NOT_FOUND,
        **_TRAIN_CONFLICT,
        507: problem_doc("The data volume has less free space than GEARCM_MIN_FREE_BYTES"),
    },
)
def train_model(
    req: TrainRequest | RecordingsTrainRequest,
    jobs: JobsDep,
    models: ModelsDep,
    settings: SettingsDep,
    response: Response,
) -> JobOut:
    """Start a training job; follow it at `GET /v1/models/jobs/{id}`. Its result names the new model.

    The body names either a succeeded dataset job (`dataset_id`) or labelled recordings of the service
    (`recording_ids`: each is checked to exist, 404, and to be finished, 409). A `model_id` already held by a
    model, or by a training job still queued or running, is refused (409), so of several requests for one id
    exactly one is accepted."""
    if isinstance(req, RecordingsTrainRequest):
        for rid in req.recording_ids:
            recording_path(settings.recordings_dir, rid)
    else:
        dataset = jobs.get(req.dataset_id, "dataset")
        if dataset.state != "succeeded":
            raise Conflict(
                f"dataset job {dataset.id} is {dataset.state}; a model trains on a succeeded dataset job"
            )
        if dataset.result.get("deleted_ns"):
            raise Conflict(f"the files of dataset job {dataset.id} were deleted; generate the dataset again")
    if req.model_id is not None and req.model_id in models.ids():
        raise Conflict(f"model {req.model_id} exists already")
    storage.require_free_space(settings.data_dir, settings.min_free_bytes)
    unique = ("model_id", req.model_id) if req.model_id is not None else None
    job = jobs.submit("training", req.model_dump(), total=1, unique=unique)
    response.headers["Location"] = f"/v1/models/jobs/{job.id}"
    return JobOut(**job.to_dict())


@router.get("", summary="List models", response_model=list[ModelOut], responses={**PROBLEM_RESPONSES})
def list_models(models: ModelsDep) -> list[ModelOut]:
    return [ModelOut(**m) for m in models.list()]


@router.get(
    "/active",
    summary="The active model",
    response_model=ModelOut,
    responses={**PROBLEM_RESPONSES, **_NOT_FOUND, 503: problem_doc("No model is ready yet")},
)
def get_active(diagnoser: DiagnoserDep, models: ModelsDep) -> ModelOut:
    loaded = diagnoser.current()
    return ModelOut(**models.summary(loaded.id))


@router.put(
    "/active",
    summary="Choose the model that diagnoses",
    response_model=ModelOut,
    responses={**PROBLEM_RESPONSES, **_NOT_FOUND, 503: problem_doc("The model cannot be loaded")},
)
def set_active(req: ActivateRequest, models: ModelsDep, diagnoser: DiagnoserDep) -> ModelOut:
    """Every worker process switches to it within a second."""
    models.activate(req.id)
    diagnoser.refresh(force=True)
    return ModelOut(**models.summary(req.id))


@router.get(
    "/jobs",
    summary="List training jobs",
    response_model=list[JobOut],
    responses={200: {"description": "A page of the jobs, newest first", "headers": PAGE_HEADERS_DOC},
               **PROBLEM_RESPONSES},
)
def list_jobs(
    jobs: JobsDep, request: Request, response: Response, limit: PageLimit = DEFAULT_PAGE, offset: PageOffset = 0
) -> list[JobOut]:
    """The training jobs, newest first, one page at a time (`X-Total-Count`, `Link` as for `GET /v1/datasets`)."""
    return job_page(jobs, "training", request, response, limit, offset)


@router.get(
    "/jobs/{job_id}",
    summary="State of a training job",
    response_model=JobOut,
    responses={**PROBLEM_RESPONSES, **_NOT_FOUND},
)
def get_job(job_id: str, jobs: JobsDep) -> JobOut:
    return JobOut(**jobs.get(job_id, "training").to_dict())


@router.delete(
    "/jobs/{job_id}",
    status_code=202,
    summary="Cancel a training job",
    response_model=JobOut,
    responses={**PROBLEM_RESPONSES, **_NOT_FOUND, **_CONFLICT},
)
def cancel_job(job_id: str, jobs: JobsDep) -> JobOut:
    return JobOut(**jobs.cancel(job_id, "training").to_dict())


@router.get(
    "/{model_id}",
    summary="A model's card",
    response_model=dict[str, Any],
    responses={**PROBLEM_RESPONSES, **_NOT_FOUND},
)
def get_model(model_id: str, models: ModelsDep) -> dict[str, Any]:
    """The model card: features with units, training data, held-out metrics and confusion matrix."""
    models.path(model_id)
    return {**models.summary(model_id), "card": models.card(model_id)}


@router.delete(
    "/{model_id}",
    status_code=204,
    summary="Delete a model",
    response_class=Response,
    responses={
        204: {"description": "The model is deleted"},
        **PROBLEM_RESPONSES,
        404: problem_doc("No such model"),
        409: problem_doc("The model is the active one"),
    },
)
def delete_model(model_id: str, models: ModelsDep) -> Response:
    """Delete a model's folder. The active model cannot be deleted (409): activate another one first."""
    models.delete(model_id)
    return Response(status_code=204)
