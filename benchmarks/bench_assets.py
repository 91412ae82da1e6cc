"""Benchmark of ``POST /v1/assets/{id}/records`` over real HTTP on 127.0.0.1, against ``POST /v1/diagnose`` of
the same bodies in the same run.

1. A real ``gearcm serve`` (uvicorn, ``--workers``, MCAP request logging on unless ``--no-request-log``) on a
   free loopback port with a temporary data folder. ``--assets`` default assets are created (the ``extended``
   gear, displacement at 20 kHz, 4 s records) through the API. The first is **commissioned through the API**
   (``POST /v1/assets/{id}/commission`` with ``--n-signals``, default 200, the minimum: about 10-20 s instead
   of the default 3,200's minutes) and the benchmark waits for the job. The others get the same model and
   baseline **set directly in the asset store** (``AssetStore.set_baseline`` and ``set_model``, as the
   commissioning job does at its end): they are the same gear with the same spec. The model is also made the
   registry's active model, so that ``POST /v1/diagnose`` runs the same model on the same features.
2. Bodies: raw little-endian float32, 4 s at 20 kHz (320 kB), simulated with simcore at 30 dB SNR, two seeds
   per asset, each asset at its own speed (480-520 r/min) and torque (570-605 N·m), with ``start_angle_deg``
   (the pinion angle of the first sample: the evidence is in the tacho's frame, as with an encoder).
3. Load: ``--clients`` threads with keep-alive ``http.client`` connections, each on a fixed schedule so that
   together they offer ``--rate`` requests/s, latency counted from the scheduled send time (a server that
   falls behind is charged for the wait: no coordinated omission), ``--records`` measured requests after
   ``--warmup``, in three runs: ``diagnose`` (the baseline: ``POST /v1/diagnose``), ``assets`` (records spread
   over all assets: client k sends to asset k mod n) and ``one asset`` (every client to the first asset: its
   records take turns on its record lock). Then, unless ``--skip-saturation``, every run once more closed-loop
   (each client sends as soon as it has its answer): the most the server does.

Prints achieved rate, p50/p95/p99 latency, errors, the server's CPU per request (all its processes, from
/proc) and the client's, the ratio of each run to ``diagnose``, and the machine's load (``os.getloadavg``).
Nothing is asserted (benchmarks are not tests); the machine is shared, so compare figures of one run only.

    .venv/bin/python benchmarks/bench_assets.py                     # about 2-3 minutes
    .venv/bin/python benchmarks/bench_assets.py --rate 100 --records 1000 --no-request-log
"""

from __future__ import annotations

import argparse
import dataclasses
import http.client
import json
import math
import os
import shutil
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_service import Server  # noqa: E402  (cpu_seconds, get, stop)

FS = 20000.0
RECORD_S = 4.0
SNR_DB = 30.0


def _load() -> str:
    return " ".join(f"{v:.2f}" for v in os.getloadavg())


class AssetServer(Server):
    """``gearcm serve`` on a free loopback port, ready once ``/health`` answers (there is no model yet)."""

    def __init__(self, data_dir: Path, workers: int, env: dict):
        from bench_service import _free_port

        self.port = _free_port()
        self.data_dir = data_dir
        data_dir.mkdir(parents=True, exist_ok=True)
        full_env = {**os.environ, "GEARCM_DATA_DIR": str(data_dir), "GEARCM_DEFAULT_MODEL": "false", **env}
        self.log = open(data_dir / "server.log", "ab")
        cmd = [sys.executable, "-m", "service.cli", "serve", "--host", "127.0.0.1", "--port", str(self.port),
               "--workers", str(workers), "--log-level", "warning"]  # fmt: skip
        self.proc = subprocess.Popen(cmd, env=full_env, stdout=self.log, stderr=subprocess.STDOUT)
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            try:
                self.get("/health")
                return
            except (OSError, ValueError, http.client.HTTPException):
                time.sleep(0.2)
        self.stop()
        raise RuntimeError(f"server did not start; see {data_dir / 'server.log'}")

    def call(self, method: str, path: str, body: dict | None = None) -> tuple[int, dict]:
        c = http.client.HTTPConnection("127.0.0.1", self.port, timeout=60)
        try:
            data = None if body is None else json.dumps(body).encode()
            c.request(method, path, body=data, headers={"Content-Type": "application/json"} if data else {})
            r = c.getresponse()
            raw = r.read()
            return r.status, (json.loads(raw) if raw else {})
        finally:
            c.close()


