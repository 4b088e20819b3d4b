"""Shared fixtures: seeded generators and the canonical linkages; the `--screenshot PATH` option
(the browser test writes the viewer's screenshot there, e.g. docs/figures/viewer.png, and only
when asked: otherwise into its temporary folder)."""

from __future__ import annotations

import numpy as np
import pytest

from planner.examples import fig1_six_bars, grashof_four_bar, non_grashof_four_bar
from planner.random import random_problem
from service.launch import start_redis


def pytest_addoption(parser: pytest.Parser) -> None:
    parser.addoption("--screenshot", default=None, metavar="PATH",
                     help="where the browser test writes the viewer's screenshot (default: a temporary folder)")


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(12345)


@pytest.fixture
def six_bars():
    return fig1_six_bars()


@pytest.fixture
def grashof():
    return grashof_four_bar()


@pytest.fixture
def non_grashof():
    return non_grashof_four_bar()


@pytest.fixture
def body(six_bars):
    """The connected Fig. 1 six-bar as a request body (lengths, start, goal)."""
    p = six_bars["connected"]
    return {"lengths": p.lengths.tolist(), "start": p.start.tolist(), "goal": p.goal.tolist()}


@pytest.fixture
def pinned():
    """A connected four-bar whose joint polygon winds once about a pin at `start` and not at
    `goal` (winding numbers by ray crossings, `tests.truth`): a body with the pin as obstacle."""
    from planner.random import random_configuration
    from tests import truth

    lengths, pin = [2.0, 1.0, 1.6, 1.3], [1.0, 0.4]
    rng = np.random.default_rng(1)
    found: dict[int, list] = {}
    while len(found) < 2:
        q = random_configuration(lengths, rng)
        if truth.link_distances(lengths, q, [{"point": pin}]).min() > 0.05:
            found.setdefault(abs(truth.winding_number(truth.joints(lengths, q)[:-1], tuple(pin))), q.tolist())
    return {"lengths": lengths, "start": found[1], "goal": found[0], "obstacles": [{"point": pin, "name": "pin"}]}


@pytest.fixture(scope="module")
def redis_url():
    """A `redis-server` of its own on a free port for the module's tests (`service.launch.start_redis`)."""
    proc, url = start_redis()
    try:
        yield url
    finally:
        proc.terminate()
        proc.wait(10)


@pytest.fixture
def slow_body():
    """A refinement of several seconds (1000 links, 600 knots, the structured solver: 3-7 s alone
    on these machines; with 240 knots well under a second, too short to cancel while it runs).
    Servers that take it raise the cell cap (`tests.test_faults.SLOW_ENV`)."""
    p = random_problem(1000, "connected", np.random.default_rng(11))
    return {"lengths": p.lengths.tolist(), "start": p.start.tolist(), "goal": p.goal.tolist(), "knots": 600,
            "solver": "structured"}
