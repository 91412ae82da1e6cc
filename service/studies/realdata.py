"""Real recordings check: the SpectraQuest gearbox fault data through the public training and diagnosis path.

Run (``DATA_DIR`` is a folder with the public SpectraQuest gearbox fault data, the ``h30hz*.csv.gz`` and
``b30hz*.csv.gz`` files)::

    gearcm study realdata --data DATA_DIR --out /tmp/gearcm-real --sample-rate-hz 20000 --doc docs/realdata.md

:func:`run_realdata` does the same from Python.

What it does, through the same functions as ``gearcm import --label``, ``gearcm train --recordings`` and the
service's diagnosis:

1. Imports every ``h30hz{L}.csv.gz`` (label ``healthy``) and ``b30hz{L}.csv.gz`` (label ``broken``, which the
   training maps to the state ``cracked``) with :func:`service.recording.import_csv` into
   ``OUT/recordings/*.mcap`` (4 accelerometer channels a1..a4). The sources state neither the sampling rate nor
   the unit: the rate is a parameter (``--sample-rate-hz``, 20 kHz by default, an assumption), the unit is
   recorded as ``unknown``. The time-domain features and their ratios do not depend on the rate; the window
   length in samples, and the TSA features, do.
2. Supervised across loads: for every way of choosing two of the five loads, trains with
   :func:`service.models.recordings.train_from_recordings` on the recordings of those two loads (one model per
   channel and feature set, logistic regression) and diagnoses every window of the other three loads with the
   model's ``diagnose``. The public path trains one channel per model; the 4 channels are combined afterwards,
   by averaging the per-channel probabilities, and by choosing the channel whose model card shows the best
   held-out result (by recording, within the two training loads: no test data involved). Splits are by file,
   never by window. The older splits (train 0/10/20 %, test 30/40 %; leave one load out) are reported too.
3. Zero-shot: a :class:`classifier.NoveltyDetector` on the time-domain features of the healthy windows of loads
   0-20 % tests every window of loads 30-40 % (healthy must stay unflagged, broken must be flagged), and the
   other way round; balanced accuracy, and which features moved (z-scores) for the broken windows.
4. Runs the synthetic-trained model (acceleration features, ``realdata_synthetic.toml`` of the specs folder,
   ``--specs``, by default ``examples/specs`` of the current directory; trained here unless
   ``--synthetic-model`` is given) on every window and reports its predictions and its out-of-distribution
   flag.

The project's tests do not use this folder (a user's machine will not have it).
"""

from __future__ import annotations

import dataclasses
import itertools
import json
import math
import re
import time
from pathlib import Path

import numpy as np

from classifier import CLASSIC_FEATURES, NOVELTY_FEATURES, TIME_FEATURES
from service.exceptions import InputNotFound, InvalidInput

__all__ = [
    "import_recordings",
    "read_windows",
    "supervised_results",
    "zero_shot_results",
    "synthetic_model_results",
    "run_realdata",
]

CHANNELS = ("a1", "a2", "a3", "a4")
LOADS = (0, 10, 20, 30, 40)
#: Feature sets of the supervised models (:data:`service.models.recordings.RECORDING_FEATURE_SETS`).
SETS = ("time", "all")
#: The state the training gives each label (service.models.recordings.LABEL_STATES).
STATE = {"healthy": "normal", "broken": "cracked"}
_FILE = re.compile(r"^([hb])30hz(\d+)\.csv\.gz$")
#: The spec of the synthetic training set, in the specs folder (``--specs``).
SYNTHETIC_SPEC = "realdata_synthetic.toml"
#: Zero-shot directions: healthy baseline loads -> test loads.
DIRECTIONS = (((0, 10, 20), (30, 40)), ((30, 40), (0, 10, 20)))
JOINT = "a1-a4"


def import_recordings(data: Path, out: Path, sample_rate_hz: float) -> list[dict]:
    """Import every SpectraQuest CSV of ``data`` into ``out/recordings`` with its label; one record per file."""
    from service.recording import RecordingReader, import_csv

    if not data.is_dir():
        raise InputNotFound(f"{data}: no such data folder (--data)")
    rec_dir = out / "recordings"
    rec_dir.mkdir(parents=True, exist_ok=True)
    files = []
    for path in sorted(data.iterdir()):
        m = _FILE.match(path.name)
        if not m:
            continue
        label = "healthy" if m.group(1) == "h" else "broken"
        load = int(m.group(2))
        target = rec_dir / f"{label}_load{load:02d}.mcap"
        rate = None
        if target.exists():
            with RecordingReader(target) as r:
                ch = r.channels()[0]
                n, rate = ch.n_samples, ch.sample_rate_hz
        if rate == sample_rate_hz:
            info = {"channels": list(CHANNELS), "n_samples": n, "duration_s": n / sample_rate_hz}
        else:  # new, or imported at another assumed rate
            info = import_csv(
                path,
                target,
                sample_rate_hz=sample_rate_hz,
                channels=list(CHANNELS),
                quantity="acceleration",
                unit="unknown",
                label=label,
            )
        files.append({"file": path.name, "mcap": str(target), "label": label, "load": load, **info})
    if not files:
        raise InputNotFound(f"{data}: no h30hz*.csv.gz / b30hz*.csv.gz files (--data)")
    return files


