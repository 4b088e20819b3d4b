"""/v1/jobs with the embedded default (the service's own pool and memory): submit, poll, results
in every format, ids from the request, batches with per-item errors, caps, cancel, expiry."""

from __future__ import annotations

import io
import time

import numpy as np
import orjson
import pytest

from planner.random import random_problem
from service.caps import Caps
from service.endpoints.answers import request_job
from service.http.app import create_app
from service.settings import Settings
from tests.strict import StrictClient


@pytest.fixture(scope="module")
def client():
    settings = Settings(workers=2, max_batch_items=50, batch_chunk_items=4, jobs_ttl_s=600, max_refine_cells=1_000_000)
    with StrictClient(create_app(settings)) as c:  # the refine cap raised for `slow_body`
        yield c


def wait(client, job: str, timeout: float = 60.0) -> dict:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        st = client.get(f"/v1/jobs/{job}").json()
        if st["status"] in ("done", "failed", "cancelled"):
            return st
        time.sleep(0.05)
    raise AssertionError(f"job {job} did not finish: {st}")


def direct(kind: str, item: dict) -> dict:
    """The endpoint's own answer, computed here (stats' timings dropped)."""
    return _drop_times(orjson.loads(request_job(kind, orjson.dumps(item), "json", Caps.of(Settings())).body))


def _drop_times(answer: dict) -> dict:
    answer.get("stats", {}).pop("seconds", None)
    for key in ("seconds", "solve_seconds", "build_seconds", "cached"):
        answer.get("metrics", {}).pop(key, None)
    return answer


def test_a_plan_job_answers_like_the_endpoint_in_every_format(client, body):
    r = client.post("/v1/jobs", json={"operation": "plan", "request": body})
    assert r.status_code == 202
    job = r.json()
    assert job["status"] in ("queued", "running", "done") and r.headers["location"] == job["url"] == f"/v1/jobs/{job['id']}"
    st = wait(client, job["id"])
    assert st["status"] == "done" and st["progress"] == {"done": 1, "total": 1, "stage": "done"}
    assert st["operation"] == "plan" and st["created"] <= st["started"] <= st["finished"] and st["error"] is None
    result = client.get(f"/v1/jobs/{job['id']}/result").json()
    assert _drop_times(result) == direct("plan", body)
    csv_job = client.get(f"/v1/jobs/{job['id']}/result?format=csv")
    csv_direct = client.post("/v1/plan?format=csv", json=body)
    assert csv_job.text == csv_direct.text
    npy = np.load(io.BytesIO(client.get(f"/v1/jobs/{job['id']}/result?format=npy").content))
    assert np.allclose(npy[:, 1:], np.array(result["path"]))
    r = client.get(f"/v1/jobs/{job['id']}/result?format=joint_trajectory")
    assert r.status_code == 422 and "a plan has no times" in r.json()["detail"][0]["msg"]


def test_the_same_request_twice_is_one_job(client, body):
    a = client.post("/v1/jobs", json={"operation": "plan", "request": {**body, "max_step": 0.04}}).json()
    b = client.post("/v1/jobs", json={"request": {"max_step": 0.04, **body}, "operation": "plan"}).json()
    assert a["id"] == b["id"]
    c = client.post("/v1/jobs", json={"operation": "plan", "request": {**body, "max_step": 0.03}}).json()
    assert c["id"] != a["id"]


def test_a_refine_job_gives_the_timed_exports(client, body):
    request = {**body, "knots": 30, "limits": {"velocity": 1.0, "acceleration": 2.0}}
    job = client.post("/v1/jobs", json={"operation": "refine", "request": request}).json()["id"]
    assert wait(client, job)["status"] == "done"
    traj = client.get(f"/v1/jobs/{job}/result?format=joint_trajectory&joints=J1,J2").json()
    assert traj["joint_names"] == ["J1", "J2"] and traj["points"][-1]["time_from_start"]["sec"] >= 1
    motor = np.loadtxt(io.StringIO(client.get(f"/v1/jobs/{job}/result?format=motor_csv&joint=J3").text), delimiter=",")
    assert motor.shape[1] == 2 and motor[0, 0] == 0.0


