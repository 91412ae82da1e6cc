"""The work of the job kinds: ``dataset`` (generate into ``datasets/<id>/``), ``training`` and
``commissioning`` (an asset's dataset, baseline and model: :mod:`service.assets.commission`).

The runner (:mod:`service.jobs.runner`) knows nothing of datasets or models; these functions are what it runs.

A dataset job's shards run in worker processes (local pool or Dask) that cannot see the job store. While the
job runs, a watcher thread of the process running it turns a cancel (from any worker process of the service,
through the store) or the shutdown of the service into the stop marker of the job folder
(:func:`service.datasets.generate.request_stop`), which the workers check before every signal.
"""

from __future__ import annotations

import contextlib
import logging
import os
import shutil
import threading
from pathlib import Path
from typing import Any

from service.datasets.executor import SharedExecutor
from service.exceptions import Conflict
from service.models.default import write_service_info
from service.models.registry import STAGING_PREFIX

from .runner import JobContext, Runner
from .store import ACTIVE, Job

__all__ = [
    "dataset_runner",
    "training_runner",
    "commissioning_runner",
    "finish_training",
    "TRAINING_PREFIX",
    "sweep_training_folders",
]

log = logging.getLogger("gearcm.jobs")

#: Prefix of the folder a training job writes its model to before it moves into the registry.
TRAINING_PREFIX = STAGING_PREFIX
#: Seconds between two looks of the watcher at the job store.
_WATCH_S = 0.25


def _progress_executor(inner, ctx: JobContext, spec, total: int | None = None):
    """Wrap an executor so that every finished shard updates the job's progress and checks for a cancel.
    ``total``: the job's progress total when it does more than generate (default the spec's signals)."""
    from service.datasets import STATES, Executor, signal_parameters

    class _Progress(Executor):
        workers = property(lambda self: inner.workers)
        description = property(lambda self: inner.description)

        def map_unordered(self, fn, items):
            items = list(items)
            todo = {int(item[2]) for item in items}
            counts = dict.fromkeys(STATES, 0)
            done = 0
            for shard in range(spec.n_shards):
                if shard not in todo:  # resumed: its signals are already on disk
                    for i in spec.shard_range(shard):
                        counts[signal_parameters(spec, i).state] += 1
                        done += 1
            ctx.progress(done, spec.n_signals if total is None else total, counts)
            ctx.check()
            for result in inner.map_unordered(fn, items):
                done += int(result["n_signals"])
                for state, n in result["counts"].items():
                    counts[state] = counts.get(state, 0) + int(n)
                ctx.progress(done, counts=counts)
                yield result
                ctx.check()

    return _Progress()


class _StopWatcher:
    """While a dataset job runs: write the stop marker of its folder as soon as the store says it is cancelled
    or the service is stopping."""

    def __init__(self, ctx: JobContext, out_dir: Path):
        self.ctx, self.out_dir = ctx, out_dir
        self.done = threading.Event()
        self.thread = threading.Thread(target=self._watch, name=f"stop-watch-{ctx.job.id}", daemon=True)

    def _watch(self) -> None:
        from service.datasets.generate import request_stop

        while not self.done.is_set():
            reason = None
            if self.ctx.stopping.is_set():
                reason = "shutdown"
            else:
                with contextlib.suppress(Exception):  # a busy store: look again next time
                    if self.ctx.store.cancel_requested(self.ctx.job.id):
                        reason = "cancel"
            if reason is not None:
                try:
                    written = request_stop(self.out_dir, reason)
                except OSError as exc:  # e.g. a full volume: the check between shards still stops the job
                    log.warning("job %s: cannot write the stop marker: %s", self.ctx.job.id, exc)
                    return
                if written:
                    log.info("job %s: stop marker written (%s)", self.ctx.job.id, reason)
                    return
            self.ctx.stopping.wait(_WATCH_S)

    def __enter__(self) -> _StopWatcher:
        self.thread.start()
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        self.done.set()
        if exc_type is not None:  # the job ends early (cancel, shutdown, a failed shard): stop the shards in flight
            from service.datasets.generate import request_stop

            with contextlib.suppress(OSError):
                request_stop(self.out_dir, f"the job ended: {exc_type.__name__}")


def _generate(spec, out_dir: Path, ctx: JobContext, executor: SharedExecutor, settings, total: int | None = None):
    """Generate (or resume) a dataset into ``out_dir`` for a running job: progress per shard, and a cancel or a
    shutdown stops the shards through the folder's stop marker. Returns the manifest."""
    from service.datasets import generate
    from service.datasets.generate import clear_stop

    ctx.check()
    clear_stop(out_dir)  # left by an earlier run; a cancel from now on writes it again
    with _StopWatcher(ctx, out_dir):
        try:
            return generate(
                spec,
                out_dir,
                executor=_progress_executor(executor.get(), ctx, spec, total),
                progress=False,
                limits=settings,
            )
        except Exception:
            ctx.check()  # a shard stopped by the marker (or a pool killed at shutdown): cancel / stop
            raise


