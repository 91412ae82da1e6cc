"""Hit rate of the residual change test on accumulated evidence against crack size, and its false-alarm rate.

Each trial is one gear at one operating point: speed drawn uniformly in 400-600 r/min, torque uniformly within
±20 % of the ``extended`` preset's, healthy or with a root crack of the given length at 45° on tooth 0. The
gear's ``displacement_y`` is simulated noise-free for 60 s (20 kHz) and cut into 15 records of 4 s; every record
gets its own white Gaussian noise at 10 dB SNR, as simcore defines it (``simcore/simulate.py`` ``add_noise``:
noise variance = the variance of the noise-free record, mean removed, over 10^(SNR/10)). The records go into
:class:`classifier.AngleAverage` s, and :func:`classifier.residual_change_test` (false alarm 0.01) is run after
1, 4 and 15 records (4 s, 16 s, 60 s of evidence; nested: the same records), for:

- ``angle``: every record with its pinion start angle (a perfect phase reference, like an encoder);
- ``tacho``: every record with the simulated tachometer channel (a 5 V pulse, edges quantised by the sampling);
- ``aligned``: no phase reference; records aligned by cross-correlation (only odd residual orders tested);

each against the *ideal baseline* (the same records of the healthy gear, noise-free: what a perfect model of the
healthy gear at that operating point would give) and with no baseline; and the *weighted* test (``weights`` =
the expected power of a 1 mm crack's signature at that operating point over the noise, per order: a
tooth-agnostic template) against the ideal baseline. The signature share (residual energy minus its expected
noise, over the expected noise; median over the trials) says how far each crack size is from detection.

Run: ``.venv/bin/python benchmarks/bench_evidence.py`` (about 2 minutes on 2 cores; ``--quick``
for a 10x smaller run, ``--workers N``). Prints tables of hit rates with Clopper-Pearson 95 % intervals; the
healthy row is the false-alarm rate. Nothing is asserted (benchmarks are not tests).
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np
from scipy.stats import binomtest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import simcore  # noqa: E402
from classifier import AngleAverage, residual_change_test  # noqa: E402

FS = 20000.0
RECORD_S = 4.0
N_RECORDS = 15
CHECKPOINTS = (1, 4, 15)
SNR_DB = 10.0
FALSE_ALARM = 0.01
CRACKS_MM = (0.1, 0.25, 0.5, 0.75, 1.0, 1.5, 2.0)
CRACK_ANGLE_DEG = 45.0
TEMPLATE_MM = 1.0
MODES = ("angle", "tacho", "aligned")
#: (mode, test) columns: test "base" = plain chi-square against the ideal baseline, "none" = no baseline,
#: "weighted" = the weighted test against the ideal baseline.
COLUMNS = (
    ("angle", "base"), ("angle", "none"), ("angle", "weighted"),
    ("tacho", "base"), ("tacho", "none"),
    ("aligned", "base"), ("aligned", "none"), ("aligned", "weighted"),
)  # fmt: skip


def _scenario(speed_rpm: float, torque_nm: float, crack_mm: float, duration_s: float) -> simcore.Scenario:
    sc = simcore.preset("extended")
    cracks = (simcore.Crack(crack_mm * 1e-3, np.radians(CRACK_ANGLE_DEG)),) if crack_mm else ()
    return dataclasses.replace(
        sc,
        operating=simcore.Operating(speed_rpm=speed_rpm, torque_nm=torque_nm),
        faults=simcore.FaultState(cracks=cracks),
        sensor=dataclasses.replace(sc.sensor, duration_s=duration_s, snr_db=None),
    )


def _noisy(x: np.ndarray, snr_db: float, rng: np.random.Generator) -> np.ndarray:
    """x plus white Gaussian noise of variance var(x)/10^(snr/10) (simcore's SNR definition)."""
    return x + rng.normal(0.0, np.sqrt(np.var(x) / 10.0 ** (snr_db / 10.0)), size=x.shape)


def _template_weights(speed_rpm: float, torque_nm: float, average: AngleAverage) -> np.ndarray:
    """|s_k|²/c_k of a TEMPLATE_MM crack's signature s at this operating point (one noise-free 4 s record against
    the healthy one), c_k the order noise of ``average`` after its first record (only its shape matters: the
    weights are normalised)."""
    shaft_hz = speed_rpm / 60.0
    start = 2.0 * np.pi * shaft_hz * simcore.preset("extended").sensor.settle_s
    spectra = []
    for mm in (0.0, TEMPLATE_MM):
        x = simcore.simulate(_scenario(speed_rpm, torque_nm, mm, RECORD_S))["displacement_y"]
        a = AngleAverage(55, average.points_per_rev)
        a.add(x, FS, shaft_hz=shaft_hz, start_angle_rad=start)
        spectra.append(a.tsa().spectrum)
    profile = average.order_noise()
    return np.abs(spectra[1] - spectra[0]) ** 2 / np.maximum(profile, 1e-300)


def trial(args: tuple[int, int, float]) -> dict:
    """One gear: {(mode, test, n_records): (changed, signature share)}, and its operating point."""
    seed, index, crack_mm = args
    rng = np.random.default_rng([seed, index])
    speed = float(rng.uniform(400.0, 600.0))
    torque = float(simcore.preset("extended").operating.torque_nm * rng.uniform(0.8, 1.2))
    shaft_hz = speed / 60.0
    total_s = RECORD_S * N_RECORDS
    healthy = simcore.simulate(_scenario(speed, torque, 0.0, total_s))
    signal = healthy if crack_mm == 0 else simcore.simulate(_scenario(speed, torque, crack_mm, total_s))
    x_h, x, tacho = healthy["displacement_y"], signal["displacement_y"], signal["tacho"]
    n = int(round(RECORD_S * FS))
    settle = simcore.preset("extended").sensor.settle_s
    averages = {mode: AngleAverage(55) for mode in MODES}
    baseline = AngleAverage(55)
    weights = None
    aligned_ok: list[bool] = []
    out = {}
    for i in range(N_RECORDS):
        part = slice(i * n, (i + 1) * n)
        start = 2.0 * np.pi * shaft_hz * (settle + i * n / FS)
        y = _noisy(x[part], SNR_DB, rng)
        averages["angle"].add(y, FS, shaft_hz=shaft_hz, start_angle_rad=start)
        averages["tacho"].add(y, FS, tacho=tacho[part])
        u = averages["aligned"].add(y, FS, shaft_hz=shaft_hz)
        if i:  # the frame is the first record's: this one starts i·n samples later
            err = np.angle(np.exp(1j * (u.shift_rad - 2.0 * np.pi * shaft_hz * i * n / FS)))
            aligned_ok.append(abs(err) < np.pi / 55)  # within half a tooth pitch
        baseline.add(x_h[part], FS, shaft_hz=shaft_hz, start_angle_rad=start)
        if weights is None:
            weights = _template_weights(speed, torque, averages["angle"])
        if i + 1 not in CHECKPOINTS:
            continue
        for mode, test in COLUMNS:
            avg = averages[mode]
            kw = {"false_alarm": FALSE_ALARM}
            if test == "weighted":
                kw["weights"] = weights[: avg.max_order + 1]
            ct = residual_change_test(avg, None if test == "none" else baseline, **kw)
            share = ct.residual_energy / ct.noise_energy - 1.0
            out[(mode, test, i + 1)] = (bool(ct.changed), share, ct.orders_used)
    return {
        "crack_mm": crack_mm,
        "speed_rpm": speed,
        "torque_nm": torque,
        "results": out,
        "aligned_ok": float(np.mean(aligned_ok)),
    }


def _rate(hits: int, n: int) -> str:
    lo, hi = binomtest(hits, n).proportion_ci(0.95, method="exact")
    return f"{100 * hits / n:5.1f} ({100 * lo:4.1f}-{100 * hi:5.1f})"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--healthy", type=int, default=200, help="healthy trials (default 200)")
    ap.add_argument("--per-crack", type=int, default=40, help="trials per crack size (default 40)")
    ap.add_argument("--quick", action="store_true", help="20 healthy, 4 per crack size")
    ap.add_argument("--workers", type=int, default=min(2, os.cpu_count() or 1))
    ap.add_argument("--seed", type=int, default=2024)
    args = ap.parse_args()
    n_healthy, n_crack = (20, 4) if args.quick else (args.healthy, args.per_crack)
    jobs = [(args.seed, i, 0.0) for i in range(n_healthy)]
    for c, mm in enumerate(CRACKS_MM):
        jobs += [(args.seed, 10_000 * (c + 1) + i, mm) for i in range(n_crack)]
    print(f"load before: {os.getloadavg()[0]:.2f}; {len(jobs)} trials on {args.workers} workers", flush=True)
    t0 = time.perf_counter()
    with ProcessPoolExecutor(max_workers=args.workers) as ex:
        results = list(ex.map(trial, jobs, chunksize=4))
    wall = time.perf_counter() - t0
    print(f"wall time {wall:.0f} s, load after: {os.getloadavg()[0]:.2f}")

    kinds = (0.0, *CRACKS_MM)
    durations = [f"{int(k * RECORD_S)} s" for k in CHECKPOINTS]
    names = {"base": "ideal baseline", "none": "no baseline", "weighted": "weighted, ideal baseline"}
    for mode, test in COLUMNS:
        print(f"\n### {mode}, {names[test]}: % changed (95 % interval)\n")
        print("| gear | " + " | ".join(durations) + " | signature share at " + " / ".join(durations) + " |")
        print("|---|" + "---|" * len(durations) + "---|")
        for kind in kinds:
            rows = [r["results"] for r in results if r["crack_mm"] == kind]
            cells, shares = [], []
            for k in CHECKPOINTS:
                flags = [row[(mode, test, k)][0] for row in rows]
                cells.append(_rate(int(sum(flags)), len(flags)))
                shares.append(f"{np.median([row[(mode, test, k)][1] for row in rows]):.3g}")
            label = "healthy (false alarms)" if kind == 0 else f"{kind:g} mm"
            print(f"| {label} | " + " | ".join(cells) + " | " + " / ".join(shares) + " |")
    print("\naligned mode: records aligned to within half a tooth pitch of their true angle (%, over all trials)")
    for kind in kinds:
        ok = [r["aligned_ok"] for r in results if r["crack_mm"] == kind]
        print(f"  {'healthy' if kind == 0 else f'{kind:g} mm'}: {100 * np.mean(ok):.1f}")
    k_used = [results[0]["results"][("angle", "base", k)][2] for k in CHECKPOINTS]
    k_al = [results[0]["results"][("aligned", "base", k)][2] for k in CHECKPOINTS]
    print(
        f"\norders tested (first trial): angle/tacho {k_used}, aligned {k_al}; the plain test needs a signature "
        f"share of about 3.61/sqrt(K) = {3.61 / np.sqrt(k_used[-1]):.3f} (K = {k_used[-1]}) for 90 % hits"
    )


if __name__ == "__main__":
    main()
