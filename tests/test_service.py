"""The HTTP API in-process (TestClient): every endpoint, every error path, the exports."""

from __future__ import annotations

import csv
import io

import numpy as np
import pytest

import planner
import planner.core
from planner.random import random_problem
from service.http.app import create_app
from service.settings import Settings
from tests.strict import StrictClient
from tests.truth import check_path


@pytest.fixture(scope="module")
def client():
    with StrictClient(create_app(Settings(workers=1, queue=16, max_links=500, max_body_bytes=2_000_000))) as c:
        yield c


def test_health_ready_docs(client):
    assert client.get("/healthz").json() == {"status": "ok", "core": planner.core.CORE}
    assert client.get("/readyz").json() == {"status": "ready", "jobs": {"ready": True, "backend": "embedded", "detail": None}}
    schema = client.get("/openapi.json").json()
    assert {"/v1/plan", "/v1/refine", "/v1/topology", "/v1/plot"} <= set(schema["paths"])
    example = schema["components"]["schemas"]["PlanRequest"]["examples"][0]
    assert len(example["lengths"]) == 6
    assert client.get("/docs").status_code == 200


def test_plan(client, body):
    r = client.post("/v1/plan", json=body)
    assert r.status_code == 200 and r.headers["content-type"] == "application/json"
    out = r.json()
    assert out["exists"] and out["topology"] == {"kind": "connected", "long_links": [0, 2]}
    check_path(body["lengths"], body["start"], body["goal"], np.array(out["path"]), 0.05)
    assert out["moves"][0]["start"] == 0 and out["moves"][-1]["end"] == len(out["path"]) - 1
    assert out["reason"] is None and out["stats"]["samples"] == len(out["path"])
    assert r.headers["x-request-id"]


def test_no_path_is_an_answer(client, six_bars):
    p = six_bars["two_components"]
    r = client.post("/v1/plan", json={"lengths": p.lengths.tolist(), "start": p.start.tolist(), "goal": p.goal.tolist()})
    assert r.status_code == 200
    out = r.json()
    assert out["exists"] is False and out["path"] is None and "different components" in out["reason"]


def test_topology(client, six_bars):
    p = six_bars["two_components"]
    bent = p.start.copy()
    bent[2] += 0.3
    configurations = [p.start.tolist(), p.goal.tolist(), bent.tolist()]
    r = client.post("/v1/topology", json={"lengths": p.lengths.tolist(), "configurations": configurations})
    out = r.json()
    assert r.status_code == 200
    assert (out["kind"], out["long_links"], out["components"], out["dimension"]) == ("two_components", [0, 1, 2], 2, 3)
    assert [c["valid"] for c in out["configurations"]] == [True, True, False]
    assert out["configurations"][0]["component"] == -out["configurations"][1]["component"]
    assert out["configurations"][2]["residual"] > 1e-3


def test_refine_plans_first_and_times(client, body):
    r = client.post("/v1/refine", json={**body, "limits": {"velocity": 1.0, "acceleration": 2.0}, "knots": 40})
    out = r.json()
    assert r.status_code == 200 and out["status"] in ("optimal", "acceptable")
    path = np.array(out["path"])
    check_path(body["lengths"], body["start"], body["goal"], path, 0.05)
    assert len(out["times"]) == path.shape[0] and np.abs(out["velocities"]).max() <= 1.0 + 1e-6
    assert out["metrics"]["smoothness_after"] < out["metrics"]["smoothness_before"]


def test_refine_a_given_path_and_the_fallback(client, body):
    path = planner.plan(body["lengths"], body["start"], body["goal"]).path.tolist()
    r = client.post("/v1/refine", json={"lengths": body["lengths"], "path": path, "time_limit_s": 1e-6})
    out = r.json()
    assert r.status_code == 200 and out["status"] == "fallback" and "time limit of 1e-06 s" in out["message"]
    assert np.array_equal(np.array(out["path"]), np.array(path))


def test_refine_without_a_path(client, six_bars):
    p = six_bars["two_components"]
    r = client.post("/v1/refine", json={"lengths": p.lengths.tolist(), "start": p.start.tolist(), "goal": p.goal.tolist()})
    assert r.status_code == 200 and r.json()["status"] == "no_path"