def read_windows(files: list[dict], window_s: float, shaft_hz: float, teeth: int, sets=SETS) -> dict:
    """Features of every window of every channel of every file, per feature set, read back from the MCAP files
    with :func:`service.models.recordings.read_recording`: ``{(file, channel, set): RecordingWindows}``."""
    from service.models.recordings import read_recording

    out = {}
    for f in files:
        for c in CHANNELS:
            for fs in sets:
                out[(f["file"], c, fs)] = read_recording(
                    f["mcap"], channel=c, window_s=window_s, features=fs, shaft_hz=shaft_hz, teeth=teeth
                )
    return out


# ------------------------------------------------------------------------------------------------ supervised
def _splits() -> list[tuple[str, tuple[int, ...], tuple[int, ...], str]]:
    """(name, train loads, test loads, group) of every split: the 10 two-load splits, then the older ones."""
    out = []
    for train in itertools.combinations(LOADS, 2):
        test = tuple(v for v in LOADS if v not in train)
        out.append((f"train {train[0]}/{train[1]}", train, test, "two_loads"))
    out.append(("train 0/10/20", (0, 10, 20), (30, 40), "0_10_20"))
    for load in LOADS:
        out.append((f"test {load}", tuple(v for v in LOADS if v != load), (load,), "leave_one_load_out"))
    return out


def _diagnose(model, rec) -> tuple[np.ndarray, np.ndarray]:
    """Probabilities (normal, cracked) and the reported state of every window, through ``model.diagnose``."""
    proba, reported = [], []
    for row in rec.X:
        d = model.diagnose(dict(zip(rec.feature_names, row, strict=True)), rec.quantity)
        proba.append([d.probabilities.get("normal", 0.0), d.probabilities.get("cracked", 0.0)])
        reported.append(d.state)
    return np.array(proba), np.array(reported)


def _split_result(files, windows, fs: str, train_loads, test_loads, folder: Path, a) -> dict:
    """One split, one feature set: a model per channel; their test results, the soft vote, the chosen one."""
    from service.models.recordings import train_from_recordings
    from service.models.training import load_model_dir

    train = [f for f in files if f["load"] in train_loads]
    test = [f for f in files if f["load"] in test_loads]
    truth = np.concatenate([np.full(windows[(f["file"], "a1", fs)].n_windows, STATE[f["label"]]) for f in test])
    per_channel, probas = {}, []
    for c in CHANNELS:
        model_dir = folder / f"{fs}-{c}"
        card = train_from_recordings(
            [f["mcap"] for f in train],
            model_dir,
            channel=c,
            window_s=a.window_s,
            features=fs,
            estimator="logistic",
            shaft_hz=a.shaft_hz,
            teeth=a.teeth,
        )
        model = load_model_dir(model_dir)
        results = [_diagnose(model, windows[(f["file"], c, fs)]) for f in test]
        proba = np.vstack([p for p, _ in results])
        reported = np.concatenate([r for _, r in results])
        pred = np.where(proba[:, 1] > proba[:, 0], "cracked", "normal")
        held = card["metrics_held_out"]
        per_channel[c] = {
            "accuracy": float(np.mean(pred == truth)),
            "reported_accuracy": float(np.mean(reported == truth)),
            "unknown_fraction": float(np.mean(reported == "unknown")),
            "held_out_accuracy": held.get("accuracy"),
            "held_out_log_loss": held.get("log_loss"),
        }
        probas.append(proba)
    mean = np.mean(probas, axis=0)
    vote = np.where(mean[:, 1] > mean[:, 0], "cracked", "normal")
    ranked = sorted(
        CHANNELS,
        key=lambda c: (-(per_channel[c]["held_out_accuracy"] or 0.0), per_channel[c]["held_out_log_loss"] or math.inf),
    )
    chosen = ranked[0]
    return {
        "train_loads": list(train_loads),
        "test_loads": list(test_loads),
        "test_windows": int(truth.shape[0]),
        "train_windows": int(sum(windows[(f["file"], "a1", fs)].n_windows for f in train)),
        "channels": per_channel,
        "soft_vote": {"accuracy": float(np.mean(vote == truth))},
        "chosen": {"channel": chosen, "accuracy": per_channel[chosen]["accuracy"]},
    }


def _summary(splits: dict, key) -> dict:
    values = [key(s) for s in splits.values()]
    return {"min": float(min(values)), "mean": float(np.mean(values)), "max": float(max(values))}


