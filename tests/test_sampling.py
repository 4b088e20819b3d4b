"""The sampler and the chart evaluation at their seams: sample counts against the fewest any
sampling could have, segments with a spinning or a sudden angle (the pilot's blind spots), the
chart's angles against the triangle geometry they encode, and the row blocks on threads."""

from __future__ import annotations

import os

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import planner
import planner._blocks as blocks
import planner.loop.sampling as sampling
from planner.errors import ConstructionError
from planner.loop.chart import Chart
from planner.loop.geometry import row_max
from planner.loop.sampling import Sampling, sample_segments
from planner.random import random_problem
from tests.truth import check_path, fewest_samples, residuals

MAX_STEP = 0.05
joined = sampling._joined


@pytest.mark.parametrize("n,family,strategy", [(4, "grashof", "fast"), (6, "connected", "fast"), (6, "three_long", "fast"),
                                               (6, "connected", "paper"), (40, "connected", "fast"),
                                               (40, "near_critical", "fast"), (300, "connected", "fast"),
                                               (300, "three_long", "fast"), (40, "connected", "paper")])
def test_samples_are_within_1_5_of_the_fewest(n, family, strategy, rng):
    for _ in range(12 if n <= 40 else 3):
        p = random_problem(n, family, rng)
        res = planner.plan(p.lengths, p.start, p.goal, max_step=MAX_STEP, strategy=strategy)
        if not res.exists:
            assert res.stats["samples"] == res.stats["samples_min"] == 0
            continue
        check_path(p.lengths, p.start, p.goal, res.path, MAX_STEP)
        fewest = fewest_samples(res.path, [(m.start, m.end) for m in res.moves], MAX_STEP)
        assert res.stats["samples_min"] == fewest
        assert fewest <= res.stats["samples"] == res.path.shape[0] <= 1.5 * fewest


def _spinning(turns: float, n: int = 5):
    """A segment whose last angle turns `turns` times, fastest at the end (cubic in u); the
    others move a little. Known length in the largest-angle norm: 2 pi turns."""
    rates = np.linspace(0.1, 0.3, n - 1)

    def evaluate(which, u, out=None):
        rows = np.empty((u.size, n)) if out is None else out
        rows[:, :-1] = u[:, None] * rates
        rows[:, -1] = 2 * np.pi * turns * u ** 3
        return rows

    return evaluate


@pytest.mark.parametrize("turns", [0.0, 0.3, 5.0, 40.0])
def test_a_spinning_angle_is_sampled_at_its_own_speed(turns):
    rows, bounds = sample_segments(_spinning(turns), 1, 5, Sampling(MAX_STEP))
    unwrapped = np.unwrap(rows, axis=0)
    assert np.abs(np.diff(unwrapped, axis=0)).max() <= MAX_STEP
    assert unwrapped[-1, -1] == pytest.approx(2 * np.pi * turns, abs=1e-12)
    fewest = int(np.ceil(max(2 * np.pi * turns, 0.3) / MAX_STEP)) + 1
    assert list(bounds) == [0, rows.shape[0] - 1]
    assert rows.shape[0] <= 1.5 * fewest + 1


def test_a_sudden_angle_between_pilot_points_is_refined_in_order(monkeypatch):
    """An angle that jumps by 3 rad within 1e-4 of u (between every pilot point): the final
    check must refine it, and the rows merged in place must still be in parameter order."""
    merged = []
    monkeypatch.setattr(sampling, "_joined", lambda *a: merged.append(1) or joined(*a))

    def evaluate(which, u, out=None):
        rows = np.empty((u.size, 3)) if out is None else out
        rows[:, 0] = u
        rows[:, 1] = 1.5 * np.tanh((u - 0.5037) / 1e-4)
        rows[:, 2] = 0.2 * u
        return rows

    rows, _ = sample_segments(evaluate, 1, 3, Sampling(MAX_STEP))
    assert merged  # the refinement happened
    assert np.all(np.diff(rows[:, 0]) > 0)  # in order of u
    assert np.abs(np.diff(rows, axis=0)).max() <= MAX_STEP
    np.testing.assert_allclose(rows[:, 1], 1.5 * np.tanh((rows[:, 0] - 0.5037) / 1e-4), atol=1e-12)


def test_a_discontinuous_segment_is_refused():
    def evaluate(which, u, out=None):
        rows = np.zeros((u.size, 2)) if out is None else out
        rows[:, 0] = np.where(u < 0.31, 0.0, 2.0)
        rows[:, 1] = 0.0
        return rows

    with pytest.raises(ConstructionError, match="segment is discontinuous near u = 0.3"):
        sample_segments(evaluate, 1, 2, Sampling(MAX_STEP))


def test_the_work_limit_counts_every_evaluated_sample():
    with pytest.raises(planner.WorkLimitError, match="more than 100 samples"):
        sample_segments(_spinning(5.0), 1, 5, Sampling(MAX_STEP, 100))


