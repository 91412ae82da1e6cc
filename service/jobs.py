"""Dataset and training jobs: a SQLite job store that survives restarts, and the threads that run the jobs.

Job life::

    queued ──► running ──► succeeded
                  │  ├───► failed        (errors say why)
                  │  └───► cancelled     (DELETE; finished shards are kept)
                  └──────► interrupted   (the process died and the job could not be resumed)

The store (``jobs.sqlite3`` in WAL mode) is the only shared state, so any uvicorn worker process can answer
for any job, and a cancel reaches the process running the job through the store. The process running a job
holds an ``flock`` on ``jobs/<id>.lock``; the lock dies with the process, even on ``kill -9``. At start-up
:meth:`JobRunner.recover` looks at every job still ``queued`` or ``running`` whose lock is free: dataset jobs
are resumed (:func:`service.datasets.generate` keeps finished shards and redoes the rest), training jobs are
restarted from scratch (they are deterministic and take seconds), and a job that was already resumed
``MAX_ATTEMPTS`` times is marked ``interrupted``.
"""

from __future__ import annotations

import contextlib
import fcntl
import logging
import os
import secrets
import socket
import sqlite3
import threading
import time
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import orjson

from service.exceptions import Conflict, NotFound

__all__ = [
    "STATES",
    "ACTIVE",
    "TERMINAL",
    "Job",
    "JobStore",
    "JobContext",
    "JobRunner",
    "JobCancelled",
    "JobStopped",
    "MAX_ATTEMPTS",
]

log = logging.getLogger("gearcm.jobs")

STATES = ("queued", "running", "succeeded", "failed", "cancelled", "interrupted")
ACTIVE = frozenset({"queued", "running"})
TERMINAL = frozenset(STATES) - ACTIVE
#: Starts of one job (the first run plus resumes after crashes) before it is marked interrupted.
MAX_ATTEMPTS = 3

_SCHEMA = """
CREATE TABLE IF NOT EXISTS jobs (
    id TEXT PRIMARY KEY,
    kind TEXT NOT NULL,
    state TEXT NOT NULL,
    spec BLOB NOT NULL,
    created_ns INTEGER NOT NULL,
    updated_ns INTEGER NOT NULL,
    started_ns INTEGER,
    finished_ns INTEGER,
    done INTEGER NOT NULL DEFAULT 0,
    total INTEGER NOT NULL DEFAULT 0,
    counts BLOB NOT NULL DEFAULT '{}',
    errors BLOB NOT NULL DEFAULT '[]',
    result BLOB NOT NULL DEFAULT '{}',
    cancel_requested INTEGER NOT NULL DEFAULT 0,
    attempts INTEGER NOT NULL DEFAULT 0
);
CREATE INDEX IF NOT EXISTS jobs_kind_created ON jobs (kind, created_ns);
"""

_JSON_COLUMNS = ("spec", "counts", "errors", "result")


class JobCancelled(Exception):
    """Raised inside a running job when a cancel was requested."""


class JobStopped(Exception):
    """Raised inside a running job when the service shuts down; the job is resumed on the next start."""


@dataclass(frozen=True)
class Job:
    """One row of the store.

    Attributes
    ----------
    id, kind : str
        ``kind`` is ``dataset`` or ``training``.
    state : str
        One of :data:`STATES`.
    spec : dict
        What the job was asked to do.
    created_ns, updated_ns : int
        Wall-clock times (ns since the epoch).
    started_ns, finished_ns : int or None
    done, total : int
        Progress in the job's unit (signals for a dataset job).
    counts : dict
        Per-class counts (a dataset job: signals per state so far).
    errors : list of str
    result : dict
        What the job produced (a dataset job: file counts; a training job: the model id).
    cancel_requested : bool
    attempts : int
        How often the job was started (1 + resumes).
    """

    id: str
    kind: str
    state: str
    spec: dict
    created_ns: int
    updated_ns: int
    started_ns: int | None
    finished_ns: int | None
    done: int
    total: int
    counts: dict
    errors: list
    result: dict
    cancel_requested: bool
    attempts: int

    @property
    def progress(self) -> float:
        return 1.0 if self.state == "succeeded" else (self.done / self.total if self.total else 0.0)

    def to_dict(self) -> dict[str, Any]:
        return {
            "id": self.id,
            "kind": self.kind,
            "state": self.state,
            "progress": self.progress,
            "done": self.done,
            "total": self.total,
            "counts": self.counts,
            "errors": self.errors,
            "result": self.result,
            "spec": self.spec,
            "created_ns": self.created_ns,
            "updated_ns": self.updated_ns,
            "started_ns": self.started_ns,
            "finished_ns": self.finished_ns,
            "cancel_requested": self.cancel_requested,
            "attempts": self.attempts,
        }