def setup_assets(server: AssetServer, n_assets: int, n_signals: int) -> tuple[list[str], str]:
    """Create the assets, commission the first through the API, give the others its model and baseline through
    the store, and make the model the registry's active one; returns (asset ids, model id)."""
    from service.assets.store import AssetStore
    from service.models import ModelRegistry

    ids = []
    for k in range(n_assets):
        status, a = server.call("POST", "/v1/assets", {"name": f"bench gearbox {k}"})
        if status != 201:
            raise RuntimeError(f"POST /v1/assets: {status} {a}")
        ids.append(a["id"])
    t = time.perf_counter()
    status, job = server.call("POST", f"/v1/assets/{ids[0]}/commission", {"n_signals": n_signals, "seed": 1})
    if status != 202:
        raise RuntimeError(f"commission: {status} {job}")
    while job["state"] in ("queued", "running"):
        time.sleep(1.0)
        _, job = server.call("GET", f"/v1/assets/{ids[0]}/commission")
    if job["state"] != "succeeded":
        raise RuntimeError(f"commissioning {job['state']}: {job.get('errors')}")
    model_id = job["result"]["model_id"]
    print(
        f"commissioned {ids[0]} through the API ({n_signals} signals, macro-F1 {job['result']['macro_f1']:.3f} "
        f"held out) in {time.perf_counter() - t:.1f} s; model {model_id}"
    )
    store = AssetStore(server.data_dir / "jobs.sqlite3")
    first = store.get(ids[0])
    for asset_id in ids[1:]:  # as the commissioning job ends: the baseline, then the model (evidence reset)
        store.set_baseline(asset_id, first.baseline)
        store.set_model(asset_id, model_id, spec=first.spec, commission_job_id=first.commission_job_id)
    ModelRegistry(server.data_dir / "models").activate(model_id)
    deadline = time.monotonic() + 30
    while not server.get("/health")["model_ready"] and time.monotonic() < deadline:
        time.sleep(0.2)
    return ids, model_id


@dataclasses.dataclass(frozen=True)
class Body:
    """One request body with its operating point."""

    samples: bytes
    speed_rpm: float
    torque_nm: float
    start_angle_deg: float


def bodies(n_assets: int, seeds: int = 2) -> list[list[Body]]:
    """``seeds`` noisy 4 s records per asset, each asset at its own operating point."""
    import simcore

    sc = simcore.preset("extended")
    out = []
    for k in range(n_assets):
        speed = 480.0 + 40.0 * k / max(n_assets - 1, 1)
        torque = 570.0 + 35.0 * ((7 * k) % n_assets) / max(n_assets - 1, 1)
        own = []
        for s in range(seeds):
            scen = dataclasses.replace(
                sc,
                operating=dataclasses.replace(sc.operating, speed_rpm=speed, torque_nm=torque),
                sensor=dataclasses.replace(sc.sensor, duration_s=RECORD_S, snr_db=SNR_DB, seed=1000 * k + s),
            )
            x = simcore.simulate(scen)["displacement_y"].astype("<f4")
            # the record starts at the settling time; the tacho's edge (angle 0) is where the simulation starts
            angle = math.degrees(2.0 * math.pi * speed / 60.0 * sc.sensor.settle_s) % 360.0
            own.append(Body(x.tobytes(), speed, torque, angle))
        out.append(own)
    return out