def test_a_batch_answers_every_item_in_order_with_its_own_errors(client, body):
    # items fail at each stage of a chunk (validation, resolving, planning); the rest answer as alone
    rng = np.random.default_rng(5)
    items = []
    for k in range(10):
        p = random_problem(8, "connected", rng)
        items.append({"lengths": p.lengths.tolist(), "start": p.start.tolist(), "goal": p.goal.tolist()})
    items[3] = {**body, "lengths": [1.0, 1.0]}  # invalid: its own 422 line
    items[6] = {**body, "goal": [0.0] * 6}  # does not close
    items[8] = {**items[8], "goal": (np.array(items[8]["goal"]) + 0.5).tolist()}  # closes, but turns the base: the plan's 422
    r = client.post("/v1/jobs", json={"operation": "batch", "request": {"operation": "plan", "items": items}})
    job = r.json()["id"]
    st = wait(client, job)
    assert st["status"] == "done" and st["progress"]["done"] == st["progress"]["total"] == 10
    lines = [orjson.loads(x) for x in client.get(f"/v1/jobs/{job}/result?format=ndjson").content.splitlines()]
    assert [x["index"] for x in lines] == list(range(10))
    for i, line in enumerate(lines):
        if i in (3, 6, 8):
            assert line["status"] == 422 and "error" in line
        else:
            assert line["status"] == 200 and _drop_times(line["answer"]) == direct("plan", items[i])
    assert lines[3]["error"]["detail"][0]["loc"] == ["body", "lengths"]
    assert lines[6]["error"]["detail"][0]["loc"] == ["body", "goal"] and "does not close" in lines[6]["error"]["detail"][0]["msg"]
    assert lines[8]["error"]["detail"][0]["loc"] == ["body", "goal"] and "must share its angle" in lines[8]["error"]["detail"][0]["msg"]
    as_json = client.get(f"/v1/jobs/{job}/result?format=json").json()
    assert as_json == [orjson.loads(x) for x in client.get(f"/v1/jobs/{job}/result?format=ndjson").content.splitlines()]
    r = client.get(f"/v1/jobs/{job}/result?format=csv")
    assert r.status_code == 422 and "a batch's result is `ndjson` or `json`" in r.json()["detail"][0]["msg"]


@pytest.mark.parametrize("submission, status, where, message", [
    ({"operation": "fly", "request": {}}, 422, ["body", "operation"],
     "`operation` must be one of plan, refine, topology, batch: got 'fly'"),
    ({"request": {}}, 422, ["body", "operation"], "`operation` must be one of plan, refine, topology, batch: it is missing"),
    ({"operation": "plan"}, 422, ["body", "request"], "Field required"),
    ({"operation": "plan", "request": {"lengths": [1, 1]}}, 422, ["body", "request", "lengths"], "at least 3 items"),
    ({"operation": "topology", "request": {"lengths": [1, 1, 1]}, "extra": 1}, 422, ["body", "extra"], "Extra inputs are not permitted"),
    ({"operation": "batch", "request": {"operation": "plot", "items": [{}]}}, 422, ["body", "request", "operation"],
     "Input should be 'plan', 'refine' or 'topology'"),
    ({"operation": "batch", "request": {"operation": "plan", "items": []}}, 422, ["body", "request", "items"], "at least 1 item"),
    ({"operation": "batch", "request": {"operation": "plan", "items": [1]}}, 422, ["body", "request", "items", 0],
     "Input should be a valid dictionary"),
])
def test_bad_submissions_are_refused_at_the_field(client, submission, status, where, message):
    r = client.post("/v1/jobs", json=submission)
    assert r.status_code == status
    detail = r.json()["detail"][0]
    assert detail["loc"] == where and message in detail["msg"]


def test_caps_apply_to_jobs(client, body):
    r = client.post("/v1/jobs", json={"operation": "batch", "request": {"operation": "plan", "items": [body] * 51}})
    assert r.status_code == 413 and "the batch has 51 items, more than the 50 allowed (NBAR_MAX_BATCH_ITEMS)" in r.json()["detail"]
    r = client.post("/v1/jobs", json={"operation": "refine", "request": {**body, "knots": 100_000}})
    assert r.status_code == 422  # past the knots range, as the endpoint says


def test_unknown_jobs_are_404_and_unfinished_ones_409(client, body):
    assert client.get("/v1/jobs/0123456789abcdef0123456789abcdef").status_code == 404
    assert client.get("/v1/jobs/not-an-id").status_code == 404
    assert client.delete("/v1/jobs/0123456789abcdef0123456789abcdef").status_code == 404
    p = random_problem(300, "connected", np.random.default_rng(3))
    slow = {"lengths": p.lengths.tolist(), "start": p.start.tolist(), "goal": p.goal.tolist(), "knots": 300}
    job = client.post("/v1/jobs", json={"operation": "refine", "request": slow}).json()["id"]
    r = client.get(f"/v1/jobs/{job}/result")
    detail = r.json()["detail"]
    assert r.status_code == 409 and (f"job {job} is running" in detail or f"job {job} is queued" in detail), detail
    client.delete(f"/v1/jobs/{job}")


