"""Kapovich-Millson topology of a planar closed chain: long links, kind of C-space, components.

Lengths are normalised to sum 1; with L1 >= L2 >= L3 the three longest (paper, Theorems 1-2):
L1 > 1/2 empty; L1 = 1/2 degenerate (one straight configuration); L2 + L3 < 1/2 connected;
L2 + L3 > 1/2 two components, told apart by the sign of cross(u_A, u_B) of two long links;
L2 + L3 = 1/2 connected but not a manifold. Equalities hold within `TOPOLOGY_RTOL`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .validate import as_lengths

#: Relative tolerance of the boundaries L1 = 1/2 and L2 + L3 = 1/2.
TOPOLOGY_RTOL = 1e-9

KINDS = ("empty", "degenerate", "connected", "two_components", "non_manifold")


@dataclass(frozen=True)
class Topology:
    """The C-space of a linkage with its base fixed.

    kind: one of `KINDS`.
    long_links: indices of the long links (pairwise sums above half the total), sorted;
        three exactly when `kind == "two_components"`.
    components: number of connected components (0 when empty).
    dimension: `n - 3`, 0 when degenerate, None when empty.
    margin: `L2 + L3 - 1/2` of the normalised lengths (positive: two components).
    excess: `L1 - 1/2` of the normalised lengths (positive: empty).
    note: a sentence for lengths on or near a boundary, else "".
    component_links: the three longest links whenever L2 + L3 > 1/2 as given (two components,
        and the far side of the non-manifold band too), whose cross product tells the
        components apart; () otherwise. Paths keep to one component wherever it is set.
    """

    kind: str
    long_links: tuple[int, ...]
    components: int
    dimension: int | None
    margin: float
    excess: float
    note: str = ""
    component_links: tuple[int, ...] = ()


def classify(lengths: np.ndarray) -> Topology:
    """Topology of already validated lengths `(n,)` (no input checks)."""
    n = lengths.size
    norm = lengths / lengths.sum()
    order = np.argsort(-norm, kind="stable")[:3].tolist()
    l1, l2, l3 = norm[order].tolist()
    excess = l1 - 0.5
    margin = l2 + l3 - 0.5
    if l2 + l3 > 0.5 + TOPOLOGY_RTOL:
        long_links = tuple(sorted(order))
    elif l1 + l2 > 0.5 + TOPOLOGY_RTOL:
        long_links = tuple(sorted(order[:2]))
    else:
        long_links = ()
    if excess > TOPOLOGY_RTOL:
        return Topology("empty", long_links, 0, None, margin, excess,
                        f"the longest link is {l1:.6g} of the total, more than half: no configuration closes")
    if excess >= -TOPOLOGY_RTOL:
        return Topology("degenerate", long_links, 1, 0, margin, excess,
                        "the longest link is half the total (within tolerance): the only configuration is straight")
    separating = tuple(sorted(order)) if margin > 0 else ()
    if margin > TOPOLOGY_RTOL:
        return Topology("two_components", long_links, 2, n - 3, margin, excess, component_links=separating)
    if margin >= -TOPOLOGY_RTOL:
        far = " (as given, just past it: two components that paths keep to)" if separating else ""
        return Topology("non_manifold", long_links, 1, n - 3, margin, excess,
                        "L2 + L3 equals half the total (within tolerance): C-space is connected "
                        f"but has singular (straight) configurations{far}", separating)
    return Topology("connected", long_links, 1, n - 3, margin, excess)


def topology(lengths: object) -> Topology:
    """Topology of the configuration space of `lengths` `(n,)` (validated)."""
    return classify(as_lengths(lengths))


def component_sign(long_links: tuple[int, ...], theta: np.ndarray) -> np.ndarray:
    """Component label (+1/-1) of configurations `theta` `(n,)` or `(K, n)` with three long links.

    `sign(cross(u_A, u_B))` for long links A < B < C; the cyclic pairs (B, C) and (C, A) carry
    the same sign, so the pair with the largest |cross| is used for robustness. Returns an int
    array of shape `()` or `(K,)`.
    """
    a, b, c = long_links
    th = np.asarray(theta, dtype=float)
    pairs = ((a, b), (b, c), (c, a))
    crosses = np.stack([np.sin(th[..., q] - th[..., p]) for p, q in pairs])
    pick = np.argmax(np.abs(crosses), axis=0)
    best = np.take_along_axis(crosses, pick[None, ...], axis=0)[0]
    return np.where(best >= 0, 1, -1)
