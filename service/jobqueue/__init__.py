"""Jobs (api.md, "Jobs"): long work and batches submitted, polled, fetched and cancelled.

`records` states a job's record and id (derived from the request); `work` is what runs in a
worker process (preparing a submission, running one chunk of items, rendering a stored
answer), `policy` how a chunk runs (retries, cancels, errors) for every runner, and `packing`
how answers are stored. The two backends keep the records and run the chunks:
`embedded.EmbeddedJobs` in the service's own pool and memory (the default, nothing to install),
`distributed.RedisJobs` through Redis and Dramatiq for any number of API replicas and `nbar
worker` processes (`NBAR_JOBS_URL=redis://...`); `scripts` is a job's keys and Lua scripts in
Redis and `connection` the clients, the broker and what an outage means, for both sides.
`worker` is the `nbar worker` process; the API never imports it (it sends chunk messages by the
actor's name).
"""

from __future__ import annotations

from service.jobqueue.records import OPERATIONS, JobRecord, JobStatus

__all__ = ["JobRecord", "JobStatus", "OPERATIONS"]
