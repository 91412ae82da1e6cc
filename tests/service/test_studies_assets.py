"""``gearcm study assets`` (service/studies/assets.py) on a tiny configuration, without any external data.

The study is run once per module, in this process (``workers=1``), on a small asset (1 s records, the smallest
commissioning the service accepts) and a fake SpectraQuest folder written here from simulated signals, so that
every section runs, including the real-data one. What is checked is what the study promises whatever the sizes:
the counts it was asked for, the envelope answers (exact by construction: an input outside the asset's envelope
is always ``unknown``), the phase reference of the evidence records, the baseline from the healthy recordings
of the baseline loads only, and the report. The figures themselves are not checked: at these sizes they are
noise (the repository's report, docs/assets-evaluation.md, is a full run).
"""

from __future__ import annotations

import argparse
import ast
import dataclasses
import gzip
import json
import math
from pathlib import Path

import numpy as np
import pytest

import simcore
from service.assets.commission import MIN_N_SIGNALS
from service.cli import studies
from service.exceptions import InputNotFound
from service.studies import assets as study

ROOT = Path(__file__).resolve().parents[2]
#: Seconds of every fake SpectraQuest file: 4 windows of the real asset's 0.5 s records, so that the smaller
#: baseline (2 files) has the 5 level rows the baseline's nearest-neighbour levels need and more.
FAKE_FILE_S = 2.0
FAKE_RATE_HZ = 20000.0


def _fake_spectraquest(folder: Path) -> None:
    """h30hz{L}.csv.gz / b30hz{L}.csv.gz like the real folder: header a1..a4, one row per sample; healthy gear
    and a 2 mm crack, simulated acceleration at the nominal 1800 r/min with 20 dB noise, a little louder per
    load (the real files' levels move with the load too)."""
    folder.mkdir()
    base = simcore.preset("extended")
    for k, load in enumerate(study.REAL_DIRECTIONS[0][0] + study.REAL_DIRECTIONS[0][1]):
        for label, crack_mm in (("h", 0.0), ("b", 2.0)):
            sc = dataclasses.replace(
                base,
                operating=simcore.Operating(speed_rpm=study.REAL_SPEED_RPM, torque_nm=500.0 + 5.0 * load),
                faults=simcore.FaultState(cracks=(simcore.Crack(crack_mm * 1e-3),) if crack_mm else ()),
                sensor=dataclasses.replace(base.sensor, duration_s=FAKE_FILE_S, snr_db=20.0, seed=10 * k + len(label)),
            )
            x = simcore.simulate(sc)["acceleration_y"]
            cols = np.column_stack([x, 0.5 * x, -x, 2.0 * x])
            with gzip.open(folder / f"{label}30hz{load}.csv.gz", "wt") as f:
                f.write("a1,a2,a3,a4\n")
                np.savetxt(f, cols, fmt="%.6g", delimiter=",")


TINY = study.StudyConfig(
    asset={"name": "tiny asset", "sensor": {"record_s": 1.0}},
    n_signals=MIN_N_SIGNALS,
    test_signals=40,
    ood_signals=2,
    healthy_trials=2,
    cracked_trials=1,
    n_records=4,
    checkpoints=(1, 4),
    workers=1,
    real_n_signals=MIN_N_SIGNALS,
)


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    """The study run once on :data:`TINY` with a fake data folder: (results, report text, out folder)."""
    root = tmp_path_factory.mktemp("assets-study")
    _fake_spectraquest(root / "data")
    cfg = dataclasses.replace(TINY, data=root / "data")
    doc = root / "assets-evaluation.md"
    result = study.run_assets_study(root / "out", cfg, doc=doc)
    return result, doc.read_text(encoding="utf-8"), root / "out"


