# Included by _core.pyx: a chart's points and coordinates. The legs of the fast route (the twin of
# `planner.loop.flips.flip_legs`, with `planner.loop.chart.build_point`, its greedy and nearest picks,
# and `faces`), and the coordinates of configurations in a chart of single links (the twin of
# `Chart.coordinates`).

# flip_points' statuses besides FLIPPED (each names what `flip_legs` raises)
cdef enum:
    FLIPPED = 0
    EMPTY_FACE = 1  # a triangle must flip and its face is empty: no path (index)
    VANISHING_FACE = 2  # a face with only points of vanishing diagonals
    NOT_DEGENERATE = 3  # a face point where its triangle is not degenerate (index)
    INFEASIBLE = 4  # build_point: an empty feasible interval (index, lo, hi)
    ANCHOR_OUTSIDE = 5  # build_point: an anchor outside its triangle interval (index, value)


cdef struct Point:
    # what build_point reads: unit lengths L (m,), its prefix sums (m + 1,), and scratch
    const double* L
    Py_ssize_t m
    double* prefix  # (m + 1,)
    double* seg_max  # (m,)
    double* fixed  # (m,) an anchor's value, NaN where none
    Py_ssize_t* nxt  # (m,)
    Py_ssize_t* cum  # (m,)
    double interval_tol
    double slack
    Py_ssize_t bad  # the failing index
    double bad_lo
    double bad_hi


cdef int _build_point(Point* g, bint greedy, const unsigned char* need, const double* target, double floor, double tol,
                      double* d) noexcept nogil:
    """`build_point(L, pick, anchors, floor)` with `g.fixed`'s anchors, pick `_greedy_pick(need,
    target, floor, tol)` or (not greedy) `nearest_pick(target)`, into `d (m-1,)`; a status."""
    cdef Py_ssize_t m = g.m, i, k, a, start, tail
    cdef const double* L = g.L
    cdef double prev, tri_lo, tri_hi, rest, top, fut_lo, fut_hi, lo, hi, value, goal, v, x, btol
    cdef bint chosen
    d[0] = L[0]
    d[m - 2] = L[m - 1]
    if m < 4:
        return FLIPPED
    g.fixed[m - 1] = 0.0  # the chain closes: |s_m| = 0
    start = 1
    for a in range(1, m):  # seg_max[p] = max L[p..a] for the anchor a that closes the segment holding p
        if g.fixed[a] != g.fixed[a]:
            continue
        g.seg_max[a] = L[a]
        g.nxt[a] = a
        for k in range(a - 1, start - 1, -1):
            g.seg_max[k] = L[k] if L[k] > g.seg_max[k + 1] else g.seg_max[k + 1]
            g.nxt[k] = a
        start = a + 1
    if greedy:
        g.cum[0] = 0
        for k in range(m - 2):
            g.cum[k + 1] = g.cum[k] + need[k]
    btol = g.interval_tol * g.prefix[m]
    for i in range(1, m - 2):
        prev = d[i - 1]
        tri_lo = fabs(prev - L[i])
        tri_hi = prev + L[i]
        if g.fixed[i] == g.fixed[i]:
            value = g.fixed[i]
            if not (tri_lo - g.slack * btol <= value <= tri_hi + g.slack * btol):
                g.bad, g.bad_lo = i, value
                return ANCHOR_OUTSIDE
            d[i] = value
            continue
        a = g.nxt[i]
        x = g.fixed[a]
        rest = g.prefix[a + 1] - g.prefix[i + 1]
        top = g.seg_max[i + 1]
        fut_lo = x - rest
        v = 2.0 * top - rest - x
        fut_lo = v if v > fut_lo else fut_lo
        fut_hi = x + rest
        lo = fut_lo if fut_lo > tri_lo else tri_lo
        hi = fut_hi if fut_hi < tri_hi else tri_hi
        if lo > hi:
            if lo - hi > g.slack * btol:
                g.bad, g.bad_lo, g.bad_hi = i, lo, hi
                return INFEASIBLE
            lo = hi = 0.5 * (lo + hi)
        if lo < floor < hi:
            lo = floor
        goal = lo if lo > target[i] else target[i]
        goal = hi if hi < goal else goal
        value = goal
        if greedy:
            chosen = False
            tail = g.cum[a if a < m - 2 else m - 2] - g.cum[i]  # triangles i .. anchor-1 fold at a future bound
            if tail > need[i - 1]:
                for k in range(2):
                    v = fut_lo if k == 0 else fut_hi
                    if v > 0 and lo - tol <= v <= hi + tol and v >= floor:
                        value, chosen = v, True
                        break
            if not chosen and need[i - 1]:
                for k in range(2):  # the fold nearer the target; the lower one on a tie
                    v = tri_lo if k == 0 else tri_hi
                    if lo - tol <= v <= hi + tol and v >= floor:
                        if not chosen or fabs(v - goal) < fabs(value - goal):
                            value, chosen = v, True
        v = lo if lo > value else value
        d[i] = hi if hi < v else v
    return FLIPPED


