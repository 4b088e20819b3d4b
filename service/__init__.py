"""nbar service: the HTTP API, jobs and the `nbar` command line.

- `settings`, `models` (request and response models), `body` (validating bodies), `caps` (the
  work caps), `errors` (what each error answers), `logs`: shared by every part below;
- `endpoints`: the work behind each endpoint, run in worker processes;
- `pool`: the bounded pool of worker processes that runs it for the HTTP API;
- `http`: the FastAPI app, its middleware and a router per resource (`service.app:app`);
- `jobqueue`: jobs and batches, embedded or through Redis, and `nbar worker`;
- `cli`: the `nbar` command line and `cli.client`, a client of a running service's jobs.
"""
