"""The work behind each endpoint, run in worker processes: each endpoint's answer (`answers`: the
request's description resolved by the mechanism model, `planner.mechanism.Problem`, then planned,
refined and described), and its formats (`export`; large ones handed over through `spool`)."""