class JobStore:
    """The SQLite job table. Every call opens its own short connection, so it is safe across threads and
    processes (SQLite serialises the writers; WAL lets readers run alongside)."""

    def __init__(self, path: str | os.PathLike):
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        with self._connect() as db:
            db.execute("PRAGMA journal_mode=WAL")
            db.executescript(_SCHEMA)

    @contextlib.contextmanager
    def _connect(self) -> Iterator[sqlite3.Connection]:
        db = sqlite3.connect(self.path, timeout=30.0, isolation_level=None)
        db.row_factory = sqlite3.Row
        try:
            db.execute("PRAGMA synchronous=NORMAL")
            yield db
        finally:
            db.close()

    @staticmethod
    def _job(row: sqlite3.Row) -> Job:
        d = dict(row)
        for key in _JSON_COLUMNS:
            d[key] = orjson.loads(d[key])
        d["cancel_requested"] = bool(d["cancel_requested"])
        return Job(**d)

    def create(self, kind: str, spec: dict, *, job_id: str | None = None, total: int = 0) -> Job:
        now = time.time_ns()
        job_id = job_id or new_id(kind)
        with self._connect() as db:
            db.execute(
                "INSERT INTO jobs (id, kind, state, spec, created_ns, updated_ns, total) "
                "VALUES (?,?,?,?,?,?,?)",
                (job_id, kind, "queued", orjson.dumps(spec), now, now, total),
            )
        return self.get(job_id)

    def get(self, job_id: str, kind: str | None = None) -> Job:
        with self._connect() as db:
            row = db.execute("SELECT * FROM jobs WHERE id = ?", (job_id,)).fetchone()
        if row is None or (kind is not None and row["kind"] != kind):
            raise NotFound(f"no {kind or ''} job {job_id!r}".replace("  ", " "))
        return self._job(row)

    def list(
        self, kind: str | None = None, *, limit: int = 100, states: Iterable[str] | None = None
    ) -> list[Job]:
        sql, args = "SELECT * FROM jobs WHERE 1=1", []
        if kind is not None:
            sql += " AND kind = ?"
            args.append(kind)
        if states is not None:
            states = list(states)
            sql += f" AND state IN ({','.join('?' * len(states))})"
            args += states
        sql += " ORDER BY created_ns DESC LIMIT ?"
        args.append(int(limit))
        with self._connect() as db:
            return [self._job(r) for r in db.execute(sql, args).fetchall()]

    def update(self, job_id: str, *, only_if_active: bool = False, **fields: Any) -> bool:
        """Set columns; JSON columns take Python values. Returns False if nothing was updated."""
        if not fields:
            return False
        cols, args = [], []
        for key, value in fields.items():
            if key in _JSON_COLUMNS:
                value = orjson.dumps(value)
            elif key == "cancel_requested":
                value = int(bool(value))
            cols.append(f"{key} = ?")
            args.append(value)
        cols.append("updated_ns = ?")
        args.append(time.time_ns())
        sql = f"UPDATE jobs SET {', '.join(cols)} WHERE id = ?"
        args.append(job_id)
        if only_if_active:
            sql += " AND state IN ('queued', 'running')"
        with self._connect() as db:
            return db.execute(sql, args).rowcount > 0

    def cancel_requested(self, job_id: str) -> bool:
        with self._connect() as db:
            row = db.execute("SELECT cancel_requested FROM jobs WHERE id = ?", (job_id,)).fetchone()
        return bool(row and row[0])