def supervised_results(files: list[dict], windows: dict, out: Path, a, sets=SETS) -> dict:
    """Every split of :func:`_splits`, each feature set, through ``train_from_recordings`` and ``diagnose``.

    Returns ``{set: {"splits": {group: {name: split result}}, "two_loads_summary": {model: min/mean/max}}}``.
    """
    results: dict = {}
    for fs in sets:
        groups: dict = {}
        for name, train, test, group in _splits():
            folder = out / "models" / name.replace(" ", "-").replace("/", "-")
            groups.setdefault(group, {})[name] = _split_result(files, windows, fs, train, test, folder, a)
        two = groups["two_loads"]
        summary = {c: _summary(two, lambda s, c=c: s["channels"][c]["accuracy"]) for c in CHANNELS}
        summary["soft vote"] = _summary(two, lambda s: s["soft_vote"]["accuracy"])
        summary["chosen channel"] = _summary(two, lambda s: s["chosen"]["accuracy"])
        unknown = {c: float(np.mean([s["channels"][c]["unknown_fraction"] for s in two.values()])) for c in CHANNELS}
        results[fs] = {"splits": groups, "two_loads_summary": summary, "two_loads_unknown_fraction": unknown}
    return results


def _compat(sup: dict) -> dict:
    """The older summary (``results["real"]``, printed by ``gearcm study realdata``): per feature set and channel,
    train 0/10/20 -> test 30/40 and the leave-one-load-out mean."""
    out = {}
    for fs, r in sup.items():
        for c in CHANNELS:
            old = next(iter(r["splits"]["0_10_20"].values()))
            lolo = r["splits"]["leave_one_load_out"]
            out[f"{fs} features, channel {c}"] = {
                "train_0_10_20_test_30_40": {"accuracy": old["channels"][c]["accuracy"]},
                "leave_one_load_out_mean": float(np.mean([s["channels"][c]["accuracy"] for s in lolo.values()])),
            }
    return out


# ------------------------------------------------------------------------------------------------- zero-shot
def _time_rows(files, windows, channels) -> tuple[list[dict], list[dict]]:
    """Per window of every file: a row of the time features of ``channels`` (prefixed when several), and its
    file record."""
    rows, meta = [], []
    for f in files:
        recs = [windows[(f["file"], c, "time")] for c in channels]
        n = min(r.n_windows for r in recs)
        for k in range(n):
            row = {}
            for c, r in zip(channels, recs, strict=True):
                prefix = f"{c}." if len(channels) > 1 else ""
                row.update({prefix + name: float(v) for name, v in zip(r.feature_names, r.X[k], strict=True)})
            rows.append(row)
            meta.append(f)
    return rows, meta


def zero_shot_results(files: list[dict], windows: dict) -> dict:
    """The novelty detector on healthy windows of some loads, tested on every window of the others."""
    from classifier import NoveltyDetector

    out: dict = {}
    for base, test in DIRECTIONS:
        key = f"healthy {'/'.join(map(str, base))} -> test {'/'.join(map(str, test))}"
        entry: dict = {}
        for config in (*CHANNELS, JOINT):
            channels = CHANNELS if config == JOINT else (config,)
            features = [(f"{c}." if len(channels) > 1 else "") + n for c in channels for n in NOVELTY_FEATURES]
            healthy, _ = _time_rows([f for f in files if f["label"] == "healthy" and f["load"] in base], windows,
                                    channels)  # fmt: skip
            det = NoveltyDetector(features).fit(healthy)
            rows, meta = _time_rows([f for f in files if f["load"] in test], windows, channels)
            novelties = [det.score(r) for r in rows]
            changed = np.array([n.changed for n in novelties])
            broken = np.array([m["label"] == "broken" for m in meta])
            names = np.array([m["file"] for m in meta])
            z = np.array([[n.contributions[f] for f in features] for n in novelties])
            tpr, tnr = float(np.mean(changed[broken])), float(np.mean(~changed[~broken]))
            entry[config] = {
                "baseline_windows": len(healthy),
                "test_windows": len(rows),
                "threshold": det.threshold_,
                "shrinkage": det.shrinkage_,
                "broken_flagged": tpr,
                "healthy_kept": tnr,
                "balanced_accuracy": 0.5 * (tpr + tnr),
                "flagged_per_file": {str(n): float(np.mean(changed[names == n])) for n in np.unique(names)},
                "median_z_broken": {f: float(v) for f, v in zip(features, np.median(z[broken], axis=0), strict=True)},
                "median_z_healthy": {f: float(v) for f, v in zip(features, np.median(z[~broken], axis=0), strict=True)},
            }
        out[key] = entry
    return out


