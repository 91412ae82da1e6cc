"""What the routes depend on, as ``Annotated`` aliases: settings and the services the lifespan builds."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Annotated

from fastapi import Depends, Request

from service.assets import AssetStore
from service.datasets import SharedExecutor
from service.diagnosis import Diagnoser
from service.jobs import JobRunner
from service.models import ModelRegistry
from service.recording import RequestLog
from service.settings import Settings

__all__ = [
    "Services",
    "SettingsDep",
    "ServicesDep",
    "DiagnoserDep",
    "AssetsDep",
    "JobsDep",
    "ModelsDep",
    "RequestLogDep",
]


@dataclass
class Services:
    """Everything the lifespan opens and closes, held in ``app.state.services``."""

    settings: Settings
    jobs: JobRunner
    models: ModelRegistry
    diagnoser: Diagnoser
    request_log: RequestLog | None
    executor: SharedExecutor | None = None
    assets: AssetStore | None = None


def get_services(request: Request) -> Services:
    return request.app.state.services


def get_assets(request: Request) -> AssetStore:
    return request.app.state.services.assets


def get_settings(request: Request) -> Settings:
    return request.app.state.services.settings


def get_jobs(request: Request) -> JobRunner:
    return request.app.state.services.jobs


def get_models(request: Request) -> ModelRegistry:
    return request.app.state.services.models


def get_diagnoser(request: Request) -> Diagnoser:
    return request.app.state.services.diagnoser


def get_request_log(request: Request) -> RequestLog | None:
    return request.app.state.services.request_log


SettingsDep = Annotated[Settings, Depends(get_settings)]
ServicesDep = Annotated[Services, Depends(get_services)]
DiagnoserDep = Annotated[Diagnoser, Depends(get_diagnoser)]
JobsDep = Annotated[JobRunner, Depends(get_jobs)]
AssetsDep = Annotated[AssetStore, Depends(get_assets)]
ModelsDep = Annotated[ModelRegistry, Depends(get_models)]
RequestLogDep = Annotated[RequestLog | None, Depends(get_request_log)]