def _is_domain_error(exc: BaseException) -> bool:
    """Errors that name a problem with the job's input (logged without a traceback)."""
    from classifier.exceptions import ClassifierError
    from service.exceptions import ServiceError
    from simcore.exceptions import SimcoreError

    return isinstance(exc, (ServiceError, SimcoreError, ClassifierError))


def new_id(kind: str) -> str:
    """A fresh job id: the kind's initial, the UTC time and random hex, e.g. ``d20250101T120000-3f9a1c``."""
    return f"{kind[:1]}{time.strftime('%Y%m%dT%H%M%S', time.gmtime())}-{secrets.token_hex(3)}"


@dataclass
class JobContext:
    """What a running job sees: its row, progress reporting and cancellation checks."""

    job: Job
    store: JobStore
    stopping: threading.Event
    _last_report: float = field(default=0.0, repr=False)

    def check(self) -> None:
        """Raise JobCancelled or JobStopped if the job should stop now."""
        if self.store.cancel_requested(self.job.id):
            raise JobCancelled(self.job.id)
        if self.stopping.is_set():
            raise JobStopped(self.job.id)

    def progress(self, done: int, total: int | None = None, counts: dict | None = None) -> None:
        fields: dict[str, Any] = {"done": int(done)}
        if total is not None:
            fields["total"] = int(total)
        if counts is not None:
            fields["counts"] = counts
        self.store.update(self.job.id, only_if_active=True, **fields)


#: A job kind's work: ``run(job, context) -> result dict``; ``resumable`` says if a crash resumes it.
Runner = Callable[[Job, JobContext], dict]


class _Lock:
    """An exclusive, non-blocking ``flock`` on a file, released by :meth:`release` or by process death."""

    def __init__(self, path: Path):
        self.path = path
        self.fd: int | None = None

    def acquire(self) -> bool:
        fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            os.close(fd)
            return False
        self.fd = fd
        return True

    def release(self) -> None:
        if self.fd is not None:
            os.close(self.fd)
            self.fd = None