def test_the_counts_are_the_configured_ones(tiny):
    """Every section measured as many records and trials as it was asked for."""
    result, _, _ = tiny
    assert result.commissioning["n_signals"] == MIN_N_SIGNALS
    h = result.hidden_test
    assert h["n_records"] == TINY.test_signals
    assert sum(g["n"] for g in h["by_snr"].values()) == TINY.test_signals
    assert set(h["by_snr"]) <= set(study.SNR_KEYS)
    assert 0.0 <= h["snr_ge_20"]["macro_f1"] <= 1.0
    conditions = result.envelope["out_of_envelope"]
    assert [c["input"] for c in conditions] == ["speed_rpm"] * 4 + ["torque_nm"] * 2 + ["sample_rate_hz"]
    assert all(c["n"] == TINY.ood_signals for c in conditions)
    gears = result.evidence["by_gear"]
    assert list(gears) == ["healthy", "0.5 mm", "0.75 mm", "1 mm"]
    assert [g["n"] for g in gears.values()] == [TINY.healthy_trials] + [TINY.cracked_trials] * 3
    for g in gears.values():
        assert set(g["checkpoints"]) == {"1", "4"}
        assert sum(g["record_states"].values()) == g["n"] * TINY.n_records


def test_out_of_envelope_inputs_are_unknown_with_a_named_reason(tiny):
    """An input outside the asset's envelope is always answered ``unknown`` (ingest's first step), with a reason
    that names the input and the asset's range: 100 % by construction, at any size. The speeds are the
    envelope's width times 0.5 and 0.25 outside each end (300, 350, 650, 700 r/min for 400–600), the torques
    ±35 % of its middle."""
    result, _, _ = tiny
    env = result.envelope
    assert env["unknown_named_all"] == 1.0
    values = [c["value"] for c in env["out_of_envelope"]]
    assert values[:4] == pytest.approx([300.0, 350.0, 650.0, 700.0])
    assert values[4:6] == pytest.approx([0.65 * 588.0, 1.35 * 588.0])
    assert values[6] == pytest.approx(25600.0)
    speed = env["out_of_envelope"][0]["example_reason"]
    assert "speed_rpm 300" in speed and "400–600 r/min" in speed


def test_evidence_records_carry_their_start_angle(tiny):
    """Every evidence record is averaged with its start angle (``phase_source`` ``start_angle``), not aligned
    by cross-correlation: the study gives the angle of every record."""
    result, _, _ = tiny
    for g in result.evidence["by_gear"].values():
        assert set(g["phase_sources"]) == {"start_angle"}


def test_start_angle_is_the_tacho_convention():
    """The angle the study gives a record's first sample is the tacho's: at the samples where simcore's
    tachometer rises (tooth 0 entering contact, angle 0), the angle the study computes for that sample is 0 mod
    2π to within the one sample's rotation (2π·f_shaft/fs) that the sampled edge is uncertain by."""
    base = simcore.preset("extended")
    speed = 487.3
    sc = dataclasses.replace(
        base,
        operating=simcore.Operating(speed_rpm=speed, torque_nm=588.0),
        sensor=dataclasses.replace(base.sensor, duration_s=1.0, snr_db=None),
    )
    sig = simcore.simulate(sc)
    fs = sig.sample_rate_hz
    tacho = sig["tacho"]
    edges = np.flatnonzero((tacho[1:] > 2.5) & (tacho[:-1] <= 2.5)) + 1
    assert edges.size >= 7  # 8.1 revolutions in 1 s
    t0 = round(sc.sensor.settle_s * fs) / fs
    step = 2.0 * math.pi * speed / 60.0 / fs
    for k in edges:
        angle = study._start_angle(speed / 60.0, t0 + k / fs)
        assert min(angle, 2.0 * math.pi - angle) <= step


def test_real_data_baseline_is_the_healthy_recordings_of_the_baseline_loads(tiny):
    """With a data folder, each direction is commissioned on the healthy recordings of its baseline loads
    only, and tests every window (4 of 0.5 s per 2 s file) of the other loads, healthy and broken."""
    result, _, _ = tiny
    directions = result.real["directions"]
    assert list(directions) == ["healthy 0/10/20 -> test 30/40", "healthy 30/40 -> test 0/10/20"]
    first, second = directions.values()
    assert first["baseline"]["source"] == "recordings"
    assert first["baseline"]["recording_ids"] == [f"healthy-load{v:02d}-a1" for v in (0, 10, 20)]
    assert second["baseline"]["recording_ids"] == [f"healthy-load{v:02d}-a1" for v in (30, 40)]
    windows = int(FAKE_FILE_S / TINY.real_record_s)
    assert (first["broken_windows"], first["healthy_windows"]) == (2 * windows, 2 * windows)
    assert (second["broken_windows"], second["healthy_windows"]) == (3 * windows, 3 * windows)
    assert 0.0 <= first["balanced_accuracy"] <= 1.0


