"""Training on labelled recordings: ``gearcm train --recordings`` and ``POST /v1/models`` with ``recording_ids``.

The recordings are tiny synthetic CSVs imported with ``import_csv(..., label=...)``, the path a user takes with
``gearcm import --label``: 3 s at 4 kHz, two channels, at three "loads" (amplitude x1, x1.5, x2). Channel a1 is a
50 Hz tone plus Gaussian noise; on the "broken" recordings it also carries an impulse every 40 ms, three times
the tone's amplitude, which raises kurtosis and crest factor whatever the load; channel a2 is noise only. The
classes are separable on a1 at every load, so a model that works must get every held-out recording right; the
tests check the plumbing (files, card, held-out split by recording, errors), which is what they are for.
"""

from __future__ import annotations

import json
import shutil
import time
from pathlib import Path

import numpy as np
import pytest

from classifier import TIME_FEATURES, GearStateModel, load_model
from service.cli.main import main
from service.exceptions import InvalidInput
from service.models.recordings import LABEL_STATES, read_recording, state_of_label, train_from_recordings
from service.recording import import_csv
from tests.service.conftest import problem

RATE = 4000.0
LOADS = (1.0, 1.5, 2.0)


def write_csv(path: Path, label: str, load: float, seed: int, rate: float = RATE, seconds: float = 3.0) -> None:
    """A two-channel CSV as described in the module docstring."""
    rng = np.random.default_rng(seed)
    t = np.arange(int(seconds * rate)) / rate
    a1 = load * (np.sin(2 * np.pi * 50 * t) + 0.3 * rng.standard_normal(t.size))
    if label == "broken":
        a1[(np.arange(t.size) % int(0.04 * rate)) == 0] += 3.0 * load
    a2 = 0.2 * load * rng.standard_normal(t.size)
    np.savetxt(path, np.column_stack([a1, a2]), delimiter=",", header="a1,a2", comments="", fmt="%.6g")


def make_recordings(folder: Path, labels=("healthy", "broken"), rate: float = RATE) -> list[Path]:
    folder.mkdir(parents=True, exist_ok=True)
    out = []
    for k, (label, load) in enumerate((lab, load) for lab in labels for load in LOADS):
        csv = folder / f"{label}-{load:g}.csv"
        write_csv(csv, label, load, seed=k, rate=rate)
        target = folder / f"upload-{label}-{load:g}.mcap"
        import_csv(csv, target, sample_rate_hz=rate, label=label, speed_rpm=1500.0, torque_nm=100.0 * load)
        csv.unlink()
        out.append(target)
    return out