class JobRunner:
    """Runs jobs in threads of this process, with their state in a :class:`JobStore`.

    Parameters
    ----------
    store : JobStore
    lock_dir : path
        Where the per-job lock files live.
    runners : dict
        Kind -> (run function, resumable). ``run(job, context)`` does the work, calls ``context.check()`` and
        ``context.progress(...)`` as it goes, and returns the job's result dict.
    max_parallel : int
        Jobs run at the same time by this process; others wait in ``queued``.
    """

    def __init__(
        self,
        store: JobStore,
        lock_dir: str | os.PathLike,
        runners: dict[str, tuple[Runner, bool]],
        *,
        max_parallel: int = 2,
    ):
        self.store = store
        self.lock_dir = Path(lock_dir)
        self.lock_dir.mkdir(parents=True, exist_ok=True)
        self.runners = runners
        self._slots = threading.BoundedSemaphore(max_parallel)
        self._threads: dict[str, threading.Thread] = {}
        self._guard = threading.Lock()
        self.stopping = threading.Event()

    # -- submitting and controlling -------------------------------------------------------------------------

    def submit(self, kind: str, spec: dict, *, total: int = 0) -> Job:
        """Store a new job and start it."""
        if kind not in self.runners:
            raise ValueError(f"unknown job kind {kind!r}")
        job_id = new_id(kind)
        lock = _Lock(self.lock_dir / f"{job_id}.lock")
        if not lock.acquire():  # pragma: no cover - fresh random id
            raise Conflict(f"job {job_id} is locked")
        job = self.store.create(kind, spec, job_id=job_id, total=total)
        self._start(job, lock)
        return job

    def get(self, job_id: str, kind: str | None = None) -> Job:
        return self.store.get(job_id, kind)

    def list(self, kind: str | None = None, limit: int = 100) -> list[Job]:
        return self.store.list(kind, limit=limit)

    def cancel(self, job_id: str, kind: str | None = None) -> Job:
        """Ask a job to stop. A queued job is cancelled at once; a running one at its next check (a dataset
        job: when the shard in progress finishes); a finished one raises Conflict."""
        job = self.store.get(job_id, kind)
        if job.state in TERMINAL:
            raise Conflict(f"job {job_id} is already {job.state}")
        self.store.update(job_id, only_if_active=True, cancel_requested=True)
        lock = _Lock(self.lock_dir / f"{job_id}.lock")
        if job.state == "queued" and job_id not in self._threads and lock.acquire():
            try:  # nobody runs it: cancel it here
                self.store.update(job_id, only_if_active=True, state="cancelled", finished_ns=time.time_ns())
            finally:
                lock.release()
        return self.store.get(job_id)

    # -- running --------------------------------------------------------------------------------------------

    def _start(self, job: Job, lock: _Lock) -> None:
        thread = threading.Thread(target=self._run, args=(job, lock), name=f"job-{job.id}", daemon=True)
        with self._guard:
            self._threads[job.id] = thread
        thread.start()

    def _run(self, job: Job, lock: _Lock) -> None:
        run, _ = self.runners[job.kind]
        try:
            with self._slots:
                job = self.store.get(job.id)
                if job.state not in ACTIVE:
                    return
                if job.cancel_requested:
                    self._finish(job.id, "cancelled")
                    return
                if self.stopping.is_set():
                    return
                self.store.update(
                    job.id, state="running", started_ns=time.time_ns(), attempts=job.attempts + 1
                )
                job = self.store.get(job.id)
                ctx = JobContext(job, self.store, self.stopping)
                log.info("job %s (%s) started, attempt %d", job.id, job.kind, job.attempts)
                try:
                    result = run(job, ctx)
                except JobCancelled:
                    self._finish(job.id, "cancelled")
                    log.info("job %s cancelled", job.id)
                except JobStopped:
                    self.store.update(job.id, only_if_active=True, state="queued")
                    log.info("job %s stopped by shutdown; it resumes on the next start", job.id)
                except Exception as exc:
                    if _is_domain_error(exc):
                        log.warning("job %s failed: %s", job.id, exc)
                    else:
                        log.exception("job %s failed", job.id)
                    errors = [*self.store.get(job.id).errors, f"{type(exc).__name__}: {exc}"]
                    self._finish(job.id, "failed", errors=errors)
                else:
                    self._finish(job.id, "succeeded", result=result)
                    log.info("job %s succeeded", job.id)
        finally:
            lock.release()
            with self._guard:
                self._threads.pop(job.id, None)

    def _finish(self, job_id: str, state: str, **fields: Any) -> None:
        self.store.update(job_id, only_if_active=True, state=state, finished_ns=time.time_ns(), **fields)

    def recover(self) -> dict[str, list[str]]:
        """Resume or mark interrupted every active job no live process holds. Returns the ids by outcome."""
        out: dict[str, list[str]] = {"resumed": [], "interrupted": [], "cancelled": []}
        for job in self.store.list(states=ACTIVE, limit=10_000):
            lock = _Lock(self.lock_dir / f"{job.id}.lock")
            if job.id in self._threads or not lock.acquire():
                continue  # running here or in another live worker process
            job = self.store.get(job.id)  # re-read under the lock
            if job.state not in ACTIVE:
                lock.release()
                continue
            _, resumable = self.runners.get(job.kind, (None, False))
            note = f"the service stopped while the job was {job.state} (attempt {job.attempts})"
            if job.cancel_requested:
                self._finish(job.id, "cancelled", errors=[*job.errors, note])
                out["cancelled"].append(job.id)
                lock.release()
            elif resumable and job.attempts < MAX_ATTEMPTS:
                if job.state == "running":
                    self.store.update(job.id, state="queued", errors=[*job.errors, note + "; resumed"])
                out["resumed"].append(job.id)
                log.warning("job %s (%s): %s; resuming it", job.id, job.kind, note)
                self._start(self.store.get(job.id), lock)
            else:
                why = "it is not resumable" if not resumable else f"it was started {job.attempts} times"
                self._finish(job.id, "interrupted", errors=[*job.errors, f"{note}; not resumed: {why}"])
                out["interrupted"].append(job.id)
                log.warning("job %s (%s): %s; marked interrupted", job.id, job.kind, note)
                lock.release()
        return out

    def active_count(self) -> int:
        with self._guard:
            return len(self._threads)

    def shutdown(self, timeout_s: float = 30.0) -> None:
        """Ask running jobs to stop at their next check and wait for them (they resume on the next start)."""
        self.stopping.set()
        deadline = time.monotonic() + timeout_s
        with self._guard:
            threads = list(self._threads.values())
        for t in threads:
            t.join(max(0.0, deadline - time.monotonic()))