@pytest.mark.parametrize("n,rows", [(5, 1), (5, 40), (60, 1), (60, 150), (256, 300), (3000, 2)])
def test_chart_angles_realise_their_diagonals_and_signs(n, rows, rng):
    """Law of cosines from first principles: the partial sums of the links' vectors have the
    chart's diagonals as lengths, consecutive ones turn by the triangle's signed angle. One row
    and more rows than units: the chart evaluates those in different memory layouts (256 links
    in 300 rows: a block of 257 rows with the units outer, then 43 rows the other way)."""
    p = random_problem(n, "connected", rng)
    L = p.lengths / p.lengths.sum()
    chart = Chart.of_links(L, rng.permutation(n), 0.7)
    path = planner.plan(p.lengths, p.start, p.goal).path
    d, _ = chart.coordinates(path[np.linspace(0, path.shape[0] - 1, rows).astype(int)])
    sigma = rng.choice(np.array([-1, 1], dtype=np.int8), size=n - 2)
    theta = chart.angles(d, sigma)
    assert residuals(L, theta).max() < 1e-13
    np.testing.assert_allclose(theta[:, 0], 0.7, atol=1e-15)
    order = np.argsort(chart.unit_of_link)
    for d_x, th in zip(d, theta, strict=True):
        vec = np.stack([L[order] * np.cos(th[order]), L[order] * np.sin(th[order])], axis=1)
        s = np.cumsum(vec, axis=0)[:-1]
        np.testing.assert_allclose(np.hypot(s[:, 0], s[:, 1]), d_x, atol=1e-12)
        cross = s[:-1, 0] * s[1:, 1] - s[:-1, 1] * s[1:, 0]
        cos = (d_x[:-1] ** 2 + d_x[1:] ** 2 - chart.unit_lengths[1:-1] ** 2) / (2 * d_x[:-1] * d_x[1:])
        clear = np.abs(cos) < 1 - 1e-6  # away from degenerate triangles the sign is well defined
        assert np.array_equal(np.sign(cross[clear]), sigma[clear])


@pytest.mark.parametrize("width", [1, 2, 6, 24, 25, 90])
def test_row_max_is_each_rows_largest_entry(width, rng):
    rows = rng.standard_normal((37, width))
    out = np.empty(37)
    assert row_max(rows, out) is out
    assert np.array_equal(out, [max(r) for r in rows.tolist()])


def test_threads_change_nothing(monkeypatch):
    p = random_problem(3000, "connected", np.random.default_rng(3))
    one_thread = []
    for threads in (1, 2):
        monkeypatch.setattr(blocks, "THREADS", threads)
        monkeypatch.setattr(blocks, "PARALLEL_FROM", 1)
        one_thread.append(planner.plan(p.lengths, p.start, p.goal).path)
    assert np.array_equal(one_thread[0], one_thread[1])


def test_an_error_in_a_block_reaches_the_caller(monkeypatch):
    monkeypatch.setattr(blocks, "PARALLEL_FROM", 1)

    def work(lo: int, hi: int) -> None:
        if lo > 0:
            raise ValueError(f"block at {lo}")

    with pytest.raises(ValueError, match="block at"):
        blocks.for_blocks(100, 1 << 15, work)


def test_blocks_nested_in_a_block_and_after_fork_still_run(monkeypatch):
    monkeypatch.setattr(blocks, "PARALLEL_FROM", 1)
    monkeypatch.setattr(blocks, "THREADS", 2)
    seen = []

    def inner(lo: int, hi: int) -> None:
        seen.append((lo, hi))

    def outer(lo: int, hi: int) -> None:
        blocks.for_blocks(4, 1 << 15, inner)  # would wait on the busy pool if it were not run in place

    blocks.for_blocks(4, 1 << 15, outer)
    assert len(seen) == 2 * 2  # two outer blocks, each with two inner ones
    read, write = os.pipe()
    pid = os.fork()
    if pid == 0:  # the child: the parent's pool threads are not here
        try:
            blocks.for_blocks(4, 1 << 15, inner)
            os.write(write, b"ok")
        finally:
            os._exit(0)
    os.waitpid(pid, 0)
    assert os.read(read, 2) == b"ok"


@pytest.mark.parametrize("n", [6, 2000])
def test_the_torus_move_closes_to_rounding(n, rng):
    """Six links: the gap is summed; 2,000: interpolated at Chebyshev points. Both close to
    rounding (the contract allows 1e-9)."""
    done = 0
    while done < 3:
        p = random_problem(n, "three_long", rng)
        res = planner.plan(p.lengths, p.start, p.goal)
        if not res.exists:
            continue
        assert res.moves[0].kind == planner.MoveKind.TORUS
        assert residuals(p.lengths, res.path).max() < 1e-13
        done += 1


@settings(max_examples=200, deadline=None)
@given(st.lists(st.floats(0.0, 3.0), min_size=1, max_size=29), st.lists(st.floats(1e-9, 2.0), min_size=29, max_size=29))
def test_the_placements_cubic_is_monotone_and_passes_through_its_nodes(rises, widths):
    """The placement's interpolant: through every node, never decreasing, finite where the
    values repeat (a rise of 0, as rounding makes next to intervals of 1e-15)."""
    ys = np.concatenate([[0.0], np.cumsum(rises)])
    xs = np.concatenate([[0.0], np.cumsum(widths[: len(rises)])])
    x = np.linspace(0.0, xs[-1], 400)
    y = sampling._monotone_cubic(xs, ys, x)
    assert np.isfinite(y).all()
    assert (np.diff(y) >= -1e-12 * max(1.0, ys[-1])).all()
    np.testing.assert_allclose(sampling._monotone_cubic(xs, ys, xs), ys, atol=1e-12 * max(1.0, ys[-1]))