cdef void _degenerate(const double* L, Py_ssize_t m, const double* d, const unsigned char* need, double tol,
                      unsigned char* flipped) noexcept nogil:
    """`need & Chart.degenerate(d)` into `flipped (m-2,)`."""
    cdef Py_ssize_t k
    cdef double b
    for k in range(m - 2):
        b = d[k + 1]
        flipped[k] = need[k] and (fabs(b - (d[k] + L[k + 1])) <= tol or fabs(b - fabs(d[k] - L[k + 1])) <= tol)


cdef inline double _max3(double a, double b, double c) noexcept nogil:
    a = b if b > a else a
    return c if c > a else a


cdef void _face(const double* L, Py_ssize_t m, Py_ssize_t j, double floor, double tol_sum, double* width, double* x,
                double* y) noexcept nogil:
    """`planner.loop.chart.faces` for triangle index `j`: its `width`, `x` and `y`."""
    cdef Py_ssize_t k
    cdef double c = L[j + 1], pre_sum = 0.0, pre_max = 0.0, suf_sum = 0.0, suf_max = 0.0
    cdef double x_lo, x_hi, y_lo, y_hi, lo, hi, v, best_lo = 0.0, best_hi = 0.0, best = -INFINITY
    cdef int way, chosen = 0
    for k in range(j + 1):
        pre_sum = pre_sum + L[k]
        pre_max = L[k] if L[k] > pre_max else pre_max
    for k in range(m - 1, j + 1, -1):
        suf_sum = suf_sum + L[k]
        suf_max = L[k] if L[k] > suf_max else suf_max
    v = 2 * pre_max - pre_sum
    x_lo = v if v > 0.0 else 0.0
    x_hi = pre_sum
    v = 2 * suf_max - suf_sum
    y_lo = v if v > 0.0 else 0.0
    y_hi = suf_sum
    for way in range(3):  # y = x + c, y = x - c, y = c - x, within the tail's reach and the floor
        if way == 0:
            lo = _max3(x_lo + c, y_lo, c + floor)
            hi = x_hi + c if x_hi + c < y_hi else y_hi
        elif way == 1:
            lo = _max3((x_lo if x_lo > c else c) - c, y_lo, floor)
            hi = x_hi - c if x_hi - c < y_hi else y_hi
        else:
            lo = _max3(c - (x_hi if x_hi < c else c), y_lo, floor)
            v = c - (x_lo if x_lo > floor else floor)
            hi = v if v < y_hi else y_hi
        if hi - lo > best:
            best, best_lo, best_hi, chosen = hi - lo, lo, hi, way
    y[0] = 0.5 * (best_lo + best_hi)
    x[0] = y[0] - c if chosen == 0 else (y[0] + c if chosen == 1 else c - y[0])
    width[0] = best + tol_sum


