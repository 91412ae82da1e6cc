"""``gearcm train`` and ``gearcm evaluate``: fit a gear-state model on a dataset folder or on labelled recordings,
or score one."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from service.exceptions import InvalidInput
from service.models.recordings import RECORDING_FEATURE_SETS
from service.models.training import FEATURE_SETS, MODEL_FILE

#: Options of ``gearcm train`` that only apply to recordings, and the ones that only apply to a dataset.
_RECORDING_ONLY = ("channel", "window_s", "shaft_hz", "teeth")
_DATASET_ONLY = ("quantity",)


def _flag(name: str) -> str:
    return "--" + name.replace("_", "-")


def _train(a: argparse.Namespace) -> int:
    if (a.dataset is None) == (a.recordings is None):
        raise InvalidInput("give a DATASET folder or --recordings DIR_OR_FILES..., not both or neither")
    if a.recordings is not None:
        return _train_recordings(a)
    wrong = [_flag(k) for k in _RECORDING_ONLY if getattr(a, k) is not None]
    if wrong:
        raise InvalidInput(f"{', '.join(wrong)} apply to --recordings, not to a dataset")
    from service.models.training import train

    extra = {} if a.estimator is None else {"estimator": a.estimator}
    card = train(a.dataset, a.out, features=a.features or "all", quantity=a.quantity, seed=a.seed, **extra)
    m = card["metrics_held_out"]
    print(
        f"wrote {Path(a.out) / MODEL_FILE} and model_card.json/.md: {len(card['features'])} features of "
        f"{card['quantity']}, held-out macro-F1 {m['macro_f1']:.3f}, accuracy {m['accuracy']:.3f} "
        f"({m['n_samples']} rows)"
    )
    return 0


def _train_recordings(a: argparse.Namespace) -> int:
    from service.models.recordings import train_from_recordings

    wrong = [_flag(k) for k in _DATASET_ONLY if getattr(a, k) is not None]
    if wrong:
        raise InvalidInput(f"{', '.join(wrong)} apply to a dataset, not to --recordings")
    features = a.features or "time"
    if features not in RECORDING_FEATURE_SETS:
        raise InvalidInput(f"--features {features}: recordings train on {' or '.join(RECORDING_FEATURE_SETS)}")
    card = train_from_recordings(
        a.recordings,
        a.out,
        channel=a.channel,
        window_s=1.0 if a.window_s is None else a.window_s,
        features=features,
        estimator=a.estimator or "logistic",
        shaft_hz=a.shaft_hz,
        teeth=a.teeth,
        seed=a.seed,
    )
    m = card["metrics_held_out"]
    data = card["training_data"]["dataset"]
    held = (
        f"held-out accuracy by recording {m['accuracy']:.3f}, macro-F1 {m['macro_f1']:.3f} ({m['n_samples']} "
        f"windows, {m['split']['folds']} folds)"
        if m.get("accuracy") is not None
        else "no held-out estimate (too few recordings per state)"
    )
    print(
        f"wrote {Path(a.out) / MODEL_FILE}, model_card.json/.md and service.json: {len(data['recordings'])} "
        f"recordings, {card['training_data']['n_samples']} windows of {data['window_s']:g} s on channel "
        f"{data['channel']}, {len(card['features'])} {features} features, {data['estimator']}; {held}"
    )
    return 0


def _evaluate(a: argparse.Namespace) -> int:
    from service.models.training import evaluate_model

    report = evaluate_model(a.model, a.dataset)
    text = json.dumps(report, indent=2, sort_keys=True) + "\n"
    if a.out:
        Path(a.out).parent.mkdir(parents=True, exist_ok=True)
        Path(a.out).write_text(text, encoding="utf-8")
    m = report["metrics"]
    per_snr = ", ".join(f"{k} dB {v['macro_f1']:.3f}" for k, v in report["by_snr_db"].items())
    warn = " (WARNING: this is the training dataset)" if report["same_spec_as_training"] else ""
    print(
        f"macro-F1 {m['macro_f1']:.3f}, accuracy {m['accuracy']:.3f} on {m['n_samples']} rows{warn}; "
        f"by SNR: {per_snr}" + (f"; report {a.out}" if a.out else ""),
        file=sys.stdout,
    )
    if not a.out:
        sys.stdout.write(text)
    return 0


def register(sub) -> None:
    t = sub.add_parser(
        "train",
        help="train a gear-state model on a dataset folder (features.parquet) or on labelled recordings",
        description="Train on a DATASET folder written by gearcm generate, or on labelled MCAP recordings "
        "(--recordings; the label is the one gearcm import --label writes: healthy/normal, broken/cracked, worn, "
        "compound). Recordings are cut into windows of one channel; the model card's held-out metrics are by "
        "recording.",
    )
    t.add_argument(
        "dataset", metavar="DATASET", nargs="?", default=None, help="dataset folder written by gearcm generate"
    )
    t.add_argument(
        "--recordings",
        nargs="+",
        default=None,
        metavar="DIR_OR_FILE",
        help="labelled .mcap recordings, or folders of them, instead of a dataset",
    )
    t.add_argument("--out", required=True, metavar="MODEL_DIR", help="model folder to write")
    t.add_argument(
        "--features",
        choices=sorted(set(FEATURE_SETS) | set(RECORDING_FEATURE_SETS)),
        default=None,
        help="dataset: all features (default), the 13 classic ones, the paper's three (rms, kurtosis, "
        "peak_to_peak) or the time-domain four; recordings: time (default: rms, kurtosis, peak_to_peak, "
        "crest_factor, no speed or teeth needed) or all (needs --teeth and the shaft speed)",
    )
    t.add_argument(
        "--estimator",
        choices=("logistic", "hgb"),
        default=None,
        help="the classifier: gradient-boosted trees (default for a dataset) or logistic regression on the "
        "signed log of the features (default for recordings: it extrapolates from a few operating points)",
    )
    t.add_argument("--channel", default=None, help="recordings: the vibration channel (needed if they have several)")
    t.add_argument("--window-s", type=float, default=None, help="recordings: window length (s), no overlap; default 1")
    t.add_argument(
        "--shaft-hz",
        type=float,
        default=None,
        help="recordings, --features all: pinion shaft speed (Hz), if the recordings do not say it",
    )
    t.add_argument("--teeth", type=int, default=None, help="recordings, --features all: pinion teeth")
    t.add_argument(
        "--quantity",
        choices=("displacement", "acceleration"),
        default=None,
        help="check that the dataset's features are of this quantity",
    )
    t.add_argument("--seed", type=int, default=0, help="seed of the held-out split and the model")
    t.set_defaults(func=_train)
    e = sub.add_parser("evaluate", help="metrics of a trained model on another dataset folder")
    e.add_argument("model", metavar="MODEL", help="model folder (or .skops file) written by gearcm train")
    e.add_argument("dataset", metavar="DATASET", help="dataset folder written by gearcm generate")
    e.add_argument("--out", metavar="REPORT_JSON", default=None, help="write the JSON report here")
    e.set_defaults(func=_evaluate)