# ----------------------------------------------------------------------------------------- synthetic model
def _synthetic_spec(specs_dir: Path) -> Path:
    """The synthetic training spec of ``specs_dir``; a missing folder or file names the ``--specs`` option."""
    if not specs_dir.is_dir():
        raise InputNotFound(f"{specs_dir}: no such specs folder (--specs)")
    path = specs_dir / SYNTHETIC_SPEC
    if not path.is_file():
        raise InputNotFound(f"{path}: no such spec file (--specs {specs_dir})")
    return path


def _train_synthetic(out: Path, workers: int | None, spec_path: Path) -> Path:
    from service.datasets import LocalExecutor, generate, load_spec
    from service.models.training import train

    spec = load_spec(spec_path)
    folder = out / "synthetic"
    with LocalExecutor(workers) as ex:
        generate(spec, folder, executor=ex, progress=True)
    model_dir = out / "models" / "synthetic"
    train(folder, model_dir, features="all", quantity="acceleration")
    return model_dir


#: Variants of the synthetic model: the features each uses (None: the trained model as is).
SYNTHETIC_VARIANTS: dict[str, tuple[str, ...] | None] = {
    "all features (unit taken as m/s^2)": None,
    "scale-free (no RMS, peak-to-peak, sideband RMS)": tuple(
        name for name in CLASSIC_FEATURES if name not in ("rms", "peak_to_peak", "sideband_rms")
    ),
    "assumption-free (kurtosis, crest factor)": ("kurtosis", "crest_factor"),
}


def _all_rows(files, windows, label) -> np.ndarray:
    """The all-features rows of every window of every channel of the files with ``label``."""
    recs = [windows[(f["file"], c, "all")] for f in files if f["label"] == label for c in CHANNELS]
    return recs[0].feature_names, np.vstack([r.X for r in recs])


def synthetic_model_results(files: list[dict], windows: dict, model_dir: Path, out: Path) -> dict:
    """What synthetic-trained acceleration models say about every real window (each channel separately).

    The trained model uses all features; two more are fitted here on the same synthetic table with fewer
    features: without the ones in signal units (the real unit is unknown), and with only the two that need
    no assumption at all (no unit, speed or tooth count).
    """
    from classifier import GearStateModel
    from service.models.training import load_dataset, load_model_dir

    data = load_dataset(out / "synthetic") if (out / "synthetic" / "features.parquet").exists() else None
    results: dict = {"model": str(model_dir)}
    for name, features in SYNTHETIC_VARIANTS.items():
        if features is None:
            m = load_model_dir(model_dir)
        elif data is None:
            continue
        else:
            m = GearStateModel(features=features, quantity="acceleration").fit(
                data.X(),
                data.states,
                feature_names=data.feature_names,
                crack_length_m=data.crack_length_m,
                wear_cycles_log10=data.wear_cycles_log10,
            )
        entry: dict = {"features": list(m.features_), "ood_threshold": float(m.ood_threshold_)}
        if data is not None:
            syn = np.column_stack([data.columns[f].astype(float) for f in m.columns_])
            entry["synthetic_ood_fraction"] = float(np.mean(m.is_ood(syn)))
            mu = syn.mean(axis=0)
            sd = syn.std(axis=0)
        for label in ("healthy", "broken"):
            names, rows = _all_rows(files, windows, label)
            X = np.column_stack([rows[:, names.index(f)] for f in m.columns_])
            pred = m.predict(X)
            score = m.ood_score(X)
            entry[label] = {
                "windows": int(X.shape[0]),
                "predicted": {s: float(np.mean(pred == s)) for s in m.classes_},
                "ood_fraction": float(np.mean(score > m.ood_threshold_)),
                "ood_score_median": float(np.median(score)),
            }
            if data is not None:  # which features sit furthest from the synthetic distribution
                zs = np.median(np.abs((X - mu) / np.where(sd > 0, sd, 1.0)), axis=0)
                used = [m.columns_.index(f) for f in m.features_]
                top = sorted(used, key=lambda k: -zs[k])[:3]
                entry[label]["furthest_features"] = {m.columns_[k]: float(zs[k]) for k in top}
        results[name] = entry
    return results


def _label_medians(files, windows, out: Path) -> dict:
    """Median time-domain features per real label (all channels and windows) and per synthetic state."""
    med = {}
    for label in ("healthy", "broken"):
        recs = [windows[(f["file"], c, "time")] for f in files if f["label"] == label for c in CHANNELS]
        X = np.vstack([r.X for r in recs])
        med[f"real {label}"] = {n: float(np.median(X[:, k])) for k, n in enumerate(recs[0].feature_names)}
    if (out / "synthetic" / "features.parquet").exists():
        from service.models.training import load_dataset

        data = load_dataset(out / "synthetic")
        for state in ("normal", "cracked", "worn", "compound"):
            rows_ = data.states == state
            med[f"synthetic {state}"] = {f: float(np.median(data.columns[f][rows_])) for f in TIME_FEATURES}
    return med