# -- the two job kinds ---------------------------------------------------------------------------------------


class SharedExecutor:
    """The executor of this process's dataset jobs, created on first use and shared by the jobs.

    A :class:`~service.datasets.DaskExecutor` if a scheduler address is configured, else a
    :class:`~service.datasets.LocalExecutor` whose warm worker processes serve one job after another.
    """

    def __init__(self, scheduler: str | None = None, workers: int | None = None):
        self.scheduler = scheduler
        self.workers = workers
        self._executor = None
        self._lock = threading.Lock()

    def get(self):
        from service.datasets import make_executor

        with self._lock:
            if self._executor is None:
                workers = None if self.scheduler else self.workers
                self._executor = make_executor(scheduler=self.scheduler, workers=workers)
            return self._executor

    def close(self) -> None:
        with self._lock:
            if self._executor is not None:
                with contextlib.suppress(Exception):
                    self._executor.close()
                self._executor = None

    def status(self, timeout_s: float = 0.5) -> dict[str, Any] | None:
        """The Dask scheduler's health for ``GET /health``, or None without a configured scheduler.

        ``reachable``: a TCP connection to the scheduler's address opens within ``timeout_s``. ``workers``:
        the worker threads of the connected cluster, once a job has connected to it (None before).
        """
        if not self.scheduler:
            return None
        out: dict[str, Any] = {"scheduler": self.scheduler, "reachable": False, "workers": None, "error": None}
        try:
            host, port = _host_port(self.scheduler)
            with socket.create_connection((host, port), timeout=timeout_s):
                out["reachable"] = True
        except (OSError, ValueError) as e:
            out["error"] = f"cannot connect to the Dask scheduler {self.scheduler}: {e}"
            return out
        executor = self._executor
        if executor is not None:
            with contextlib.suppress(Exception):
                out["workers"] = int(executor.workers)
        return out


def _host_port(address: str) -> tuple[str, int]:
    """(host, port) of a Dask address such as ``tcp://scheduler:8786`` (default port 8786)."""
    rest = address.split("://", 1)[-1]
    host, sep, port = rest.rpartition(":")
    if not sep:
        return rest, 8786
    return host.strip("[]"), int(port)


def _progress_executor(inner, ctx: JobContext, spec):
    """Wrap an executor so that every finished shard updates the job's progress and checks for a cancel."""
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
            ctx.progress(done, spec.n_signals, counts)
            ctx.check()
            for result in inner.map_unordered(fn, items):
                done += int(result["n_signals"])
                for state, n in result["counts"].items():
                    counts[state] = counts.get(state, 0) + int(n)
                ctx.progress(done, counts=counts)
                yield result
                ctx.check()

    return _Progress()


def dataset_runner(datasets_dir: str | os.PathLike, executor: SharedExecutor) -> Runner:
    """The work of a ``dataset`` job: :func:`service.datasets.generate` into ``datasets/<job id>/``."""

    def run(job: Job, ctx: JobContext) -> dict:
        from service.datasets import DatasetSpec, generate

        spec = DatasetSpec.from_dict(job.spec)
        out_dir = Path(datasets_dir) / job.id
        manifest = generate(
            spec, out_dir, executor=_progress_executor(executor.get(), ctx, spec), progress=False
        )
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