def flip_points(const double[::1] L, const double[::1] d_g, const signed char[::1] s_x, const signed char[::1] s_g,
                double floor, double tol, double interval_tol, double tol_sum, double slack, double[:, ::1] points,
                unsigned char[:, ::1] flips) -> tuple:
    """The points of `planner.loop.flips.flip_legs` in a chart of unit lengths `L (m,)`, from signs
    `s_x (m-2,)` to the goal `(d_g (m-1,), s_g)`: point k into `points[k]` `(m-1,)` and the triangles
    that flip there into `flips[k]` `(m-2,)` (both with room for `m-2` points). `floor`, `tol` are
    flip_legs', `interval_tol` and `slack` build_point's, `tol_sum` faces' slack (`INTERVAL_TOL`
    times the sum of `L`). Returns `(status, points, index, lo, hi)`: status 0 with the count of
    points, else what failed (the `_chart.pxi` statuses) and where."""
    cdef Py_ssize_t m = L.shape[0], P = 0, k, t
    cdef int status = FLIPPED
    cdef bint any_need, any_flip
    cdef double width, fx, fy
    cdef Point g
    cdef unsigned char* need = <unsigned char*>malloc(m)
    cdef double* buf = <double*>malloc((4 * m + 2) * sizeof(double))
    cdef Py_ssize_t* ibuf = <Py_ssize_t*>malloc((2 * m + 1) * sizeof(Py_ssize_t))
    if need == NULL or buf == NULL or ibuf == NULL:
        free(need)
        free(buf)
        free(ibuf)
        raise MemoryError("the compiled core's scratch for a chart's points")
    g.L, g.m, g.prefix, g.seg_max, g.fixed = &L[0], m, buf, buf + m + 1, buf + 2 * m + 1
    g.nxt, g.cum, g.interval_tol, g.slack, g.bad, g.bad_lo, g.bad_hi = ibuf, ibuf + m, interval_tol, slack, -1, 0.0, 0.0
    try:
        with nogil:
            g.prefix[0] = 0.0
            for k in range(m):
                g.prefix[k + 1] = g.prefix[k] + L[k]
            for k in range(m - 2):
                need[k] = s_x[k] != 0 and s_g[k] != 0 and s_x[k] != s_g[k]
            while status == FLIPPED:
                any_need = False
                for k in range(m - 2):
                    any_need = any_need or need[k]
                if not any_need:
                    break
                for k in range(m):
                    g.fixed[k] = NAN
                status = _build_point(&g, True, need, &d_g[0], floor, tol, &points[P, 0])
                if status != FLIPPED:
                    break
                _degenerate(&L[0], m, &points[P, 0], need, tol, &flips[P, 0])
                any_flip = False
                for k in range(m - 2):
                    any_flip = any_flip or flips[P, k]
                if not any_flip:  # the greedy point missed: a point on the first needed face that has one
                    t = -1
                    for k in range(m - 2):
                        if need[k]:
                            _face(&L[0], m, k, floor, tol_sum, &width, &fx, &fy)
                            if width >= 0:
                                t = k
                                break
                    if t < 0:
                        status = VANISHING_FACE
                        for k in range(m - 2):
                            if need[k]:
                                _face(&L[0], m, k, 0.0, tol_sum, &width, &fx, &fy)
                                if width < 0:
                                    status, g.bad = EMPTY_FACE, k
                                    break
                        break
                    for k in range(m):
                        g.fixed[k] = NAN
                    g.fixed[t], g.fixed[t + 1] = fx, fy
                    status = _build_point(&g, False, need, &d_g[0], floor, tol, &points[P, 0])
                    if status != FLIPPED:
                        break
                    _degenerate(&L[0], m, &points[P, 0], need, tol, &flips[P, 0])
                    if not flips[P, t]:
                        status, g.bad = NOT_DEGENERATE, t
                        break
                for k in range(m - 2):
                    need[k] = need[k] and not flips[P, k]
                P += 1
    finally:
        free(need)
        free(buf)
        free(ibuf)
    return status, P, g.bad, g.bad_lo, g.bad_hi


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
