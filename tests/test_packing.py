"""Stored answers (`service.jobqueue.packing`): rebuilt byte for byte into what
`service.endpoints.export.json_bytes` writes (the lines a batch answers), for real answers and
for generated ones, and at most 0.35x the bytes of their ndjson."""

from __future__ import annotations

import numpy as np
import orjson
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from planner.random import random_problem
from service.caps import Caps
from service.endpoints.answers import answer_of
from service.endpoints.export import json_bytes
from service.jobqueue import work
from service.jobqueue.packing import Packer, unpack
from service.settings import Settings


def _lines(answers: list[dict]) -> bytes:
    """The batch's ndjson as the endpoint's JSON would make it, independently of the packer."""
    return b"".join(b'{"index":%d,"status":200,"answer":%s}\n' % (k, json_bytes(a)) for k, a in enumerate(answers))


def test_a_six_bar_batch_packs_to_at_most_035x_and_comes_back_byte_for_byte():
    rng = np.random.default_rng(21)
    caps = Caps.of(Settings())
    items = []
    for _ in range(60):
        p = random_problem(6, "connected", rng)
        items.append({"lengths": p.lengths.tolist(), "start": p.start.tolist(), "goal": p.goal.tolist(),
                      "include": ["link_angles", "joint_angles", "pivots"]})
    answers = [answer_of("plan", orjson.dumps(item), caps) for item in items]
    packer = Packer()
    for k, answer in enumerate(answers):
        packer.add({"index": k, "status": 200, "answer": answer})
    packed = packer.pack(lines=True)
    expected = _lines(answers)
    assert unpack(packed) == expected
    assert len(packed) <= 0.35 * len(expected), len(packed) / len(expected)
    # the worker's own chunk runner stores the same, with an error line among the answers
    chunk = work.run_chunk("plan", orjson.dumps([items[0], {"lengths": [1, 2]}, items[1]]), 10, True, caps)
    lines = [orjson.loads(x) for x in work.unpacked(chunk.body).splitlines()]
    assert [x["index"] for x in lines] == [10, 11, 12] and [x["status"] for x in lines] == [200, 422, 200]
    timing = lines[2]["answer"]["stats"].pop("seconds")  # the one field two runs of a plan differ in
    same = orjson.loads(json_bytes(answers[1]))
    assert timing > 0 and same["stats"].pop("seconds") > 0
    assert chunk.failed == 1 and lines[2]["answer"] == same


finite = st.floats(allow_nan=False, allow_infinity=False, width=64)
shapes = st.tuples(st.integers(1, 12), st.integers(1, 5))
leaf = st.one_of(st.none(), st.booleans(), st.integers(-2**53, 2**53), finite, st.text(max_size=8),
                 arrays(np.float64, shapes, elements=finite), arrays(np.float64, st.integers(1, 20), elements=finite),
                 arrays(np.int64, st.integers(1, 5), elements=st.integers(-100, 100)))
answers = st.recursive(leaf, lambda inner: st.one_of(st.lists(inner, max_size=4),
                                                     st.dictionaries(st.text(max_size=6), inner, max_size=4)),
                       max_leaves=12)


@settings(max_examples=200, deadline=None)
@given(st.lists(st.dictionaries(st.text(max_size=6), answers, max_size=5), min_size=1, max_size=4), st.booleans())
def test_any_answers_come_back_as_json_bytes_writes_them(entries, as_lines):
    """Arrays anywhere (nested in lists and dicts, any shape, negative zero, tiny and huge
    floats), ints, strings and keys that look like anything: the same bytes back."""
    packer = Packer()
    chosen = entries if as_lines else entries[:1]
    for entry in chosen:
        packer.add(entry)
    expected = b"".join(json_bytes(e) + b"\n" for e in chosen) if as_lines else json_bytes(chosen[0])
    assert unpack(packer.pack(lines=as_lines)) == expected
