# Included by _core.pyx: a chart's greedy point, the one that folds the triangles a fast-route leg
# must flip (the twin of `planner.loop.chart.build_point` with `planner.loop.flips._greedy_pick`).


def greedy_point(const double[::1] L, const unsigned char[::1] need, const double[::1] target, double floor,
                 double tol, double interval_tol, double slack, double[::1] d, unsigned char[::1] flipped) -> tuple:
    """The point `d (m-1,)` that `build_point(L, _greedy_pick(need, target, floor, tol), floor=floor)`
    builds for unit lengths `L (m,)`, the triangles that must flip `need (m-2,)` and the target
    diagonals `target (m-1,)`; and `flipped (m-2,)`: the needed triangles degenerate there (to
    `tol`, `Chart.degenerate`). `interval_tol` and `slack` are `build_point`'s (`INTERVAL_TOL`,
    `ANCHOR_SLACK`). Returns `(index, lo, hi)`: index -1, or the index whose feasible interval
    `[lo, hi]` is empty (then `d` is incomplete)."""
    cdef Py_ssize_t m = L.shape[0], i, k, tail, bad = -1
    cdef double bad_lo = 0.0, bad_hi = 0.0
    cdef double prev, tri_lo, tri_hi, rest, top, fut_lo, fut_hi, lo, hi, value, goal, v, btol
    cdef bint chosen
    cdef double* prefix = <double*>malloc((2 * m + 2) * sizeof(double))
    cdef double* seg_max
    cdef Py_ssize_t* cum = <Py_ssize_t*>malloc((m + 1) * sizeof(Py_ssize_t))
    if prefix == NULL or cum == NULL:
        free(prefix)
        free(cum)
        raise MemoryError("the compiled core's scratch for a chart's point")
    seg_max = prefix + m + 1
    try:
        with nogil:
            d[0] = L[0]
            d[m - 2] = L[m - 1]
            if m >= 4:
                prefix[0] = 0.0
                for k in range(m):
                    prefix[k + 1] = prefix[k] + L[k]
                seg_max[m - 1] = L[m - 1]  # max L[p..m-1]: the chain closes at index m - 1
                for k in range(m - 2, 0, -1):
                    seg_max[k] = L[k] if L[k] > seg_max[k + 1] else seg_max[k + 1]
                cum[0] = 0
                for k in range(m - 2):
                    cum[k + 1] = cum[k] + need[k]
                btol = interval_tol * prefix[m]
                for i in range(1, m - 2):
                    prev = d[i - 1]
                    tri_lo = fabs(prev - L[i])
                    tri_hi = prev + L[i]
                    rest = prefix[m] - prefix[i + 1]
                    top = seg_max[i + 1]
                    fut_lo = 0.0 - rest
                    v = 2.0 * top - rest - 0.0
                    fut_lo = v if v > fut_lo else fut_lo
                    fut_hi = 0.0 + rest
                    lo = fut_lo if fut_lo > tri_lo else tri_lo
                    hi = fut_hi if fut_hi < tri_hi else tri_hi
                    if lo > hi:
                        if lo - hi > slack * btol:
                            bad, bad_lo, bad_hi = i, lo, hi
                            break
                        lo = hi = 0.5 * (lo + hi)
                    if lo < floor < hi:
                        lo = floor
                    # the greedy pick
                    chosen = False
                    tail = cum[m - 2] - cum[i]  # triangles i .. m-3 fold at a future bound
                    if tail > need[i - 1]:
                        for k in range(2):
                            v = fut_lo if k == 0 else fut_hi
                            if v > 0 and lo - tol <= v <= hi + tol and v >= floor:
                                value, chosen = v, True
                                break
                    if not chosen:
                        goal = lo if lo > target[i] else target[i]
                        goal = hi if hi < goal else goal
                        value = goal
                        if need[i - 1]:
                            for k in range(2):  # the fold nearer the target; the lower one on a tie
                                v = tri_lo if k == 0 else tri_hi
                                if lo - tol <= v <= hi + tol and v >= floor:
                                    if not chosen or fabs(v - goal) < fabs(value - goal):
                                        value, chosen = v, True
                    v = lo if lo > value else value
                    d[i] = hi if hi < v else v
            for k in range(m - 2 if bad < 0 else 0):
                v = d[k + 1]
                flipped[k] = need[k] and (fabs(v - (d[k] + L[k + 1])) <= tol or fabs(v - fabs(d[k] - L[k + 1])) <= tol)
    finally:
        free(prefix)
        free(cum)
    return bad, bad_lo, bad_hi


def chart_coordinates(const double[:, :] theta, const double[::1] L, const Py_ssize_t[::1] links, double min_angle,
                      double[:, ::1] d, signed char[:, ::1] sigma):
    """Diagonals `d (R, m-1)` and triangle signs `sigma (R, m-2)` of the closed configurations
    `theta (R, n)` in a chart of single links, `L (m,)` their lengths and `links (m,)` the link at
    each chart position (`planner.loop.chart.Chart.coordinates`' arithmetic, row by row): the
    partial sums of the link vectors, their lengths, and each triangle's orientation, 0 where its
    angle at the origin is within `min_angle` of 0 or pi. MemoryError if its scratch cannot be had."""
    cdef Py_ssize_t R = theta.shape[0], m = L.shape[0], r, j
    cdef double ax, ay, bx, by, cross, dot, alpha
    cdef double* buf = <double*>malloc((4 * m + 2) * sizeof(double))
    cdef double* th
    cdef double* s
    cdef double* c
    cdef double* sy
    if buf == NULL:
        raise MemoryError("the compiled core's scratch for a chart's coordinates")
    th, s, c, sy = buf, buf + m, buf + 2 * m, buf + 3 * m
    try:
        with nogil:
            for r in range(R):
                for j in range(m):
                    th[j] = theta[r, links[j]]
                _sincos_row(th, m, s, c)
                ax = 0.0
                ay = 0.0
                for j in range(m - 1):  # the partial sums s_1 .. s_{m-1}: into c (x) and sy (y)
                    ax = ax + L[j] * c[j]
                    ay = ay + L[j] * s[j]
                    c[j] = ax
                    sy[j] = ay
                for j in range(m - 1):
                    d[r, j] = hypot(c[j], sy[j])
                d[r, 0] = L[0]
                d[r, m - 2] = L[m - 1]
                for j in range(m - 2):
                    ax, ay, bx, by = c[j], sy[j], c[j + 1], sy[j + 1]
                    cross = ax * by - ay * bx
                    dot = ax * bx + ay * by
                    alpha = atan2(fabs(cross), dot)
                    sigma[r, j] = 0 if (alpha < min_angle or alpha > M_PI - min_angle) else (1 if cross >= 0 else -1)
    finally:
        free(buf)