def test_cancel_stops_the_running_work_within_a_second(client, slow_body):
    pool = client.app.state.pool
    before = pool.stats["timeouts"], set(_pids(pool))
    slow = {**slow_body, "time_limit_s": 60}
    job = client.post("/v1/jobs", json={"operation": "refine", "request": slow}).json()["id"]
    time.sleep(1.0)
    assert client.get(f"/v1/jobs/{job}").json()["status"] == "running"
    began = time.monotonic()
    r = client.delete(f"/v1/jobs/{job}")
    assert r.status_code == 200 and r.json()["status"] == "cancelled"
    assert time.monotonic() - began < 1.0
    # the worker that ran it was killed and replaced: its pid is gone
    deadline = time.monotonic() + 5
    while set(_pids(pool)) >= before[1] and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not set(_pids(pool)) >= before[1]
    assert client.get(f"/v1/jobs/{job}/result").status_code == 409
    assert client.delete(f"/v1/jobs/{job}").json()["status"] == "cancelled"  # again: still cancelled
    assert pool.stats["timeouts"] == before[0]  # the worker was killed by the cancel, not by a time-out


def _pids(pool) -> list[int]:
    manager = pool.pool._pool_manager
    return [w.pid for w in manager.worker_manager.workers.values()]


def test_finished_jobs_expire_after_their_time(body):
    with StrictClient(create_app(Settings(workers=1, jobs_ttl_s=0.5))) as c:
        job = c.post("/v1/jobs", json={"operation": "topology", "request": {"lengths": body["lengths"]}}).json()["id"]
        assert wait(c, job)["status"] == "done"
        assert c.get(f"/v1/jobs/{job}/result").json()["kind"] == "connected"
        assert c.delete(f"/v1/jobs/{job}").status_code == 409  # finished: nothing to cancel
        time.sleep(0.7)
        r = c.get(f"/v1/jobs/{job}")
        assert r.status_code == 404 and "has expired" in r.json()["detail"]


NDJSON = {"content-type": "application/x-ndjson"}


def test_a_batch_streamed_as_ndjson_is_the_same_job_as_its_json_body(client, body):
    """The items as ndjson lines (blank lines skipped, no newline at the end) give the same job
    id and the same lines as the JSON body; the long poll answers once the job is done."""
    items = [{**body, "max_step": 0.05 - 0.002 * k} for k in range(9)]
    as_json = client.post("/v1/jobs", json={"operation": "batch", "request": {"operation": "plan", "items": items}})
    lines = b"\n".join(orjson.dumps(x) for x in items[:5]) + b"\n\n" + b"\n".join(orjson.dumps(x) for x in items[5:])
    streamed = client.post("/v1/jobs?operation=plan", content=lines, headers=NDJSON)
    assert as_json.status_code == streamed.status_code == 202
    assert streamed.json()["id"] == as_json.json()["id"]
    began = time.monotonic()
    st = client.get(streamed.json()["url"], params={"wait": 30}).json()
    assert st["status"] == "done" and st["progress"] == {"done": 9, "total": 9, "stage": "done"}
    assert time.monotonic() - began < 30
    out = [orjson.loads(x) for x in client.get(streamed.json()["url"] + "/result?format=ndjson").content.splitlines()]
    assert [x["index"] for x in out] == list(range(9))
    assert [_drop_times(x["answer"]) for x in out] == [direct("plan", item) for item in items]


@pytest.mark.parametrize("query, content, status, where, message", [
    ("", b'{"lengths": [1, 1, 1]}\n', 422, ["query", "operation"], "give `?operation=plan`"),
    ("?operation=plot", b'{"lengths": [1, 1, 1]}\n', 422, ["query", "operation"], "Input should be 'plan', 'refine' or 'topology'"),
    ("?operation=topology", b'{"lengths": [1, 1, 1]}\n[1, 2]\n', 422, ["body", 1], "line 2 must be an object"),
    ("?operation=topology", b'{"lengths": [1, 1, 1]}\n{"lengths": \n', 422, ["body", 1], "line 2 is not JSON"),
    ("?operation=topology", b"\n\n", 422, ["body"], "the ndjson body holds no items"),
    ("?operation=topology", b'{"lengths": [1, 1, 1]}\n' * 51, 413, None, "more than the 50 items allowed (NBAR_MAX_BATCH_ITEMS)"),
])
def test_a_bad_ndjson_batch_is_refused_at_its_line(client, query, content, status, where, message):
    r = client.post("/v1/jobs" + query, content=content, headers=NDJSON)
    assert r.status_code == status, r.text
    detail = r.json()["detail"]
    if where is None:
        assert message in (detail if isinstance(detail, str) else detail[0]["msg"])
    else:
        assert detail[0]["loc"] == where and message in detail[0]["msg"], detail