# ------------------------------------------------------------------------------------------------- report
@dataclasses.dataclass(frozen=True)
class _Settings:
    """The settings of one run, as the report states them."""

    out: Path
    sample_rate_hz: float
    window_s: float
    shaft_hz: float
    teeth: int


def _command(args: _Settings) -> str:
    """The command line that reproduces the report (the data folder as the placeholder ``DATA_DIR``)."""
    extra = (f" --shaft-hz {args.shaft_hz:g}" if args.shaft_hz != 30.0 else "") + (
        f" --teeth {args.teeth}" if args.teeth != 55 else ""
    )
    return (
        f"gearcm study realdata --data DATA_DIR --out /tmp/gearcm-real --sample-rate-hz "
        f"{args.sample_rate_hz:g} --window-s {args.window_s:g}{extra} --doc docs/realdata.md"
    )


def _pct(v: float) -> str:
    return f"{v:.3f}"


def _md_supervised(sup: dict) -> list[str]:
    lines = [
        "## 1. Supervised across loads: trained on two loads, tested on the other three",
        "",
        "`train_from_recordings` (the function behind `gearcm train --recordings` and `POST /v1/models` with",
        "`recording_ids`) on the recordings of two loads, one model per channel, logistic regression",
        '(`estimator="logistic"`: signed log, standardisation, L2-regularised multinomial logistic regression,',
        "temperature-calibrated); every window of the other three loads diagnosed with the model's `diagnose`.",
        "All 10 ways of choosing the two training loads; the accuracy is over the test windows (predicted state",
        "against the label: healthy -> normal, broken -> cracked). The public path trains a model on one channel;",
        "two ways to use all four: the *soft vote* averages the four models' probabilities, the *chosen channel*",
        "is the one whose model card shows the best held-out result (by recording, within the two training",
        "loads: 2-fold, one healthy and one broken recording per fold; ties broken by the held-out log-loss), so",
        "no test data decides it.",
        "",
    ]
    models = (*CHANNELS, "soft vote", "chosen channel")
    for fs, r in sup.items():
        two = r["splits"]["two_loads"]
        first = next(iter(two.values()))
        label = "all 25 features" if fs == "all" else "time-domain features (rms, kurtosis, peak-to-peak, crest factor)"
        lines += [
            f"### {label}",
            "",
            "| model | min over the 10 splits | mean | " + " | ".join(two) + " |",
            "|---|---|---|" + "---|" * len(two),
        ]
        for mdl in models:
            if mdl in CHANNELS:
                per = [s["channels"][mdl]["accuracy"] for s in two.values()]
            elif mdl == "soft vote":
                per = [s["soft_vote"]["accuracy"] for s in two.values()]
            else:
                per = [s["chosen"]["accuracy"] for s in two.values()]
            s_ = r["two_loads_summary"][mdl]
            cells = " | ".join(f"{v:.2f}" for v in per)
            lines.append(f"| {mdl} | {_pct(s_['min'])} | {_pct(s_['mean'])} | {cells} |")
        chosen = [s["chosen"]["channel"] for s in two.values()]
        lines += [
            "",
            f"Test windows per split: {min(s['test_windows'] for s in two.values())}–"
            f"{max(s['test_windows'] for s in two.values())} (train {first['train_windows']}–"
            f"{max(s['train_windows'] for s in two.values())}). Chosen channel per split: {', '.join(chosen)}.",
            "Share of test windows the models report as `unknown` (out of distribution; the accuracy above uses",
            "the most probable state): "
            + ", ".join(f"{c} {v:.0%}" for c, v in r["two_loads_unknown_fraction"].items())
            + ".",
            "",
        ]
        old = next(iter(r["splits"]["0_10_20"].values()))
        lolo = r["splits"]["leave_one_load_out"]
        lines += [
            "Older splits (more training loads): "
            + "; ".join(
                f"{c}: train 0/10/20 -> 30/40 {old['channels'][c]['accuracy']:.3f}, leave one load out "
                + ", ".join(f"{s['test_loads'][0]} % {s['channels'][c]['accuracy']:.2f}" for s in lolo.values())
                for c in CHANNELS
            )
            + ".",
            "",
        ]
    return lines


