"""The jobs' defects found by reading, each caused here: a pool full for many tries in a row, a
plot's refinement past the caps, a job that expires while it is cancelled, two replicas
racing to submit one job, keys that outlive what the docs say, and a local batch file with no
items or a bad operation. Each test failed before its fix."""

from __future__ import annotations

import asyncio
import json
import shutil

import orjson
import pytest
import redis as redis_lib

from service.admission import Cost
from service.caps import Caps
from service.cli import main
from service.http.app import create_app
from service.jobqueue import connection, scripts, work
from service.jobqueue.distributed import RedisJobs
from service.jobqueue.embedded import EmbeddedJobs
from service.jobqueue.records import JobRecord, JobStatus
from service.jobqueue.worker import WorkerStore
from service.models import PlotRequest
from service.pool import WorkerPool
from service.settings import Settings
from tests import load_work
from tests.strict import StrictClient

needs_redis = pytest.mark.skipif(shutil.which("redis-server") is None, reason="no redis-server (apt-get install redis-server)")
CAPS = Caps.of(Settings())


def test_a_jobs_chunks_are_never_refused_by_the_wait_bound_and_the_job_finishes():
    """A pool far past its wait bound (a second of known work ahead, a bound of 10 ms) refuses a
    direct request, but a job's chunks wait their turn and the job finishes."""
    async def scenario(pool: WorkerPool) -> tuple[JobRecord, object]:
        await pool.warm_up()
        holder = asyncio.ensure_future(pool.run(60, load_work.hold, 1.0, cost=Cost("hold", 1)))
        await asyncio.sleep(0.05)
        refused = pool.refusal(60)
        jobs = EmbeddedJobs(lambda: pool, CAPS, ttl_s=60, timeout_s=60)
        prepared = work.prepare(orjson.dumps({"operation": "batch", "request": {"operation": "topology", "items": [
            {"lengths": [1, 1, 1.5]}] * 10}}), CAPS, 10, 3)  # four chunks
        rec = await jobs.submit(prepared)
        done = await jobs.wait(rec.id, 30)
        await holder
        assert done is not None
        return done, refused

    pool = WorkerPool(1, 8, 0.01)
    pool.costs.observe(Cost("hold", 1), 1.0)
    try:
        rec, refused = asyncio.run(scenario(pool))
    finally:
        pool.shutdown(1)
    assert refused is not None and refused.reason == "wait"  # type: ignore[attr-defined]
    assert rec.status == JobStatus.DONE and rec.done == 10, rec


def test_a_plots_refinement_is_held_to_the_refine_caps(body):
    with StrictClient(create_app(Settings(workers=1, max_refine_cells=200))) as c:
        r = c.post("/v1/plot?format=png", json={**body, "refine": True})
        assert r.status_code == 413 and "the plot's refinement has `knots` x links = 64 x 6 = 384" in r.json()["detail"]
        assert c.post("/v1/plot?format=png", json=body).status_code == 200  # no refinement: no refine cap
    bounds = Caps.of(Settings(refine_time_limit_s=2.5)).admit(PlotRequest(**body, refine=True))
    assert bounds["time_limit_s"] == 2.5  # NBAR_REFINE_TIME_LIMIT_S bounds it too


class Vanishing:
    """A backend whose job expires between the router's two looks at it."""

    backend = "embedded"

    async def get(self, job: str) -> JobRecord:
        return JobRecord(job, "plan", "plan", 1, 1, 1, status=JobStatus.RUNNING)

    async def cancel(self, job: str) -> None:
        return None

    async def ready(self) -> dict:
        return {"ready": True, "backend": self.backend}

    async def close(self) -> None:
        pass


def test_cancelling_a_job_that_expires_meanwhile_is_404_not_500():
    app = create_app(Settings(workers=1))
    with StrictClient(app, raise_server_exceptions=False) as c:
        real, app.state.jobs = app.state.jobs, Vanishing()
        try:
            r = c.delete("/v1/jobs/" + "a" * 32)
        finally:
            app.state.jobs = real
    assert r.status_code == 404 and "has expired" in r.json()["detail"]