def test_csv_export_matches_json(client, body):
    as_json = client.post("/v1/plan", json=body).json()
    r = client.post("/v1/plan?format=csv", json=body)
    assert r.status_code == 200 and r.headers["content-type"].startswith("text/csv")
    rows = list(csv.reader(io.StringIO(r.text)))
    assert rows[0] == ["s"] + [f"theta_{i}" for i in range(6)]
    table = np.array(rows[1:], dtype=float)
    assert np.array_equal(table[:, 1:], np.array(as_json["path"]))
    assert table[0, 0] == 0.0 and table[-1, 0] == 1.0
    timed = client.post("/v1/refine?format=csv", json={**body, "knots": 30})
    assert timed.text.splitlines()[0].startswith("t,theta_0,")


def test_npy_export_is_the_csv_table_in_binary(client, body):
    csv_table = np.array(list(csv.reader(io.StringIO(client.post("/v1/plan?format=csv", json=body).text)))[1:], dtype=float)
    r = client.post("/v1/plan?format=npy", json=body)
    assert r.status_code == 200 and r.headers["content-type"] == "application/x-npy"
    table = np.load(io.BytesIO(r.content), allow_pickle=False)
    assert table.dtype == np.float64 and table.shape == csv_table.shape and table.shape[1] == 7
    assert np.array_equal(table, csv_table)  # 17 significant digits in the CSV round-trip exactly
    check_path(body["lengths"], body["start"], body["goal"], table[:, 1:], 0.05)
    timed = client.post("/v1/refine?format=npy", json={**body, "knots": 30, "limits": {"velocity": 1.0, "acceleration": 1.0}})
    t = np.load(io.BytesIO(timed.content), allow_pickle=False)
    assert t[0, 0] == 0.0 and np.all(np.diff(t[:, 0]) > 0)
    check_path(body["lengths"], body["start"], body["goal"], t[:, 1:], 0.05)


def test_npy_export_without_a_path_is_the_json_answer(client, six_bars):
    p = six_bars["two_components"]
    r = client.post("/v1/plan?format=npy", json={"lengths": p.lengths.tolist(), "start": p.start.tolist(), "goal": p.goal.tolist()})
    assert r.status_code == 200 and r.headers["content-type"] == "application/json" and r.json()["exists"] is False


def test_joint_trajectory_export(client, body):
    r = client.post("/v1/refine?format=joint_trajectory", json={**body, "knots": 30, "limits": {"velocity": 1.0, "acceleration": 1.0}})
    out = r.json()
    assert out["joint_names"] == [f"J{i}" for i in range(6)]
    point = out["points"][-1]
    assert set(point) == {"positions", "velocities", "accelerations", "effort", "time_from_start"}
    assert point["effort"] == []  # no dynamics asked for: ROS's empty effort, not zeros
    assert set(point["time_from_start"]) == {"sec", "nanosec"} and point["time_from_start"]["sec"] >= 1
    theta = np.array(body["goal"])
    assert np.allclose(np.array(point["positions"]) % (2 * np.pi), (theta - np.roll(theta, 1)) % (2 * np.pi), atol=1e-9)
    for timed in ("joint_trajectory", "motor_csv"):  # a plan has no times: no invented duration
        r = client.post(f"/v1/plan?format={timed}", json=body)
        assert r.status_code == 422 and r.json()["detail"][0]["loc"] == ["query", "format"]
        assert "a plan has no times" in r.json()["detail"][0]["msg"] and "refine it with `limits`" in r.json()["detail"][0]["msg"]


@pytest.mark.parametrize("image, media, magic", [("png", "image/png", b"\x89PNG"), ("svg", "image/svg+xml", b"<?xml")])
def test_plot(client, body, image, media, magic):
    r = client.post(f"/v1/plot?format={image}", json={**body, "refine": True})
    assert r.status_code == 200 and r.headers["content-type"] == media and r.content.startswith(magic)


@pytest.mark.parametrize("change, field, message", [
    (lambda b: b.update(start=b["start"][:5]), "start", r"expected `start` of shape \(6,\), got \(5,\)"),
    (lambda b: b["start"].__setitem__(2, b["start"][2] + 0.1), "start", r"`start` does not close: relative closure residual"),
    (lambda b: b["lengths"].__setitem__(3, -1.0), "lengths", r"`lengths\[3\]` is -1.0: lengths must be positive"),
    (lambda b: b.update(lengths=[6.0, 1, 1, 1, 1, 1]), "lengths", r"admit no configuration"),
    (lambda b: b.update(goal=[g + 0.5 for g in b["goal"]]), "goal", r"differ by 5.000e-01 rad"),
])
def test_domain_errors_are_422_naming_the_field(client, body, change, field, message):
    import re

    change(body)
    r = client.post("/v1/plan", json=body)
    assert r.status_code == 422
    detail = r.json()["detail"][0]
    assert detail["loc"] == ["body", field] and re.search(message, detail["msg"])