def _md_zero_shot(zs: dict) -> list[str]:
    first = next(iter(zs.values()))
    lines = [
        "## 2. Zero-shot: healthy baseline of some loads, novelty at the others",
        "",
        "`classifier.NoveltyDetector` with its defaults: Ledoit-Wolf Mahalanobis distance on log RMS, kurtosis,",
        "log peak-to-peak and crest factor of the healthy windows of the baseline loads; threshold the 0.999",
        f"chi-square quantile (sqrt; 4 degrees of freedom: {first['a1']['threshold']:.3g}; 16 for the joint",
        f"detector on all 4 channels, {JOINT}: {first[JOINT]['threshold']:.3g}).",
        "A test window is flagged when its distance is above it. Broken flagged = sensitivity, healthy kept =",
        "specificity, balanced accuracy their mean.",
        "",
        "| baseline -> test | channel | baseline windows | test windows | broken flagged | healthy kept "
        "| balanced accuracy |",
        "|---|---|---|---|---|---|---|",
    ]
    for key, entry in zs.items():
        for config, e in entry.items():
            lines.append(
                f"| {key} | {config} | {e['baseline_windows']} | {e['test_windows']} | {e['broken_flagged']:.3f} | "
                f"{e['healthy_kept']:.3f} | {e['balanced_accuracy']:.3f} |"
            )
    lines += [
        "",
        "What moved (median z-score of the test windows against the healthy baseline: (value − baseline mean) /",
        "baseline standard deviation, log for RMS and peak-to-peak), channel a1:",
        "",
        "| baseline -> test | windows | " + " | ".join(NOVELTY_FEATURES) + " |",
        "|---|---|" + "---|" * len(NOVELTY_FEATURES),
    ]
    for key, entry in zs.items():
        e = entry["a1"]
        for which, label in (("median_z_broken", "broken"), ("median_z_healthy", "healthy")):
            lines.append(f"| {key} | {label} | " + " | ".join(f"{e[which][f]:+.1f}" for f in NOVELTY_FEATURES) + " |")
    lines += ["", "Share of windows flagged per test file, channel a1:", ""]
    for key, entry in zs.items():
        per = entry["a1"]["flagged_per_file"]
        lines.append(f"- {key}: " + ", ".join(f"{f} {v:.0%}" for f, v in sorted(per.items())))
    lines.append("")
    return lines


def _md_synthetic(syn: dict, files, windows, out: Path) -> list[str]:
    lines = [
        "## 3. The synthetic-trained model on the real windows",
        "",
        "The acceleration model trained on simulated signals of the paper's gear pair at 1700–1900 r/min",
        "(`examples/specs/realdata_synthetic.toml`), applied to every channel of every window. The",
        "real classes are healthy and broken tooth; the model knows normal, cracked, worn and compound.",
        "",
    ]
    if "skipped" in syn:
        return [*lines, f"Not run: {syn['skipped']}", ""]
    for name in [k for k in SYNTHETIC_VARIANTS if k in syn]:
        v = syn[name]
        lines += [
            f"### {name}",
            "",
            "| real label | windows × channels | normal | cracked | worn | compound | out of distribution "
            "| median OOD score | furthest features (median abs z) |",
            "|---|---|---|---|---|---|---|---|---|",
        ]
        for label in ("healthy", "broken"):
            p = v[label]["predicted"]
            far = ", ".join(f"{k} {z:.3g}" for k, z in v[label].get("furthest_features", {}).items())
            lines.append(
                f"| {label} | {v[label]['windows']} | "
                + " | ".join(f"{p.get(s, 0):.0%}" for s in ("normal", "cracked", "worn", "compound"))
                + f" | {v[label]['ood_fraction']:.0%} | {v[label]['ood_score_median']:.3g} | {far} |"
            )
        lines += [
            "",
            f"OOD threshold {v['ood_threshold']:.3g}; on the model's own synthetic data the flag fires for "
            f"{v.get('synthetic_ood_fraction', math.nan):.1%}.",
            "",
        ]
    med = _label_medians(files, windows, out)
    lines += [
        "Median time-domain features: real windows (all channels) and synthetic signals (m/s², per state):",
        "",
        "| label | " + " | ".join(TIME_FEATURES) + " |",
        "|---" * (len(TIME_FEATURES) + 1) + "|",
        *(f"| {lab} | " + " | ".join(f"{med[lab][f]:.3g}" for f in TIME_FEATURES) + " |" for lab in med),
        "",
    ]
    return lines


