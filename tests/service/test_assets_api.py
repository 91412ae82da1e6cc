"""The asset routes end to end, against a real uvicorn server, and the ``gearcm asset`` verbs against it.

What is checked and why: the routes answer what docs/assets.md promises (201 + Location, pages with
``X-Total-Count`` and ``Link``, the history schema, 204 on delete); the three record encodings agree (the same
samples give the same features, as for ``POST /v1/diagnose``); every bad request is a problem document naming
the field (unknown asset 404, bad spec 422 naming ``sensor.sample_rate_hz``, bad body 422/415) and leaves
everything stored as it was; the CLI prints errors as one line.
"""

from __future__ import annotations

import pytest
from numpy.testing import assert_allclose

from service.assets import AssetStore
from tests.service.conftest import MODEL_ID, ServiceProcess, displacement, install_model, problem

OCTET = {"content-type": "application/octet-stream"}
Q = {"speed_rpm": 500, "torque_nm": 587}


@pytest.fixture(scope="module")
def srv(tmp_path_factory, trained_model):
    """One ``gearcm serve`` for the module, with the session's model; every test makes its own assets."""
    d = tmp_path_factory.mktemp("asset-data")
    install_model(d, trained_model)
    s = ServiceProcess(d).start()
    yield s
    s.stop()


def _commissioned(srv, c, **spec) -> str:
    """A new asset whose model is the session's test model (set in the store, as commissioning would)."""
    r = c.post("/v1/assets", json={"name": "rig", **spec})
    assert r.status_code == 201, r.text
    asset_id = r.json()["id"]
    AssetStore(srv.data_dir / "jobs.sqlite3").set_model(asset_id, MODEL_ID)
    return asset_id


def test_create_get_list_patch_delete(srv):
    """201 with Location and the resolved default envelope (the preset's 500 r/min, 588 N·m ±20 %); pages
    with X-Total-Count and Link; a merge patch changes one field and null restores another; 204, then 404."""
    with srv.client() as c:
        r = c.post("/v1/assets", json={"name": "Gearbox 1 – north", "sensor": {"position": "pinion y"}})
        assert r.status_code == 201, r.text
        a = r.json()
        assert r.headers["location"] == f"/v1/assets/{a['id']}"
        assert a["name"] == "Gearbox 1 – north" and a["state"] == "unknown" and not a["commissioned"]
        assert a["spec"]["envelope"] == {"speed_rpm": [400.0, 600.0], "torque_nm": [470.40000000000003, 705.6]}
        assert c.get(f"/v1/assets/{a['id']}").json() == a
        for i in range(3):
            c.post("/v1/assets", json={"name": f"more {i}"})
        page = c.get("/v1/assets", params={"limit": 2, "offset": 1})
        total = int(page.headers["x-total-count"])
        assert total >= 4 and len(page.json()) == 2 and 'rel="next"' in page.headers["link"]
        p = c.patch(f"/v1/assets/{a['id']}", json={"alarms": {"alert_probability": 0.3}, "sensor": {"position": None}})
        assert p.status_code == 200, p.text
        assert p.json()["spec"]["alarms"]["alert_probability"] == 0.3 and p.json()["spec"]["sensor"]["position"] == ""
        assert c.delete(f"/v1/assets/{a['id']}").status_code == 204
        problem(c.get(f"/v1/assets/{a['id']}"), 404)
        assert int(c.get("/v1/assets").headers["x-total-count"]) == total - 1