def record_path(asset_id: str, b: Body) -> str:
    return (
        f"/v1/assets/{asset_id}/records?speed_rpm={b.speed_rpm!r}&torque_nm={b.torque_nm!r}"
        f"&start_angle_deg={b.start_angle_deg!r}&dtype=float32"
    )


def diagnose_path(b: Body) -> str:
    return (
        f"/v1/diagnose?sample_rate_hz={FS:g}&speed_rpm={b.speed_rpm!r}&torque_nm={b.torque_nm!r}"
        "&dtype=float32&quantity=displacement"
    )


def load(port: int, requests, clients: int, total: int, warmup: int, rate: float | None) -> dict:
    """``warmup + total`` requests from ``clients`` threads; ``requests(k, i) -> (path, body)`` for client ``k``
    and its ``i``-th request. With ``rate`` (req/s, all clients together) every client sends on a fixed
    schedule and latency counts from the scheduled time; without, closed loop."""
    headers = {"Content-Type": "application/octet-stream"}
    lock = threading.Lock()
    counter = {"next": 0}
    done: list[tuple[float, float]] = []
    errors: list[str] = []
    n_all = warmup + total
    t_start = time.perf_counter() + 0.05

    def worker(k: int) -> None:
        conn = http.client.HTTPConnection("127.0.0.1", port, timeout=60)
        own, j = [], 0
        interval = clients / rate if rate else 0.0
        scheduled = t_start + k * interval / clients
        while True:
            with lock:
                i = counter["next"]
                counter["next"] += 1
            if i >= n_all:
                break
            path, body = requests(k, j)
            j += 1
            if rate:
                delay = scheduled - time.perf_counter()
                if delay > 0:
                    time.sleep(delay)
                t = scheduled
                scheduled += interval
            else:
                t = time.perf_counter()
            try:
                conn.request("POST", path, body=body, headers=headers)
                r = conn.getresponse()
                data = r.read()
                status = r.status
            except (OSError, http.client.HTTPException) as exc:
                with lock:
                    errors.append(repr(exc))
                conn.close()
                conn = http.client.HTTPConnection("127.0.0.1", port, timeout=60)
                continue
            dt = time.perf_counter() - t
            if status != 200:
                with lock:
                    errors.append(f"{status}: {data[:200]!r}")
            elif i >= warmup:
                own.append((t, dt))
        conn.close()
        with lock:
            done.extend(own)

    threads = [threading.Thread(target=worker, args=(k,)) for k in range(clients)]
    for th in threads:
        th.start()
    for th in threads:
        th.join()
    if not done:
        return {"n": 0, "errors": errors, "rps": 0.0, "p50_ms": math.nan, "p95_ms": math.nan, "p99_ms": math.nan}
    lat = np.array([dt for _, dt in done]) * 1e3
    span = max(t + dt for t, dt in done) - min(t for t, _ in done)
    return {
        "n": len(done),
        "errors": errors,
        "rps": len(done) / span,
        "p50_ms": float(np.percentile(lat, 50)),
        "p95_ms": float(np.percentile(lat, 95)),
        "p99_ms": float(np.percentile(lat, 99)),
    }


def run(server: AssetServer, label: str, requests, a, rate: float | None) -> dict:
    """A warm-up (not counted: the first record of an asset in a worker loads the model and simulates the
    healthy reference), then the measured requests with the CPU they cost."""
    if a.warmup:
        load(server.port, requests, a.clients, a.warmup, 0, rate)
    cpu0, own0, load0 = server.cpu_seconds(), time.process_time(), _load()
    r = load(server.port, requests, a.clients, a.records, 0, rate)
    r["server_ms"] = (server.cpu_seconds() - cpu0) / a.records * 1e3
    r["client_ms"] = (time.process_time() - own0) / a.records * 1e3
    r["label"], r["load"] = label, f"{load0} -> {_load()}"
    return r