def _markdown(args: _Settings, files, windows, sup, zs, syn, elapsed) -> str:
    lines = [
        "# Real recordings: SpectraQuest gearbox fault data",
        "",
        "Written by `gearcm study realdata` (do not edit by hand); reproduce with",
        "",
        "```",
        _command(args),
        "```",
        "",
        f"Run time {elapsed:.0f} s. Data: `DATA_DIR`, a folder with the public SpectraQuest gearbox fault",
        "data (`h30hz*.csv.gz` healthy, `b30hz*.csv.gz` broken tooth; see its README: measured on the",
        "SpectraQuest Gearbox Fault Diagnostics Simulator, healthy and broken-tooth gear, nominal shaft",
        "speed 30 Hz, loads 0–40 %).",
        "",
        "## Assumptions (the sources state neither)",
        "",
        f"- Sampling rate **{args.sample_rate_hz:g} Hz** (assumed; `--sample-rate-hz`). The time-domain features",
        "  (RMS, kurtosis, peak-to-peak, crest factor) of a window and their ratios do not depend on it; the",
        f"  window length in samples does ({args.window_s:g} s = {round(args.window_s * args.sample_rate_hz)} "
        "samples here), and so does the angular resampling of the TSA features.",
        "- Unit: unknown (recorded as `unknown`). Features in signal units (RMS, peak-to-peak, sideband",
        "  RMS) are therefore on an arbitrary scale; the others are dimensionless.",
        f"- Shaft speed {args.shaft_hz:g} Hz (nominal, from the file names; no tachometer) and {args.teeth}",
        "  teeth (the paper's pinion; the real tooth counts are not given) for the TSA features. Wrong",
        "  values put the mesh orders in the wrong place, so the TSA features of the real data carry little",
        "  physical meaning; the time-domain features need none of these assumptions.",
        "",
        "## Files and windows",
        "",
        "| file | label | load (%) | rows | duration at the assumed rate (s) | windows |",
        "|---|---|---|---|---|---|",
    ]
    for f in files:
        n = windows[(f["file"], "a1", "time")].n_windows
        lines.append(f"| {f['file']} | {f['label']} | {f['load']} | {f['n_samples']} | {f['duration_s']:.2f} | {n} |")
    lines += [
        "",
        f"Windows of {args.window_s:g} s without overlap, read back from the imported MCAP recordings (labelled",
        "`healthy` and `broken` by the import).",
        "",
    ]
    lines += _md_supervised(sup)
    lines += _md_zero_shot(zs)
    lines += _md_synthetic(syn, files, windows, args.out)
    lines += _md_discussion(sup, zs, syn)
    return "\n".join(lines) + "\n"


def _share_range(values: list[float]) -> str:
    lo, hi = f"{min(values):.0%}", f"{max(values):.0%}"
    return lo if lo == hi else f"{lo}–{hi}"


def _md_discussion(sup: dict, zs: dict, syn: dict) -> list[str]:
    """The reading of the results, with this run's figures."""

    def low(fs: str, model: str) -> str:
        return f"{sup[fs]['two_loads_summary'][model]['min']:.3f}" if fs in sup else "(not computed)"

    best = max(CHANNELS, key=lambda c: sup["time"]["two_loads_summary"][c]["min"])
    ba = {key: entry[best]["balanced_accuracy"] for key, entry in zs.items()}
    z = {key: entry[best]["median_z_broken"] for key, entry in zs.items()}
    zh = {key: entry[best]["median_z_healthy"]["rms"] for key, entry in zs.items()}
    full = syn.get("all features (unit taken as m/s^2)", {})
    skipped = [f"- {syn['skipped']}"] if "skipped" in syn else []
    real_ood = [full[lab]["ood_fraction"] for lab in ("healthy", "broken") if lab in full]
    lines = [
        "## Reading the results",
        "",
        *skipped,
        f"- Channel {best} tells healthy from broken at loads it was not trained on, from two training loads:",
        f"  worst split {low('time', best)} with the four time-domain features, {low('all', best)} with all",
        "  features (section 1). Other channels do much worse on unseen loads (worst splits: "
        + ", ".join(f"{c} {low('time', c)}" for c in CHANNELS if c != best)
        + " on the time features):",
        "  their levels move with the load more than with the fault. The public path's answer to several channels",
        "  is a model per channel. Combined afterwards, the weak channels cost accuracy with the time features",
        f"  (worst split: soft vote {low('time', 'soft vote')}, chosen channel {low('time', 'chosen channel')}: a",
        "  channel that is perfect on the two training recordings can still be the wrong one), less with all",
        f"  features ({low('all', 'soft vote')} and {low('all', 'chosen channel')}). With one recording per class",
        "  and load, a model may also be learning differences between recording sessions; more recordings per",
        "  class would tell.",
        "- The models report a large share of the test windows as out of distribution (`unknown`): the test",
        "  loads are other operating points, and the OOD detector sees that. For a deployment that is the honest",
        f"  answer until recordings at those loads are added; on channel {best} the most probable state is right.",
        f"- Without any broken recording (section 2), channel {best}'s healthy baseline of some loads flags the",
        "  broken windows of the others: balanced accuracy "
        + " and ".join(f"{v:.3f} ({k})" for k, v in ba.items())
        + ". The broken-tooth",
        "  windows are lower in level and *less* impulsive than the healthy ones (median z "
        + "; ".join(", ".join(f"{f} {v:+.1f}" for f, v in zz.items()) for zz in z.values())
        + "): in this",
        "  data set the healthy recordings are the more impulsive ones, the opposite of the textbook picture. The",
        "  load moves the level of the healthy windows too (median RMS z "
        + " and ".join(f"{v:+.1f}" for v in zh.values())
        + "), which is what the false alarms",
        "  come from.",
    ]
    if "skipped" in syn:
        return lines
    return lines + [
        "- The synthetic-trained model meets a different gearbox, sensor position, unit and possibly sampling",
        "  rate (section 3). Its out-of-distribution flag fires for "
        + (_share_range(real_ood) + " of the real windows" if real_ood else "the real windows")
        + (f", against {full['synthetic_ood_fraction']:.1%}" if "synthetic_ood_fraction" in full else "")
        + " of its own synthetic data: the flag does its job, and `diagnose()` answers `unknown` for these",
        "  windows. What is unlike the training data: the TSA features at the assumed speed and tooth count, and,",
        "  without any assumption, the crest factor (the real signals are much more impulsive). The simulator has",
        "  no bearing, shaft or second-stage excitation and no sensor transfer path.",
    ]