def dataset_runner(datasets_dir: str | os.PathLike, executor: SharedExecutor, settings: Any = None) -> Runner:
    """The work of a ``dataset`` job: :func:`service.datasets.generate` into ``datasets/<job id>/``, with the
    size and free-space limits of ``settings`` (default: the ``GEARCM_*`` environment)."""
    datasets_dir = Path(datasets_dir)
    for trash in datasets_dir.glob(".deleting-*"):  # a deletion cut short by a crash
        shutil.rmtree(trash, ignore_errors=True)

    def run(job: Job, ctx: JobContext) -> dict:
        from service.datasets import DatasetSpec

        spec = DatasetSpec.from_dict(job.spec)
        manifest = _generate(spec, datasets_dir / job.id, ctx, executor, settings)
        ctx.progress(spec.n_signals, spec.n_signals, manifest["counts"])
        return {
            "n_signals": manifest["n_signals"],
            "n_shards": manifest["n_shards"],
            "counts": manifest["counts"],
            "quantity": manifest["quantity"],
            "files": ["manifest.json", "features.parquet", "spec.json", "timing.json"]
            + [s["file"] for s in manifest["shards"]],
        }

    return run


def sweep_training_folders(models_dir: str | os.PathLike, store) -> list[str]:
    """Remove the ``.training-<job id>`` folders of training jobs that are no longer active (left by a failure
    or a crash); returns the names removed. The default model's folder is left to its own lock."""
    removed = []
    for folder in Path(models_dir).glob(f"{TRAINING_PREFIX}*"):
        job_id = folder.name[len(TRAINING_PREFIX) :]
        if not job_id.startswith(("t", "c")):  # not a training or commissioning job's (e.g. the default model's)
            continue
        try:
            active = store.get(job_id).state in ACTIVE
        except Exception:
            active = False
        if not active:
            shutil.rmtree(folder, ignore_errors=True)
            removed.append(folder.name)
    return removed


def training_runner(settings, registry) -> Runner:
    """The work of a ``training`` job: :func:`service.models.training.train` on a finished dataset job's folder, then
    the model goes into the registry (and becomes active if the spec says ``activate``). Its temporary folder is
    removed whatever happens."""

    def run(job: Job, ctx: JobContext) -> dict:
        from service.models.training import train

        spec = job.spec
        if "recording_ids" in spec:  # a model of labelled recordings (POST /v1/models with recording_ids)
            from service.models.recordings import run_recordings_training

            return run_recordings_training(job, ctx, settings, registry)
        dataset_id = spec["dataset_id"]
        dataset = ctx.store.get(dataset_id, "dataset")
        if dataset.state != "succeeded":
            raise Conflict(f"dataset job {dataset_id} is {dataset.state}; a model trains on a succeeded one")
        if dataset.result.get("deleted_ns"):
            raise Conflict(f"the files of dataset job {dataset_id} were deleted")
        ctx.progress(0, 1)
        ctx.check()
        with contextlib.suppress(Exception):
            sweep_training_folders(registry.dir, ctx.store)
        model_id = spec.get("model_id") or f"m-{job.id}"

        def make(folder: Path) -> dict:
            card = train(
                settings.datasets_dir / dataset_id,
                folder,
                features=spec.get("features", "all"),
                seed=int(spec.get("seed", 0)),
            )
            write_service_info(folder, dataset.spec, dataset_id)
            return card

        return finish_training(registry, model_id, registry.build(model_id, job.id, make, check=ctx.check), spec, ctx)

    return run


def finish_training(registry, model_id: str, card: dict, spec: dict, ctx: JobContext) -> dict:
    """The end of a training job, whatever it trained on: activate the new model if the spec says so, report
    the job done, and return its result (the model id, its held-out accuracy and macro-F1, whether active)."""
    if spec.get("activate"):
        registry.activate(model_id)
    ctx.progress(1, 1)
    m = card.get("metrics_held_out", {})
    return {
        "model_id": model_id,
        "accuracy": m.get("accuracy"),
        "macro_f1": m.get("macro_f1"),
        "activated": bool(spec.get("activate")),
    }


def commissioning_runner(settings, registry, executor: SharedExecutor, assets, recording_paths=None) -> Runner:
    """The work of a ``commissioning`` job: :func:`service.assets.commission.run_commissioning`, its dataset
    generated like a dataset job's (same executor, progress and cancel)."""

    def run(job: Job, ctx: JobContext) -> dict:
        from service.assets.commission import run_commissioning

        total = job.total or None

        def generate_dataset(spec, out_dir: Path) -> dict:
            return _generate(spec, out_dir, ctx, executor, settings, total)

        with contextlib.suppress(Exception):
            sweep_training_folders(registry.dir, ctx.store)
        return run_commissioning(
            job,
            ctx,
            generate_dataset=generate_dataset,
            settings=settings,
            registry=registry,
            assets=assets,
            recording_paths=recording_paths,
        )

    return run
