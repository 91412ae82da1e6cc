"""Independent reader check: files written by gearcm read without errors in the TypeScript @mcap/core readers
(the ones Foxglove uses), with the schemas, channels, message counts and time order the Python side wrote.

Needs node and npm; ``npm ci`` (the versions pinned in package-lock.json) runs once in tests/node if
node_modules is missing (the npm registry must be reachable then). Without node or npm the tests are
skipped with the reason.
"""

from __future__ import annotations

import json
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from service.recording import RecordingReader, RecordingWriter, write_signal
from service.recording import schemas as s
from simcore.signal import Channel, Signal

NODE_DIR = Path(__file__).resolve().parents[1] / "node"
NS = 1_000_000_000


@pytest.fixture(scope="module")
def node_checker() -> Path:
    """The check script, with its npm dependencies installed."""
    node, npm = shutil.which("node"), shutil.which("npm")
    if node is None or npm is None:
        pytest.skip("node/npm not installed: the independent @mcap/core check needs them")
    modules = NODE_DIR / "node_modules"
    if not all((modules / name).is_dir() for name in ("@mcap/core", "@mcap/support", "protobufjs")):
        command = [npm, "ci", "--no-audit", "--no-fund"]  # the versions of package-lock.json
        done = subprocess.run(command, cwd=NODE_DIR, capture_output=True, text=True, timeout=600)
        if done.returncode != 0:
            pytest.skip(f"npm install failed in {NODE_DIR}: {done.stderr[-2000:]}")
    return NODE_DIR / "check_mcap.mjs"


def run_checker(script: Path, mcap_path: Path) -> dict:
    done = subprocess.run(
        ["node", str(script), str(mcap_path)], cwd=NODE_DIR, capture_output=True, text=True, timeout=120
    )
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout)


def make_signal() -> Signal:
    """1.23 s of four channels at 20 kHz (the simulator's layout); the last block of each is partial."""
    fs, n = 20000.0, 24600
    rng = np.random.default_rng(0)
    t = np.arange(n) / fs
    channels = {
        "displacement_y": Channel("displacement_y", "displacement", "m", 1e-6 * np.sin(2 * np.pi * 60 * t)),
        "acceleration_y": Channel("acceleration_y", "acceleration", "m/s^2", rng.standard_normal(n)),
        "dte": Channel("dte", "transmission_error", "m", 1e-7 * np.cos(2 * np.pi * 600 * t)),
        "tacho": Channel("tacho", "tachometer", "V", np.where(t % 0.04 < 0.0005, 5.0, 0.0)),
    }
    labels = {"state": "normal", "speed_rpm": 1500.0, "torque_nm": 100.0, "seed": 3}
    return Signal(fs, channels, labels, {"gear": {"z1": 25}})


def test_write_signal_reads_in_mcap_core(tmp_path, node_checker):
    """The indexed and the streaming @mcap/core readers both read a write_signal file completely: the same
    schemas (protobuf vibration blocks, jsonschema operating state), the channels with their schema names and
    encodings, per-topic message counts equal to what the Python reader reports (13 blocks of 0.1 s per
    channel), every message decoded (protobufjs from the stored FileDescriptorSet, as Foxglove does; JSON)
    with all 24600 samples of each channel, non-decreasing log times in file order, zstd chunks and the
    three gearcm metadata records."""
    sig = make_signal()
    path = tmp_path / "signal.mcap"
    write_signal(path, sig, start_time_ns=2 * NS, chunk_size=128 * 1024)

    reader = RecordingReader(path)
    python_counts: dict[str, int] = {}
    for topic in reader.topics():
        python_counts[topic] = sum(1 for _ in reader.iter_topic(topic))
    expected_channels = {
        **{s.vibration_topic(name): s.VIBRATION_BLOCK for name in sig.channels},
        s.TOPIC_OPERATING_STATE: s.OPERATING_STATE,
    }
    assert reader.topics() == expected_channels
    assert python_counts == dict.fromkeys(expected_channels, 13)

    result = run_checker(node_checker, path)
    for part in ("indexed", "stream"):
        checked = result[part]
        assert "error" not in checked, checked
        assert {(x["name"], x["encoding"]) for x in checked["schemas"]} == {
            (s.VIBRATION_BLOCK, "protobuf"),
            (s.OPERATING_STATE, "jsonschema"),
        }
        assert {c["topic"]: c["schema"] for c in checked["channels"]} == expected_channels
        assert {c["topic"]: c["messageEncoding"] for c in checked["channels"]} == {
            topic: "json" if topic == s.TOPIC_OPERATING_STATE else "protobuf" for topic in expected_channels
        }
        assert checked["messageCounts"] == python_counts
        assert checked["logTimesNonDecreasing"] and checked["allMessagesDecode"]
        assert checked["sampleCounts"] == {s.vibration_topic(name): sig.n_samples for name in sig.channels}
        assert checked["firstLogTime"] == str(2 * NS)
        assert int(checked["lastLogTime"]) == 2 * NS + 12 * NS // 10
        assert {"gearcm.labels", "gearcm.params", "gearcm.software"} <= set(checked["metadataNames"])
    assert result["stream"]["done"] is True
    assert result["indexed"]["chunkCompression"] == ["zstd"] and result["indexed"]["chunkCount"] > 1
    assert result["indexed"]["statisticsMessageCount"] == sum(python_counts.values())


def test_request_log_and_truncated_log_read_in_mcap_core(tmp_path, node_checker):
    """A request-log style file (vibration, features, diagnosis) reads in @mcap/core with all four schemas;
    cut short, the streaming reader still reads every complete chunk without error (done is false) and
    agrees with the Python reader's count of vibration blocks."""
    path = tmp_path / "log.mcap"
    rng = np.random.default_rng(1)
    with RecordingWriter(path, chunk_size=64 * 1024) as w:
        for k in range(5):
            t0 = k * 10 * NS
            with w.batch():
                w.write_vibration("acc", rng.standard_normal(20000), 20000.0, "acceleration", "g", t0)
                w.write_operating_state(t0, 1500.0, 50.0)
            w.write_features(
                t0 + NS, {"rms": 1.0, "kurtosis": 3.0}, {"rms": "g", "kurtosis": "1"}, t0, t0 + NS
            )
            w.write_diagnosis(
                t0 + NS,
                {
                    "state": "normal",
                    "probabilities": {"normal": 0.9, "cracked": 0.05, "worn": 0.03, "compound": 0.02},
                    "ood": False,
                    "severity": {"crack_length_m": None, "wear_cycles_log10": None},
                    "model_version": "test",
                },
            )
    full = run_checker(node_checker, path)["indexed"]
    assert {x["name"] for x in full["schemas"]} == set(s.SCHEMA_NAMES) - {s.VIBRATION_BLOCK_JSON}
    assert full["allMessagesDecode"] and full["sampleCounts"] == {"/vibration/acc": 5 * 20000}
    assert full["messageCounts"] == {
        "/vibration/acc": 50,
        "/operating_state": 5,
        "/features": 5,
        "/diagnosis": 5,
    }
    assert full["logTimesNonDecreasing"]

    data = path.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) * 2 // 3])
    stream = run_checker(node_checker, cut)["stream"]
    assert "error" not in stream and stream["done"] is False
    python_blocks = sum(1 for _ in RecordingReader(cut).iter_blocks())
    assert 0 < stream["messageCounts"]["/vibration/acc"] == python_blocks < 50