def run_realdata(
    data: Path,
    out: Path,
    *,
    sample_rate_hz: float = 20000.0,
    window_s: float = 0.5,
    shaft_hz: float = 30.0,
    teeth: int = 55,
    synthetic_model: Path | None = None,
    workers: int | None = None,
    specs_dir: Path = Path("examples/specs"),
    doc: Path | None = None,
) -> dict:
    """Run the whole check; writes ``out/realdata.json`` (and the Markdown report ``doc``), returns the results.

    Parameters
    ----------
    data : Path
        Folder with the SpectraQuest ``h30hz*.csv.gz`` and ``b30hz*.csv.gz`` files.
    out : Path
        Working folder (recordings, models, synthetic dataset, ``realdata.json``); created.
    sample_rate_hz : float
        Sampling rate of the CSVs (not stated by the sources; 20 kHz is an assumption).
    window_s : float
        Window length (s), no overlap.
    shaft_hz, teeth : float, int
        Shaft speed (nominal) and tooth count (assumed) for the TSA features.
    synthetic_model : Path, optional
        Folder of an acceleration model; by default one is generated and trained in ``out``.
    workers : int, optional
        Local worker processes for the synthetic dataset (default: all cores).
    specs_dir : Path
        Folder holding ``realdata_synthetic.toml`` (only read when ``synthetic_model`` is not given).
    doc : Path, optional
        Write the Markdown report here.

    Returns
    -------
    dict
        ``files``, ``windows``, ``supervised`` (:func:`supervised_results`), ``zero_shot``
        (:func:`zero_shot_results`), ``synthetic``, ``assumptions``, and ``real`` (the older summary: per
        feature set and channel, train 0/10/20 -> 30/40 and the leave-one-load-out mean).

    Raises
    ------
    InputNotFound
        The data folder, the specs folder, the spec file or the report's folder does not exist.
    """
    data, out = Path(data), Path(out)
    if not data.is_dir():
        raise InputNotFound(f"{data}: no such data folder (--data)")
    spec_path = None if synthetic_model else _synthetic_spec(Path(specs_dir))
    if doc is not None and not Path(doc).parent.is_dir():
        raise InputNotFound(f"{Path(doc).parent}: no such folder for the report (--doc)")
    t0 = time.perf_counter()
    out.mkdir(parents=True, exist_ok=True)
    settings = _Settings(out, sample_rate_hz, window_s, shaft_hz, teeth)
    files = import_recordings(data, out, sample_rate_hz)
    try:
        windows, sets, skipped = read_windows(files, window_s, shaft_hz, teeth), SETS, None
    except InvalidInput as exc:  # e.g. the mesh harmonics above Nyquist at the assumed rate: time features only
        windows, sets = read_windows(files, window_s, shaft_hz, teeth, sets=("time",)), ("time",)
        skipped = f"all features cannot be computed at these assumptions ({exc})"
    sup = supervised_results(files, windows, out, settings, sets)
    zs = zero_shot_results(files, windows)
    if skipped is None:
        model_dir = Path(synthetic_model) if synthetic_model else _train_synthetic(out, workers, spec_path)
        syn = synthetic_model_results(files, windows, model_dir, out)
    else:
        syn = {"skipped": skipped}
    elapsed = time.perf_counter() - t0
    results = {
        "files": files,
        "windows": sum(windows[(f["file"], "a1", "time")].n_windows for f in files),
        "supervised": sup,
        "zero_shot": zs,
        "real": _compat(sup),
        "synthetic": syn,
        "assumptions": {
            "sample_rate_hz": sample_rate_hz,
            "shaft_hz": shaft_hz,
            "teeth": teeth,
            "window_s": window_s,
            "unit": "unknown",
        },
    }
    (out / "realdata.json").write_text(json.dumps(results, indent=2, sort_keys=True) + "\n")
    if doc is not None:
        Path(doc).write_text(_markdown(settings, files, windows, sup, zs, syn, elapsed), encoding="utf-8")
    return results
