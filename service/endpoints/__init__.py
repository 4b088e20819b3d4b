"""The work behind each endpoint, run in worker processes: from a request's description to the
planner's problem and back (`mechanisms`), each endpoint's answer (`answers`), and its formats
(`export`; large ones handed over through `spool`)."""