def test_schema_errors_are_422(client, body):
    r = client.post("/v1/plan", content=b'{"lengths": [1, NaN, 1], "start": [0,0,0], "goal": [0,0,0]}',
                    headers={"content-type": "application/json"})
    assert r.status_code == 422
    r = client.post("/v1/plan", json={**body, "max_step": 5})
    assert r.status_code == 422 and r.json()["detail"][0]["loc"] == ["body", "max_step"]
    r = client.post("/v1/plan", json={**body, "strategy": "magic"})
    assert r.status_code == 422
    r = client.post("/v1/plan?format=xml", json=body)
    assert r.status_code == 422 and r.json()["detail"][0]["loc"] == ["query", "format"]
    r = client.post("/v1/refine", json={"lengths": body["lengths"]})
    assert r.status_code == 422 and "give `path`, or both `start` and `goal`" in r.json()["detail"][0]["msg"]


def test_too_large_requests_are_413(client):
    r = client.post("/v1/plan", json={"lengths": [1.0] * 600, "start": [0.0] * 600, "goal": [0.0] * 600})
    assert r.status_code == 413 and "more than the 500 allowed" in r.json()["detail"]
    big = b'{"lengths": [' + b"1.0," * 600_000 + b"1.0]}"
    r = client.post("/v1/topology", content=big, headers={"content-type": "application/json"})
    assert r.status_code == 413 and "larger than 2000000 bytes" in r.json()["detail"]


def test_metrics(client, body):
    client.post("/v1/plan", json=body)
    samples = _metric_samples(client.get("/metrics").text)
    assert samples[("nbar_requests_total", (("method", "POST"), ("route", "/v1/plan"), ("status", "200")))] >= 1
    assert samples[("nbar_request_seconds_bucket", (("le", "+Inf"), ("method", "POST"), ("route", "/v1/plan")))] >= 1


def _metric_samples(text: str) -> dict:
    """Prometheus text -> {(sample name, sorted labels): value}, with prometheus_client's parser."""
    from prometheus_client.parser import text_string_to_metric_families

    return {(s.name, tuple(sorted(s.labels.items()))): s.value
            for family in text_string_to_metric_families(text) for s in family.samples}


def test_api_key(body):
    settings = Settings(workers=1, api_key="sesame", cors_origins=["https://design.example.org"])
    with StrictClient(create_app(settings)) as c:
        r = c.post("/v1/plan", json=body)
        assert r.status_code == 401 and r.headers["www-authenticate"] == "Bearer"
        assert c.post("/v1/plan", json=body, headers={"Authorization": "Bearer wrong"}).status_code == 401
        assert c.post("/v1/plan", json=body, headers={"Authorization": "Bearer sesame"}).status_code == 200
        assert c.get("/healthz").status_code == 200  # health is open
        pre = c.options("/v1/plan", headers={"Origin": "https://design.example.org", "Access-Control-Request-Method": "POST"})
        assert pre.headers["access-control-allow-origin"] == "https://design.example.org"


def test_settings_from_environment(monkeypatch):
    monkeypatch.setenv("NBAR_WORKERS", "3")
    monkeypatch.setenv("NBAR_MAX_LINKS", "1000")
    monkeypatch.setenv("NBAR_CORS_ORIGINS", '["http://a"]')
    s = Settings()
    assert (s.workers, s.max_links, s.cors_origins) == (3, 1000, ["http://a"])
    monkeypatch.setenv("NBAR_WORKERS", "0")
    with pytest.raises(ValueError, match="workers"):
        Settings()


def test_request_time_limit_is_504():
    p = random_problem(300, "connected", np.random.default_rng(11))  # about 0.8 s with 300 knots
    slow = {"lengths": p.lengths.tolist(), "start": p.start.tolist(), "goal": p.goal.tolist(), "knots": 300}
    with StrictClient(create_app(Settings(workers=1, request_timeout_s=0.05))) as c:
        r = c.post("/v1/refine", json=slow)
        assert r.status_code == 504 and "longer than 0.05 s" in r.json()["detail"]
        assert c.get("/healthz").status_code == 200