def test_bad_requests_are_problems_and_change_nothing(srv):
    """Each bad request gets its problem document; afterwards the asset, its spec and its history are as they
    were (a bad request never half-applies)."""
    with srv.client() as c:
        asset_id = _commissioned(srv, c)
        ok = c.post(f"/v1/assets/{asset_id}/records", content=displacement(1.0, seed=21).tobytes(),
                    params=Q, headers=OCTET)
        assert ok.status_code == 200, ok.text
        before = c.get(f"/v1/assets/{asset_id}").json()
        body = problem(c.post("/v1/assets", json={"name": "x", "sensor": {"sample_rate_hz": 0}}), 422)
        assert "sensor.sample_rate_hz" in body["detail"]
        assert "colour" in problem(c.post("/v1/assets", json={"name": "x", "colour": 1}), 422)["detail"]
        assert "gear.teeth_pinion" in problem(
            c.patch(f"/v1/assets/{asset_id}", json={"gear": {"teeth_pinion": 3}}), 422)["detail"]
        x = displacement(1.0, seed=22)
        rec = f"/v1/assets/{asset_id}/records"
        for kw, status, named in [
            ({"content": x.tobytes(), "params": {"torque_nm": 587}, "headers": OCTET}, 422, "speed_rpm"),
            ({"content": x.tobytes(), "params": {**Q, "dtype": "int8"}, "headers": OCTET}, 422, "dtype"),
            ({"content": x.tobytes(), "params": {**Q, "time": "noon"}, "headers": OCTET}, 422, "time"),
            ({"content": x.tobytes()[:-1], "params": Q, "headers": OCTET}, 422, "bytes"),
            ({"content": x[:50].tobytes(), "params": Q, "headers": OCTET}, 422, "too short"),
            ({"json": {"samples": [1.0, 2.0], "speed_rpm": 500, "colour": 1}}, 422, "colour"),
            ({"json": {"samples": x.tolist(), "speed_rpm": 500, "time": "2025-13-01T00:00:00Z"}}, 422, "time"),
            ({"content": b"not json", "headers": {"content-type": "application/json"}}, 422, "Invalid JSON"),
            ({"content": b"\x00" * 8, "headers": {"content-type": "application/x-mcap"}}, 422, ""),
            ({"content": x.tobytes(), "headers": {"content-type": "text/plain"}}, 415, "content type"),
        ]:
            d = problem(c.post(rec, **kw), status)
            assert named in d["detail"], (kw.get("params"), d)
        for path in ("", "/history", "/records", "/evidence/reset", "/commission"):
            method = "GET" if path in ("", "/history", "/commission") else "POST"
            problem(c.request(method, f"/v1/assets/a-nope{path}", content=x.tobytes(), params=Q, headers=OCTET), 404)
        problem(c.get("/v1/assets/..%2Fx"), 404)
        problem(c.get(f"/v1/assets/{asset_id}/history", params={"since": "yesterday"}), 422)
        after = c.get(f"/v1/assets/{asset_id}").json()
        assert after == before and after["n_records"] == 1
        assert int(c.get(f"/v1/assets/{asset_id}/history").headers["x-total-count"]) == 1


def test_records_in_three_encodings_agree_and_fill_the_history(srv):
    """Raw float32, JSON and an MCAP of the same kind of signal: raw and JSON carry the same samples, so the
    same features (to float64 rounding, rtol 1e-9); the MCAP takes its rate and operating point from the file.
    The history lists them newest first with the documented fields, and the time range filters them."""
    with srv.client() as c:
        asset_id = _commissioned(srv, c)
        x = displacement(1.0, seed=23)
        rec = f"/v1/assets/{asset_id}/records"
        raw = c.post(rec, content=x.tobytes(), params={**Q, "time": "2025-01-01T12:00:00Z"}, headers=OCTET)
        assert raw.status_code == 200, raw.text
        js = c.post(rec, json={"samples": x.astype(float).tolist(), "speed_rpm": 500, "torque_nm": 587,
                               "time": "2025-01-01T12:00:04Z", "start_angle_deg": 0})
        assert js.status_code == 200, js.text
        for name, f in raw.json()["features"].items():
            assert_allclose(js.json()["features"][name]["value"], f["value"], rtol=1e-9)
        sim = c.post("/v1/simulate", params={"format": "mcap"}, json={"duration_s": 1.0, "snr_db": 30, "seed": 5})
        m = c.post(rec, content=sim.content, params={"time": "2025-01-01T12:00:08Z"},
                   headers={"content-type": "application/x-mcap"})
        assert m.status_code == 200, m.text
        assert m.json()["channel"] == "displacement_y" and m.json()["speed_rpm"] == 500
        for r in (raw, js, m):
            d = r.json()
            assert d["logged"] in ("queued", "durable") and d["recording_id"].startswith("requests-")
            assert d["diagnosis"]["model_version"] == MODEL_ID and d["signal"]["sample_rate_hz"] == 20000
        assert [r.json()["evidence"]["update"] for r in (raw, js, m)] == ["started", "added", "added"]
        assert m.json()["evidence"]["n_records"] == 3
        h = c.get(f"/v1/assets/{asset_id}/history")
        items = h.json()
        assert [i["seq"] for i in items] == [3, 2, 1] and h.headers["x-total-count"] == "3"
        assert items[2]["time"] == "2025-01-01T12:00:00.000000000Z"
        assert set(items[0]) >= {"asset_id", "seq", "time", "time_ns", "received_ns", "speed_rpm", "torque_nm",
                                 "state", "reason", "diagnosis", "novelty", "features", "relative_features",
                                 "signal", "evidence", "recording_id"}
        ranged = c.get(f"/v1/assets/{asset_id}/history",
                       params={"since": "2025-01-01T12:00:04Z", "until": "2025-01-01T12:00:08Z", "limit": 1})
        assert [i["seq"] for i in ranged.json()] == [2] and ranged.headers["x-total-count"] == "1"
        assert "since=2025-01-01T12:00:04Z" in ranged.headers["link"]
        a = c.get(f"/v1/assets/{asset_id}").json()
        assert a["n_records"] == 3 and a["condition"]["n_records"] == 3