def _batch(count: int, chunk: int) -> work.Prepared:
    items = [{"lengths": [1.0, 1.0, 1.0 + 0.01 * k]} for k in range(count)]
    return work.prepare(orjson.dumps({"operation": "batch", "request": {"operation": "topology", "items": items}}),
                        CAPS, 1000, chunk)


def _messages(url: str) -> int:
    return int(redis_lib.Redis.from_url(url).hlen(f"{connection.NAMESPACE}:{connection.QUEUE}.msgs"))


@needs_redis
def test_two_replicas_racing_to_submit_one_job_send_its_chunks_once(redis_url):
    async def race() -> list[JobRecord]:
        replicas = [RedisJobs(redis_url, 100, 50, 10) for _ in range(2)]
        try:
            return list(await asyncio.gather(*(r.submit(prepared) for r in replicas)))
        finally:
            for r in replicas:
                await r.close()

    before = _messages(redis_url)
    for _ in range(5):  # the race, several times over (a fresh job each time)
        prepared = _batch(40 + _, 5)
        first, second = asyncio.run(race())
        assert first.id == second.id and first.total == second.total == prepared.total
    assert _messages(redis_url) - before == sum(len(_batch(40 + k, 5).chunks) for k in range(5))


@needs_redis
def test_every_key_of_a_job_expires_as_the_docs_say(redis_url):
    """Unfinished: NBAR_JOBS_TTL_S + NBAR_JOB_TIMEOUT_S (150 s here); cancelled, failed or done:
    NBAR_JOBS_TTL_S (100 s) for the record, its chunks, answers and counted set alike."""
    client = redis_lib.Redis.from_url(redis_url)

    def ttls(job: str) -> list[int]:
        return [client.ttl(k) for k in scripts.keys(job) if client.exists(k)]

    async def submit(prepared: work.Prepared) -> JobRecord:
        api = RedisJobs(redis_url, 100, 50, 10)
        try:
            return await api.submit(prepared)
        finally:
            await api.close()

    async def cancel(job: str) -> None:
        api = RedisJobs(redis_url, 100, 50, 10)
        try:
            await api.cancel(job)
        finally:
            await api.close()

    pending = asyncio.run(submit(_batch(10, 5)))
    assert len(ttls(pending.id)) == 2 and all(100 < t <= 150 for t in ttls(pending.id)), ttls(pending.id)
    asyncio.run(cancel(pending.id))
    assert all(0 < t <= 100 for t in ttls(pending.id)), ttls(pending.id)

    store = WorkerStore(redis_url, 100, 50, outage_s=5)
    failed = asyncio.run(submit(_batch(11, 5)))
    store.fail(failed.id, {"status": 503, "detail": "x"})
    assert all(0 < t <= 100 for t in ttls(failed.id)), ttls(failed.id)

    done = asyncio.run(submit(_batch(12, 5)))
    rec = store.record(done.id)
    assert rec is not None and store.start(rec) == JobStatus.RUNNING
    for k in range(rec.chunks):
        payload = store.chunk(done.id, k)
        assert payload is not None
        out = work.run_chunk(rec.item_operation, payload, k * rec.chunk_size, True, CAPS)
        store.finish(rec, k, out)
    assert store.record(done.id).status == JobStatus.DONE  # type: ignore[union-attr]
    assert len(ttls(done.id)) == 4 and all(0 < t <= 100 for t in ttls(done.id)), ttls(done.id)
    assert store.chunk(done.id, 0) is None  # a chunk counted already is not run again


@pytest.mark.parametrize("content, message", [
    ({"operation": "plan", "items": []}, r"nbar: not a valid batch: items: List should have at least 1 item"),
    ({"operation": "plan"}, r"nbar: not a valid batch: items: Input should be a valid list"),
    ({"operation": "fly", "items": [{}]}, r"nbar: not a valid batch: operation: Input should be 'plan', 'refine' or 'topology'"),
])
def test_a_local_batch_file_without_items_or_with_a_bad_operation_is_refused_clearly(tmp_path, content, message):
    f = tmp_path / "batch.json"
    f.write_text(json.dumps(content))
    with pytest.raises(SystemExit, match=message):
        main(["batch", str(f), "--workers", "1"])