def training_runner(settings, registry) -> Runner:
    """The work of a ``training`` job: :func:`service.training.train` on a finished dataset job's folder, then
    the model goes into the registry (and becomes active if the spec says ``activate``)."""

    def run(job: Job, ctx: JobContext) -> dict:
        from service.training import train

        spec = job.spec
        dataset_id = spec["dataset_id"]
        dataset = ctx.store.get(dataset_id, "dataset")
        if dataset.state != "succeeded":
            raise Conflict(f"dataset job {dataset_id} is {dataset.state}; a model trains on a succeeded one")
        ctx.progress(0, 1)
        ctx.check()
        model_id = spec.get("model_id") or f"m-{job.id}"
        tmp = Path(registry.dir) / f".training-{job.id}"
        if tmp.exists():  # left by an earlier attempt
            import shutil

            shutil.rmtree(tmp, ignore_errors=True)
        card = train(
            settings.datasets_dir / dataset_id,
            tmp,
            features=spec.get("features", "all"),
            seed=int(spec.get("seed", 0)),
        )
        write_service_info(tmp, dataset.spec, dataset_id)
        ctx.check()
        registry.add_dir(model_id, tmp)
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

    return run


def write_service_info(model_dir: str | os.PathLike, dataset_spec: dict, dataset_id: str) -> None:
    """``service.json`` of a model folder: what the service needs beyond the card (the pinion teeth)."""
    import simcore

    preset = dataset_spec.get("preset", "paper")
    teeth = simcore.preset(preset).gear.teeth_pinion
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


def ensure_default_model(settings, registry, executor: SharedExecutor, diagnoser=None) -> str | None:
    """If the service holds no model at all, train the default one (about a minute on two cores).

    Only one process does it (an ``flock`` on ``models/.default.lock``); the others wait for it and then find
    the model. A crash midway is resumed on the next start (the dataset keeps its finished shards).
    """
    from service.datasets import DatasetSpec, generate
    from service.training import train

    fd = os.open(Path(registry.dir) / ".default.lock", os.O_RDWR | os.O_CREAT, 0o644)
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
        generate(spec, out, executor=executor.get(), progress=False)
        log.info("default dataset ready in %.1f s; fitting the model", time.monotonic() - t0)
        tmp = Path(registry.dir) / f".training-{DEFAULT_MODEL_ID}"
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
        os.close(fd)
        if diagnoser is not None:
            diagnoser.refresh(force=True)


# -- files of a job ------------------------------------------------------------------------------------------


def confined(root: str | os.PathLike, name: str) -> Path:
    """``root / name``, refusing names that leave ``root`` (``..``, absolute paths, symlinks out, NUL)."""
    from service.exceptions import InvalidInput

    if not isinstance(name, str) or not name or "\x00" in name or name.startswith(("/", "\\")):
        raise InvalidInput(f"file name {name!r} is not a relative path inside the job folder")
    parts = Path(name).parts
    if any(p in ("..", "") for p in parts) or "\\" in name:
        raise InvalidInput(f"file name {name!r} leaves the job folder")
    base = Path(root).resolve()
    path = (base / name).resolve()
    if not path.is_relative_to(base):
        raise InvalidInput(f"file name {name!r} leaves the job folder")
    return path


def job_files(root: str | os.PathLike) -> list[dict[str, Any]]:
    """Finished files under a job folder: relative name and size; temporary and lock files left out."""
    base = Path(root)
    if not base.is_dir():
        return []
    out = []
    for p in sorted(base.rglob("*")):
        if p.is_file() and not p.name.endswith((".partial", ".tmp", ".lock")) and not p.name.startswith("."):
            out.append({"name": p.relative_to(base).as_posix(), "bytes": p.stat().st_size})
    return out