def test_out_of_envelope_record_is_stored_unknown(srv):
    """700 r/min is outside the asset's 400–600 r/min: stored, unknown, with the reason; evidence untouched."""
    with srv.client() as c:
        asset_id = _commissioned(srv, c)
        r = c.post(f"/v1/assets/{asset_id}/records", content=displacement(1.0, seed=24).tobytes(),
                   params={**Q, "speed_rpm": 700}, headers=OCTET)
        assert r.status_code == 200, r.text
        d = r.json()
        assert d["state"] == "unknown" and "speed_rpm 700 outside the asset's envelope 400–600 r/min" in d["reason"]
        assert d["evidence"]["update"] == "untouched" and d["evidence"]["n_records"] == 0
        assert c.get(f"/v1/assets/{asset_id}/history").json()[0]["reason"] == d["reason"]


def test_reset_and_stale_model(srv):
    """A reset drops the evidence but not the history; a rate change after commissioning makes the model
    stale, named in the asset and in the reason of the next record."""
    with srv.client() as c:
        asset_id = _commissioned(srv, c)
        c.post(f"/v1/assets/{asset_id}/records", content=displacement(1.0, seed=25).tobytes(), params=Q,
               headers=OCTET)
        r = c.post(f"/v1/assets/{asset_id}/evidence/reset")
        assert r.status_code == 200 and r.json()["condition"]["description"] == "evidence reset"
        assert r.json()["alarm"] == "unknown" and r.json()["n_records"] == 1
        stale = c.patch(f"/v1/assets/{asset_id}", json={"sensor": {"sample_rate_hz": 10000}}).json()
        assert stale["model_stale"] and stale["stale_fields"] == ["sensor.sample_rate_hz"]
        d = c.post(f"/v1/assets/{asset_id}/records", content=displacement(1.0, seed=26).tobytes(),
                   params=Q, headers=OCTET).json()
        assert d["state"] == "unknown" and "sensor.sample_rate_hz changed since" in d["reason"]


def test_cli_verbs_against_the_server(srv, tmp_path, capsys):
    """create, list, show, update, record, history, reset, delete through ``gearcm asset``; an unknown asset
    is one line on stderr with exit code 2."""
    from service.cli import main as cli

    spec = tmp_path / "rig.toml"
    spec.write_text('name = "cli rig"\n[sensor]\nposition = "pinion y"\n', encoding="utf-8")
    url = ["--url", srv.url]
    assert cli.main(["asset", "create", "--spec", str(spec), "--json", *url]) == 0
    import json

    asset_id = json.loads(capsys.readouterr().out)["id"]
    AssetStore(srv.data_dir / "jobs.sqlite3").set_model(asset_id, MODEL_ID)
    with srv.client() as c:
        sim = c.post("/v1/simulate", params={"format": "mcap"}, json={"duration_s": 1.0, "snr_db": 30, "seed": 6})
    mcap = tmp_path / "run.mcap"
    mcap.write_bytes(sim.content)
    assert cli.main(["asset", "record", asset_id, str(mcap), *url]) == 0
    assert "record 1:" in capsys.readouterr().out
    assert cli.main(["asset", "update", asset_id, "--set", "alarms.alert_probability=0.4", *url]) == 0
    assert cli.main(["asset", "history", asset_id, *url]) == 0
    out = capsys.readouterr().out
    assert "#1" in out and "500 r/min" in out
    for verb in (["list"], ["show", asset_id], ["reset", asset_id], ["delete", asset_id]):
        assert cli.main(["asset", *verb, *url]) == 0, verb
    capsys.readouterr()
    assert cli.main(["asset", "show", asset_id, *url]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and "404" in err and err.count("\n") == 1
    assert cli.main(["asset", "update", asset_id, "--set", "novalue", *url]) == 2


@pytest.mark.slow
def test_commission_route_submits_a_job(srv):
    """The route validates the body through commission_job_spec (422 naming n_signals below its minimum) and
    answers 202 with the job, which GET /v1/assets/{id}/commission then returns. The job is cancelled at once:
    the commissioning itself is tested with its job kind."""
    from service.jobs import JobStore

    with srv.client() as c:
        asset_id = c.post("/v1/assets", json={"name": "to commission"}).json()["id"]
        assert "n_signals" in problem(c.post(f"/v1/assets/{asset_id}/commission", json={"n_signals": 1}),
                                      422)["detail"]
        problem(c.get(f"/v1/assets/{asset_id}/commission"), 404)
        r = c.post(f"/v1/assets/{asset_id}/commission", json={"n_signals": 200})
        assert r.status_code == 202, r.text
        job = r.json()
        JobStore(srv.data_dir / "jobs.sqlite3").update(job["id"], cancel_requested=True)
        assert r.headers["location"] == f"/v1/assets/{asset_id}/commission"
        assert job["kind"] == "commissioning" and c.get(f"/v1/assets/{asset_id}/commission").json()["id"] == job["id"]