def test_report_and_json(tiny):
    """The report has every section, the command that reproduces the run, the run time and load; the JSON holds
    the same sections."""
    result, text, out = tiny
    for header in ("## Targets", "## 1. Commissioning", "## 2. Hidden test", "## 3. The envelope",
                   "## 4. Accumulated evidence", "## 5. Real recordings"):  # fmt: skip
        assert header in text
    assert "gearcm study assets --out /tmp/gearcm-assets --n-signals 200" in text
    assert "--data DATA_DIR" in text and "--spec ASSET_SPEC" in text
    assert "Load average" in text and "Run time" in text
    saved = json.loads((out / "assets-study.json").read_text(encoding="utf-8"))
    assert set(saved) == {"config", "commissioning", "hidden_test", "envelope", "evidence", "real", "machine"}
    assert saved["config"]["n_records"] == TINY.n_records


def test_missing_folders_are_named_before_any_work(tmp_path):
    """A missing report folder or data folder fails with the option's name, before anything is written."""
    with pytest.raises(InputNotFound, match="--doc"):
        study.run_assets_study(tmp_path / "o", TINY, doc=tmp_path / "nowhere" / "r.md")
    with pytest.raises(InputNotFound, match="--data"):
        study.run_assets_study(tmp_path / "o", dataclasses.replace(TINY, data=tmp_path / "no-data"))
    assert not (tmp_path / "o").exists()


@pytest.fixture
def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="gearcm")
    studies.register(p.add_subparsers(dest="command"))
    return p


def test_cli_defaults_are_the_full_study(parser):
    """``gearcm study assets`` without options is the full study (StudyConfig's defaults) into
    /tmp/gearcm-assets, writing docs/assets-evaluation.md."""
    a = parser.parse_args(["study", "assets"])
    d = study.StudyConfig()
    assert a.func is studies._assets
    assert (a.out, a.doc, a.spec, a.data) == (Path("/tmp/gearcm-assets"), Path("docs/assets-evaluation.md"), None, None)
    assert (a.n_signals, a.test_signals, a.ood_signals) == (d.n_signals, d.test_signals, d.ood_signals)
    assert (a.healthy_trials, a.cracked_trials, a.records) == (d.healthy_trials, d.cracked_trials, d.n_records)
    assert (a.sample_rate_hz, a.real_record_s, a.real_channel) == (20000.0, 0.5, "a1")


def test_cli_options(parser, tmp_path):
    """Every documented option reaches the namespace with its type; a trial count of 0 is refused (a rate over
    no trials has no meaning)."""
    a = parser.parse_args(
        ["study", "assets", "--out", str(tmp_path), "--n-signals", "400", "--test-signals", "100",
         "--healthy-trials", "10", "--cracked-trials", "5", "--records", "4", "--workers", "1",
         "--data", "d", "--sample-rate-hz", "25600", "--real-channel", "a2", "--doc", "r.md"]
    )  # fmt: skip
    assert (a.out, a.n_signals, a.test_signals, a.healthy_trials) == (tmp_path, 400, 100, 10)
    assert (a.cracked_trials, a.records, a.workers, a.data) == (5, 4, 1, Path("d"))
    assert (a.sample_rate_hz, a.real_channel, a.doc) == (25600.0, "a2", Path("r.md"))
    with pytest.raises(SystemExit):
        parser.parse_args(["study", "assets", "--healthy-trials", "0"])


def test_study_module_does_not_parse_arguments():
    """Like the other studies: no argparse and no repository lookup through ``__file__`` in the study."""
    tree = ast.parse((ROOT / "service" / "studies" / "assets.py").read_text(encoding="utf-8"))
    mods = {a.name for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names}
    mods |= {n.module for n in ast.walk(tree) if isinstance(n, ast.ImportFrom) and n.module}
    assert not any(m == "argparse" or m.startswith("argparse.") for m in mods)
    assert "__file__" not in {n.id for n in ast.walk(tree) if isinstance(n, ast.Name)}