def test_ready_only_after_warm_up():
    # without the lifespan (no warm-up) there is no pool: not ready; the lifespan warms one up
    app = create_app(Settings(workers=1))
    assert StrictClient(app).get("/readyz").status_code == 503
    with StrictClient(app) as c:
        assert c.get("/readyz").json()["status"] == "ready"
    assert StrictClient(app).get("/readyz").status_code == 503  # shut down again


def test_a_pool_is_ready_only_once_its_workers_answered():
    """Ready means every worker started and answered its ping: a worker whose start-up fails (an
    initializer that raises) leaves the pool not ready, and warming up says so."""
    import asyncio

    from service.pool import WorkerPool

    pool = WorkerPool(2, 0, 2.0)
    try:
        assert not pool.ready and not pool.serving()
        asyncio.run(pool.warm_up())
        assert pool.ready and pool.serving() and pool.alive_workers() == 2
    finally:
        pool.shutdown()
    broken = WorkerPool(1, 0, 2.0, refine_cache_size=0)  # its worker's initializer raises ValueError
    try:
        with pytest.raises(Exception):  # noqa: B017 - pebble reports the failed start-up its own way
            asyncio.run(broken.warm_up(timeout_s=20))
        assert not broken.ready and not broken.serving()
    finally:
        broken.shutdown(0)


def test_internal_failures_are_500_json_with_the_request_id():
    app = create_app(Settings(workers=1))

    def construction():
        raise planner.ConstructionError("internal check: a sample has closure residual 1e-3")

    def unexpected():
        raise RuntimeError("a bug")

    app.add_api_route("/boom/construction", construction)
    app.add_api_route("/boom/unexpected", unexpected)
    with StrictClient(app, raise_server_exceptions=False) as c:
        r = c.get("/boom/construction", headers={"X-Request-ID": "abc123"})
        assert r.status_code == 500 and r.headers["content-type"] == "application/json"
        assert r.json() == {"detail": "internal check: a sample has closure residual 1e-3", "request_id": "abc123"}
        r = c.get("/boom/unexpected")
        assert r.status_code == 500 and r.headers["content-type"] == "application/json"
        assert r.json() == {"detail": "internal error", "request_id": r.headers["x-request-id"]}


@pytest.mark.parametrize("change, loc, message", [
    ({"knots": 30, "limits": {"velocity": [1.0, 2.0], "acceleration": 1.0}}, ["body", "limits"],
     r"expected `limits.velocity` scalar or of shape \(6,\), got \(2,\)"),
    ({"path": [[0.0] * 6] * 3}, ["body", "path"], r"`path\[0\]` does not close"),
])
def test_refine_errors_name_their_field(client, body, change, loc, message):
    import re

    r = client.post("/v1/refine", json={**body, **change})
    assert r.status_code == 422
    detail = r.json()["detail"][0]
    assert detail["loc"] == loc and re.search(message, detail["msg"])


def test_examples_carry_the_defaults_of_the_contract(client):
    import refine

    defaults = client.get("/v1/examples").json()["defaults"]
    assert defaults == {"max_step": planner.DEFAULT_MAX_STEP, "strategy": planner.DEFAULT_STRATEGY,
                        "strategies": list(planner.STRATEGIES), "knots": refine.RefineOptions().knots,
                        "time_limit_s": refine.RefineOptions().time_limit_s}


def test_metrics_labels_stay_bounded(client):
    for k in range(5):
        client.request(f"MADEUP{k}", f"/no/such/path/{k}")
    text = client.get("/metrics").text
    assert "MADEUP" not in text and "/no/such" not in text
    samples = _metric_samples(text)
    assert samples[("nbar_requests_total", (("method", "other"), ("route", "unmatched"), ("status", "404")))] == 5


def test_refine_takes_the_solver(client, body):
    r = client.post("/v1/refine", json={**body, "knots": 30, "solver": "structured"})
    out = r.json()
    assert r.status_code == 200 and out["status"] == "optimal" and out["metrics"]["solver"] == "structured"
    check_path(body["lengths"], body["start"], body["goal"], np.array(out["path"]), 0.05)
    r = client.post("/v1/refine", json={**body, "solver": "newton"})
    assert r.status_code == 422 and r.json()["detail"][0]["loc"] == ["body", "solver"]