def report(rows: list[dict], base: dict | None, title: str) -> None:
    print(title)
    print(
        f"  {'run':<10} {'requests':>8} {'errors':>6} {'req/s':>7} {'p50 ms':>7} {'p95 ms':>7} {'p99 ms':>7} "
        f"{'p50/diag':>8} {'p99/diag':>8} {'server CPU ms':>13} {'client CPU ms':>13}  load (1, 5, 15 min)"
    )
    for r in rows:

        def ratio(key: str, r: dict = r) -> str:
            return f"{r[key] / base[key]:.2f}" if base else "-"

        print(
            f"  {r['label']:<10} {r['n']:>8} {len(r['errors']):>6} {r['rps']:>7.1f} {r['p50_ms']:>7.1f} "
            f"{r['p95_ms']:>7.1f} {r['p99_ms']:>7.1f} {ratio('p50_ms'):>8} {ratio('p99_ms'):>8} "
            f"{r['server_ms']:>13.2f} {r['client_ms']:>13.2f}  {r['load']}"
        )
        if r["errors"]:
            print("    first errors:", r["errors"][:3])


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--rate", type=float, default=200.0, help="offered load of the paced runs (req/s, default 200)")
    p.add_argument("--records", type=int, default=2000, help="measured requests per run (default 2000)")
    p.add_argument("--warmup", type=int, default=200, help="requests before measuring, per run (default 200)")
    p.add_argument("--clients", type=int, default=16)
    p.add_argument("--assets", type=int, default=16)
    p.add_argument("--workers", type=int, default=2, help="uvicorn worker processes (default 2, one per core)")
    p.add_argument("--n-signals", type=int, default=200, help="signals of the commissioning (default 200)")
    p.add_argument("--no-request-log", action="store_true", help="turn MCAP request logging off")
    p.add_argument("--skip-saturation", action="store_true", help="no closed-loop runs")
    a = p.parse_args(argv)

    tmp = Path(tempfile.mkdtemp(prefix="gearcm-bench-assets-"))
    env = {"GEARCM_LOCAL_WORKERS": "2"}
    if a.no_request_log:
        env["GEARCM_REQUEST_LOG"] = "false"
    print(f"load before: {_load()} on {os.cpu_count()} cores")
    try:
        t = time.perf_counter()
        recs = bodies(a.assets)
        print(f"simulated {2 * a.assets} records of {RECORD_S:g} s at {FS:g} Hz in {time.perf_counter() - t:.1f} s")
        server = AssetServer(tmp / "data", a.workers, env)
        try:
            ids, _ = setup_assets(server, a.assets, a.n_signals)
            n = len(ids)

            def diagnose(k: int, i: int):
                b = recs[k % n][i % 2]
                return diagnose_path(b), b.samples

            def spread(k: int, i: int):
                b = recs[k % n][i % 2]
                return record_path(ids[k % n], b), b.samples

            def one(k: int, i: int):
                b = recs[0][(k + i) % 2]
                return record_path(ids[0], b), b.samples

            runs = (("diagnose", diagnose), ("assets", spread), ("one asset", one))
            print(
                f"{a.clients} clients, {a.workers} uvicorn workers, float32 bodies of {RECORD_S:g} s at {FS:g} Hz "
                f"({len(recs[0][0].samples) // 1000} kB), {n} assets, MCAP request logging "
                f"{'off' if a.no_request_log else 'on'}; {a.records} measured requests per run after {a.warmup}"
            )
            for label, rate in ((f"paced at {a.rate:g} req/s offered:", a.rate), ("closed loop (saturation):", None)):
                if rate is None and a.skip_saturation:
                    continue
                rows = [run(server, name, fn, a, rate) for name, fn in runs]
                report(rows, rows[0], label)
            health = server.get("/health")
        finally:
            server.stop()
        print(f"request log (the worker that answered /health): {health.get('request_log')}")
        print(f"load after: {_load()}")
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
