"""Seeded random problems for tests and benchmarks (planner-math.md, section 5): single loops
(`planner.loop`) and obstacles their plans run into (`planner.obstacles`).

Length families cover both C-space classes, near-critical lengths and four-bars; the
configuration sampler is O(n): diagonals are drawn one by one, each uniformly in the
intersection of its triangle interval and the reach of the links not yet placed, with random
triangle signs, so every sample closes exactly (rejection sampling never closes at n = 10,000).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from planner.contract import MIN_LINK_RATIO
from planner.errors import LengthsError
from planner.loop import Linkage, plan
from planner.loop.chart import Chart, random_point
from planner.loop.topology import TOPOLOGY_RTOL, classify
from planner.loop.validate import as_lengths
from planner.obstacles import Obstacles, link_clearance

__all__ = ["FAMILIES", "Problem", "blocking_obstacles", "random_configuration", "random_lengths", "random_point", "random_problem"]

#: family -> (smallest n, description)
FAMILIES: dict[str, tuple[int, str]] = {
    "uniform": (3, "lengths uniform in [0.1, 1], any topology except empty"),
    "three_long": (3, "three links near 0.3 of the total plus short links: two components"),
    "connected": (4, "lengths uniform in [0.1, 1] with L2 + L3 < 1/2: connected"),
    "near_critical": (3, "L2 + L3 within 1e-5..1e-3 of 1/2, either side"),
    "grashof": (4, "four-bar with L1 + L4 < L2 + L3 (two circles); n must be 4"),
    "non_grashof": (4, "four-bar with L1 + L4 > L2 + L3 (one circle); n must be 4"),
    "equal": (5, "all lengths equal (a regular polygon): connected, exact zero partial sums"),
    "log_uniform": (4, "lengths log-uniform over three decades, connected"),
    "tiny_link": (4, "uniform lengths with one link at 1 to 10 times MIN_LINK_RATIO of the longest"),
    "boundary_band": (4, "L2 + L3 within TOPOLOGY_RTOL of 1/2, either side: counted as the boundary (non_manifold)"),
    "non_generic": (5, "a pair of links sums to exactly half the total, L2 + L3 < 1/2: connected, with singular "
                       "straight configurations (Fig. 1's six-bars)"),
}


@dataclass(frozen=True)
class Problem:
    """A planning problem: `lengths (n,)`, `start (n,)`, `goal (n,)` sharing the base angle."""

    lengths: np.ndarray
    start: np.ndarray
    goal: np.ndarray
    family: str


def _near_critical(n: int, rng: np.random.Generator, eps: float | None = None) -> np.ndarray | None:
    """L1 >= L2 >= L3 (+ shorts) with L2 + L3 = 1/2 + eps (default: 1e-5..1e-3, either side);
    None if this draw fails.

    A triangle (n = 3) always has three long links, so only eps > 0 exists there.
    """
    if eps is None:
        sign = 1.0 if n == 3 else rng.choice([-1.0, 1.0])
        eps = sign * 10.0 ** rng.uniform(-5, -3)
    pair = 0.5 + eps  # L2 + L3
    l2 = rng.uniform(pair / 2, min(pair, 0.5 - abs(eps)) * 0.999)
    l3 = pair - l2
    if n == 3:
        l1 = 1.0 - pair
        return np.array([l1, l2, l3]) if l2 <= l1 < 0.5 else None
    l1 = rng.uniform(l2, min(0.5 - 1e-6, 1.0 - pair))
    shorts_total = 1.0 - pair - l1
    if shorts_total <= 0:
        return None
    w = rng.uniform(0.2, 1.0, n - 3)
    shorts = shorts_total * w / w.sum()
    return np.concatenate([[l1, l2, l3], shorts]) if shorts.max() < l3 else None


def _non_generic(n: int, rng: np.random.Generator) -> np.ndarray | None:
    """Lengths (total 1) where links 0 and 1 sum to exactly 1/2, in binary fractions so that the
    sum is exact in floating point, with L2 + L3 < 1/2; None if this draw fails."""
    grid = 1 << 20
    a = int(rng.integers(grid // 8, grid // 3))  # links 0 and 1: a and 1/2 - a, neither half or more
    rest = rng.uniform(0.2, 1.0, n - 2)
    rest = np.floor(rest / rest.sum() * (grid // 2)).astype(np.int64)
    rest[-1] += grid // 2 - rest.sum()
    lengths = np.concatenate([[a, grid // 2 - a], rest]).astype(float) / grid
    return lengths if lengths.min() > 0 and classify(lengths).kind == "connected" else None


def random_lengths(n: int, family: str, rng: np.random.Generator) -> np.ndarray:
    """Lengths `(n,)` of the given family (see `FAMILIES`), shuffled so any link may be long."""
    if family not in FAMILIES:
        raise LengthsError(f"`family` must be one of {tuple(FAMILIES)}, got {family!r}", "family")
    smallest = FAMILIES[family][0]
    if n < smallest or (family in ("grashof", "non_grashof") and n != 4):
        raise LengthsError(f"`n` = {n} does not fit family {family!r}: it needs n >= {smallest} (four-bars: n = 4)", "n")
    for _ in range(10_000):
        if family == "three_long":
            shorts_total = rng.uniform(0.02, 0.2) if n > 3 else 0.0
            w = rng.uniform(0.9, 1.1, 3)
            longs = (1.0 - shorts_total) * w / w.sum()
            s = rng.uniform(0.1, 1.0, n - 3)
            lengths = np.concatenate([longs, shorts_total * s / max(s.sum(), 1e-300)])
        elif family == "near_critical":
            drawn = _near_critical(n, rng)
            if drawn is None:
                continue
            lengths = drawn
        elif family == "equal":
            lengths = np.ones(n)
        elif family == "log_uniform":
            lengths = 10.0 ** rng.uniform(-3, 0, n)
        elif family == "tiny_link":
            lengths = rng.uniform(0.1, 1.0, n)
            lengths[0] = MIN_LINK_RATIO * 10.0 ** rng.uniform(0.01, 1.0) * lengths[1:].max()
        elif family == "boundary_band":
            drawn = _near_critical(n, rng, eps=rng.choice([-1.0, 1.0]) * TOPOLOGY_RTOL * 10.0 ** rng.uniform(-3, -0.3))
            if drawn is None:
                continue
            lengths = drawn
        elif family == "non_generic":
            drawn = _non_generic(n, rng)
            if drawn is None:
                continue
            lengths = drawn
        else:
            lengths = rng.uniform(0.1, 1.0, n)
        kind = classify(lengths).kind
        wanted = {
            "three_long": kind == "two_components",
            "grashof": kind == "two_components",
            "non_grashof": kind == "connected",
            "connected": kind == "connected",
            "log_uniform": kind == "connected",
            "uniform": kind in ("connected", "two_components"),
            "near_critical": kind in ("connected", "two_components"),
            "equal": True,
            "tiny_link": kind in ("connected", "two_components"),
            "boundary_band": kind == "non_manifold",
            "non_generic": kind == "connected",
        }[family]
        if wanted:
            return rng.permutation(lengths / lengths.sum())
    raise LengthsError(f"could not draw lengths of family {family!r} for n = {n}")


def random_configuration(lengths: object, rng: np.random.Generator, base_angle: float = 0.0) -> np.ndarray:
    """A random exactly closed configuration `(n,)` with link 0 at `base_angle`, in O(n)."""
    L = as_lengths(lengths)
    if classify(L).kind == "empty":
        raise LengthsError("`lengths` admit no configuration: the longest link exceeds half the total")
    n = L.size
    chart = Chart.of_links(L, np.arange(n), float(base_angle))
    d, sigma = random_point(L, rng)
    return chart.angles(d[None, :], sigma)[0]


def random_problem(n: int, family: str, rng: np.random.Generator) -> Problem:
    """Random lengths of `family` and two random configurations with a common random base angle."""
    lengths = random_lengths(n, family, rng)
    base = float(rng.uniform(-np.pi, np.pi))
    start = random_configuration(lengths, rng, base)
    goal = random_configuration(lengths, rng, base)
    return Problem(lengths, start, goal, family)


def blocking_obstacles(problem: Problem, count: int, rng: np.random.Generator, tries: int = 50) -> list[dict] | None:
    """`count` obstacles (discs and convex pentagons, alternately) that the obstacle-free plan of
    `problem` runs into: each sits on a moving link at a sample in the middle three fifths of
    that plan, sized 1-6 % of the plan's swept box. Start and goal keep clear of them. None when
    `tries` draws all touched start or goal. Some of these problems have a winding certificate
    (start and goal wind differently about an obstacle), the others need a search."""
    linkage = Linkage(problem.lengths)
    path = plan(linkage, problem.start, problem.goal).path
    if path is None:
        return None
    joints = linkage.joint_positions(path)
    size = float(np.ptp(joints.reshape(-1, 2), axis=0).max())
    K, n = path.shape
    for _ in range(tries):
        specs: list[dict] = []
        for k in range(count):
            row, link = int(rng.integers(K // 5, 4 * K // 5 + 1)), int(rng.integers(1, n))
            c = joints[row, link] + rng.uniform(0.2, 0.8) * (joints[row, link + 1] - joints[row, link])
            r = float(rng.uniform(0.01, 0.06) * size)
            if k % 2 == 0:
                specs.append({"disc": {"center": c.tolist(), "radius": r}, "name": f"disc{k}"})
            else:
                turn = rng.uniform(0.0, 2.0 * np.pi, 5)
                specs.append({"polygon": (c + r * np.c_[np.cos(turn), np.sin(turn)]).tolist(), "name": f"polygon{k}"})
        dist, _ = link_clearance(linkage, np.stack([problem.start, problem.goal]), Obstacles.of(specs))
        if dist.min() > 0:
            return specs
    return None