@pytest.fixture(scope="module")
def recordings(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("recordings")
    make_recordings(folder)
    return folder


@pytest.fixture(scope="module")
def trained(recordings, tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("rec-model") / "m"
    code = main(["train", "--recordings", str(recordings), "--out", str(out), "--channel", "a1", "--window-s", "0.5"])
    assert code == 0
    return out


def test_label_mapping():
    """The labels gearcm import writes map to the classifier's states; case and blanks do not matter."""
    assert [state_of_label(v, "f") for v in ("healthy", " Good", "OK", "normal")] == ["normal"] * 4
    assert [state_of_label(v, "f") for v in ("broken", "Cracked", "crack", "chipped")] == ["cracked"] * 4
    assert state_of_label("worn", "f") == "worn" and state_of_label("compound", "f") == "compound"
    assert set(LABEL_STATES.values()) == {"normal", "cracked", "worn", "compound"}
    with pytest.raises(InvalidInput, match=r"f\.mcap: label 'rusty' is not a known gear condition"):
        state_of_label("rusty", "f.mcap")


def test_cli_writes_model_card_and_service_info(recordings, trained):
    """The model folder holds a loadable logistic model on the time features, a card naming every recording with
    its label and state, the window length, channel, feature set, estimator, label mapping and envelope (rate,
    quantity, unit, the speed 1500 r/min and torques 100-200 N·m the recordings state), and service.json with the
    feature set and no tooth count (the time features need none)."""
    model = load_model(trained / "model.skops")
    assert isinstance(model, GearStateModel) and model.estimator == "logistic"
    assert model.features_ == tuple(TIME_FEATURES) and tuple(model.classes_) == ("normal", "cracked")
    assert model.quantity == "acceleration"
    card = json.loads((trained / "model_card.json").read_text())
    data = card["training_data"]["dataset"]
    assert data["source"] == "recordings"
    options = (data["window_s"], data["channel"], data["feature_set"], data["estimator"])
    assert options == (0.5, "a1", "time", "logistic")
    assert {(r["label"], r["state"]) for r in data["recordings"]} == {("healthy", "normal"), ("broken", "cracked")}
    assert all(r["windows"] == 6 for r in data["recordings"])  # 3 s in windows of 0.5 s
    assert len(data["recordings"]) == 6 and all(len(r["sha256"]) == 64 for r in data["recordings"])
    assert data["label_mapping"]["broken"] == "cracked"
    env = card["envelope"]
    assert env == data["envelope"]
    assert (env["sample_rate_hz"], env["quantity"], env["unit"]) == (RATE, "acceleration", "m/s^2")
    assert env["speed_rpm"] == [1500.0, 1500.0] and env["torque_nm"] == [100.0, 200.0]
    service = json.loads((trained / "service.json").read_text())
    assert service["feature_set"] == "time" and service["teeth_pinion"] is None and service["channel"] == "a1"
    assert "LogisticRegression" in (trained / "model_card.md").read_text()


def test_held_out_metrics_are_by_recording(trained):
    """Every recording is held out exactly once, whole: the per-recording entries name each of the 6 recordings
    once, their windows add up to the 36 windows of the confusion matrix, and each fold's model had both states
    to learn from. The classes are separable (module docstring), so every held-out recording is right."""
    m = json.loads((trained / "model_card.json").read_text())["metrics_held_out"]
    assert m["split"]["by"] == "recording" and m["split"]["not_evaluated"] == []
    names = [r["recording"] for r in m["per_recording"]]
    assert sorted(names) == sorted(f"upload-{lab}-{load:g}" for lab in ("healthy", "broken") for load in LOADS)
    assert sum(r["windows"] for r in m["per_recording"]) == m["n_samples"] == 36
    assert sum(map(sum, m["confusion_matrix"])) == 36 and m["labels"] == ["normal", "cracked"]
    assert all(r["states_in_training"] == ["normal", "cracked"] for r in m["per_recording"])
    assert m["accuracy"] == 1.0 and m["macro_f1"] == 1.0


def test_model_diagnoses_a_fresh_recording(trained, tmp_path):
    """A recording the model never saw, at a load between the training ones (x1.25), through the same windows
    and features: every window of the broken one is diagnosed cracked, every window of the healthy one normal."""
    model = load_model(trained / "model.skops")
    for label, state in (("healthy", "normal"), ("broken", "cracked")):
        write_csv(tmp_path / "x.csv", label, 1.25, seed=99)
        import_csv(tmp_path / "x.csv", tmp_path / f"{label}.mcap", sample_rate_hz=RATE, label=label)
        rec = read_recording(tmp_path / f"{label}.mcap", channel="a1", window_s=0.5)
        for row in rec.X:
            d = model.diagnose(dict(zip(rec.feature_names, row, strict=True)), "acceleration")
            assert d.predicted_state == state


def test_all_features_need_teeth_and_record_them(tmp_path):
    """features='all' computes every feature (25 columns) with the given teeth and shaft speed and writes the
    teeth to service.json; at 8 kHz the 3rd mesh harmonic of 20 teeth at 25 Hz plus 3 sidebands (1575 Hz) is
    below Nyquist. Without teeth it is an error that says what to give."""
    folder = make_recordings(tmp_path / "rec", rate=8000.0)[0].parent
    with pytest.raises(InvalidInput, match="needs teeth"):
        train_from_recordings([folder], tmp_path / "x", channel="a1", features="all")
    card = train_from_recordings(
        [folder], tmp_path / "m", channel="a1", window_s=0.5, features="all", teeth=20, shaft_hz=25.0
    )
    assert len(card["features"]) == 25 and card["training_data"]["dataset"]["teeth"] == 20
    assert json.loads((tmp_path / "m" / "service.json").read_text())["teeth_pinion"] == 20


def test_cli_errors_are_one_line(recordings, tmp_path, capsys):
    """Each mistake is exit code 2 and one line naming it: two channels and no --channel; a recording with an
    unknown label (named with the file); recordings of one state only; a dataset option with --recordings; both
    a dataset and --recordings; a recordings-only option with a dataset; a missing path; an empty folder."""
    out = str(tmp_path / "m")

    def err(args) -> str:
        assert main(["train", *args, "--out", out]) == 2
        text = capsys.readouterr().err.strip()
        assert "\n" not in text and text.startswith("error:")
        return text

    assert "choose one (--channel)" in err(["--recordings", str(recordings)])
    odd = tmp_path / "odd"
    odd.mkdir()
    write_csv(tmp_path / "r.csv", "healthy", 1.0, seed=5)
    import_csv(tmp_path / "r.csv", odd / "rusty.mcap", sample_rate_hz=RATE, label="rusty")
    text = err(["--recordings", str(odd / "rusty.mcap"), "--channel", "a1"])
    assert "rusty.mcap" in text and "'rusty'" in text
    healthy = sorted(recordings.glob("upload-healthy-*.mcap"))
    assert "at least 2 gear states" in err(["--recordings", *map(str, healthy), "--channel", "a1"])
    assert "--quantity apply to a dataset" in err(["--recordings", str(recordings), "--quantity", "acceleration"])
    assert "not both" in err([str(tmp_path), "--recordings", str(recordings)])
    assert "--channel apply to --recordings" in err([str(tmp_path), "--channel", "a1"])
    assert "no such recording or folder" in err(["--recordings", str(tmp_path / "nothing-here")])
    (tmp_path / "empty").mkdir()
    assert "holds no .mcap recording" in err(["--recordings", str(tmp_path / "empty")])


def test_missing_label_and_short_recordings(tmp_path):
    """A recording without a label, and one shorter than a window, are errors naming the file and the fix."""
    write_csv(tmp_path / "r.csv", "healthy", 1.0, seed=6, seconds=0.2)
    import_csv(tmp_path / "r.csv", tmp_path / "nolabel.mcap", sample_rate_hz=RATE)
    with pytest.raises(InvalidInput, match=r"nolabel\.mcap: no label.*--label"):
        read_recording(tmp_path / "nolabel.mcap", channel="a1")
    import_csv(tmp_path / "r.csv", tmp_path / "short.mcap", sample_rate_hz=RATE, label="healthy")
    with pytest.raises(InvalidInput, match=r"short\.mcap: channel a1 is shorter than one window of 1 s"):
        read_recording(tmp_path / "short.mcap", channel="a1", window_s=1.0)


def wait_job(c, path: str, timeout_s: float = 120.0) -> dict:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        job = c.get(path).json()
        if job["state"] not in ("queued", "running"):
            return job
        time.sleep(0.3)
    raise AssertionError(f"{path} still {job['state']} after {timeout_s} s: {job}")


def test_api_trains_on_catalog_recordings(make_server, tmp_path, recordings):
    """``POST /v1/models`` with ``recording_ids`` of the service's catalog runs a training job (202) whose model
    joins the registry with a recordings card; an unknown recording is 404, a body mixing the two kinds of
    training is 422."""
    data = tmp_path / "data"
    (data / "recordings").mkdir(parents=True)
    for f in recordings.glob("*.mcap"):
        shutil.copy(f, data / "recordings" / f.name)
    ids = sorted(f.name[: -len(".mcap")] for f in recordings.glob("*.mcap"))
    s = make_server(data_dir=data)
    with s.client() as c:
        r = c.post("/v1/models", json={"recording_ids": ids, "channel": "a1", "window_s": 0.5, "model_id": "rec"})
        assert r.status_code == 202, r.text
        job = wait_job(c, f"/v1/models/jobs/{r.json()['id']}")
        assert job["state"] == "succeeded", job
        assert job["result"]["model_id"] == "rec" and job["result"]["accuracy"] == 1.0
        card = c.get("/v1/models/rec").json()["card"]
        assert card["training_data"]["dataset"]["source"] == "recordings"
        assert card["metrics_held_out"]["split"]["by"] == "recording"
        body = problem(c.post("/v1/models", json={"recording_ids": ["upload-nothing"]}), 404)
        assert "upload-nothing" in body["detail"]
        problem(c.post("/v1/models", json={"recording_ids": ids, "dataset_id": "d1"}), 422)
