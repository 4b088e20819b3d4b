# Included by _core.pyx: the certified check's decisions over a block of steps, each one pass over
# the steps' links without temporaries (`planner.obstacles.clearance`: `loose_sides`,
# `uncertain_steps`, `step_summary`, `least_bound`; their numpy twins are the module's
# `*_reference` functions). A clearance `v` (a distance less the margin, less a travel bound) is
# clear when `v >= 0`, or `v > 0` when the margin is 0 (`strict`): `clearance.is_clear`; NaN is
# never clear. Each sum is the numpy twin's, in its order.


cdef inline bint _not_clear(double v, bint strict) noexcept nogil:
    return not (v > 0.0) if strict else not (v >= 0.0)


cdef inline double _min_nan(double x, double y) noexcept nogil:
    """numpy's `minimum`: NaN when either is."""
    if x != x or y != y:
        return NAN
    return x if x < y else y


def loose_sides(const double[:, ::1] dist, const double[:, ::1] capped_at, const double[:, ::1] half,
                const int64_t[::1] a, const int64_t[::1] b, const int64_t[::1] active, double margin, bint strict,
                unsigned char[::1] before, unsigned char[::1] after):
    """For each step `j` (rows `a[j]`, `b[j]`, travel bounds `half[active[j]]`): whether some link
    of row `a[j]` (`before`) or of row `b[j]` (`after`) is not clear over the step while its
    distance is only a lower bound (at or above its cap), filled in place (0 or 1)."""
    cdef Py_ssize_t m = a.shape[0], n = dist.shape[1], j, i, ra, rb, s
    cdef double da, db, h
    cdef bint fa, fb
    with nogil:
        for j in range(m):
            ra = a[j]
            rb = b[j]
            s = active[j]
            fa = False
            fb = False
            for i in range(1, n):
                h = half[s, i - 1]
                da = dist[ra, i]
                db = dist[rb, i]
                if not fa and _not_clear((da - margin) - h, strict) and da >= capped_at[ra, i]:
                    fa = True
                if not fb and _not_clear((db - margin) - h, strict) and db >= capped_at[rb, i]:
                    fb = True
                if fa and fb:
                    break
            before[j] = fa
            after[j] = fb


def uncertain_steps(const double[:, ::1] dist, const double[:, ::1] half, const int64_t[::1] a,
                    const int64_t[::1] b, const int64_t[::1] active, double margin, bint strict,
                    unsigned char[::1] out):
    """For each step `j` (rows `a[j]`, `b[j]`, travel bounds `half[active[j]]`): whether some link
    is not certified clear over it (the lesser of its two distances, less the margin and its
    travel bound, not clear), filled in place (0 or 1)."""
    cdef Py_ssize_t m = a.shape[0], n = dist.shape[1], j, i, ra, rb, s
    cdef bint found
    with nogil:
        for j in range(m):
            ra = a[j]
            rb = b[j]
            s = active[j]
            found = False
            for i in range(1, n):
                if _not_clear((_min_nan(dist[ra, i], dist[rb, i]) - margin) - half[s, i - 1], strict):
                    found = True
                    break
            out[j] = found


def step_summary(const double[:, ::1] dist, const double[:, ::1] capped_at, const double[:, ::1] half,
                 double margin, unsigned char[::1] loose, double[::1] loose_least):
    """Over a block's steps (rows `k`, `k + 1` of `dist (K, n)`, travel bounds `half (K-1, n-1)`),
    each link's certified bound `min(clear_k, clear_k+1) - half` (`clear = dist - margin`), loose
    where its nearer side's distance is only a lower bound: whether each step has a loose bound
    (`loose`) and its least (`loose_least`, inf without), filled in place; returns the least bound
    that is not loose (inf without; NaN propagates as numpy's `min` does)."""
    cdef Py_ssize_t K = dist.shape[0], n = dist.shape[1], k, i
    cdef double ca, cb, bound, least = INFINITY, mine
    cdef bint ia, ib, lo, any_loose
    with nogil:
        for k in range(K - 1):
            any_loose = False
            mine = INFINITY
            for i in range(1, n):
                ca = dist[k, i] - margin
                cb = dist[k + 1, i] - margin
                bound = _min_nan(ca, cb) - half[k, i - 1]
                ia = dist[k, i] >= capped_at[k, i]
                ib = dist[k + 1, i] >= capped_at[k + 1, i]
                lo = (ia and ca <= cb) or (ib and cb <= ca)
                if lo:
                    any_loose = True
                    mine = _min_nan(mine, bound)
                else:
                    least = _min_nan(least, bound)
            loose[k] = any_loose
            loose_least[k] = mine
    return least


def least_bound(const double[:, ::1] dist, const double[:, ::1] half, double margin):
    """The least certified bound over a block's steps (as `step_summary`'s), and where: `(value, k,
    i)` with `i` counting the moving links from 0, the first in row order (the first NaN if any, as
    numpy's `argmin`)."""
    cdef Py_ssize_t K = dist.shape[0], n = dist.shape[1], k, i, bk = 0, bi = 0
    cdef double bound, best = INFINITY
    cdef bint first = True
    with nogil:
        for k in range(K - 1):
            for i in range(1, n):
                bound = _min_nan(dist[k, i] - margin, dist[k + 1, i] - margin) - half[k, i - 1]
                if bound != bound:
                    best, bk, bi = bound, k, i - 1
                    break
                if first or bound < best:
                    best, bk, bi = bound, k, i - 1
                    first = False
            if best != best:
                break
    return best, bk, bi
