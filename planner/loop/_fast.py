"""The fast strategy: a few straight segments, each flipping many triangle signs at once (the
paper's first planned improvement, made complete).

One chart of single links in loop order from the base (other orders where a partial sum
vanishes at start or goal): a greedy point folds every triangle whose sign must change, the
segment to it keeps the start's signs, the folded ones switch there, and a second segment
reaches the goal. Leftover flips (rare, near the chain's end) take another segment. Measured
against charts sorted by link direction and a three-group hub configuration, this was as short
or shorter on every size tried (bench/plan.py), so it is the only route.
"""

from __future__ import annotations

import numpy as np

from planner.errors import ConstructionError

from .chart import ORDER_TRIES, Chart, candidate_orders
from .flips import EmptyFace, Leg, flip_legs, sample_legs
from .moves import Move, MoveKind, Route
from .sampling import Sampling


def _route(chart: Chart, order: np.ndarray, legs: list[Leg], sampling: Sampling) -> Route:
    rows, bounds = sample_legs(chart, legs, sampling)
    moves = tuple(Move(MoveKind.MULTI_ACCORDION, int(bounds[i]), int(bounds[i + 1]),
                       tuple(sorted(int(order[t + 1]) for t in leg.flips))) for i, leg in enumerate(legs))
    return Route(rows, moves)


def fast_route(lengths: np.ndarray, start: np.ndarray, goal: np.ndarray, sampling: Sampling) -> Route:
    """The route from `start` to `goal` (both exactly closed, same base angle) in a connected C-space."""
    failures = []
    for order in candidate_orders(lengths):
        chart = Chart.of_links(lengths, order, float(start[0]))
        coords = chart.usable_coordinates(start, goal)
        if coords is None:
            failures.append("a partial sum vanishes at start or goal")
            continue
        try:
            return _route(chart, order, flip_legs(chart, coords), sampling)
        except EmptyFace as exc:
            raise ConstructionError(
                f"triangle of link {int(order[exc.index + 1])} cannot flip although the C-space "
                "is connected (lengths too close to a topology boundary?)"
            ) from None
        except ConstructionError as exc:
            failures.append(str(exc))
    raise ConstructionError(
        f"no link order among {ORDER_TRIES} tried gives a usable chart: {failures[-1]}"
    )
