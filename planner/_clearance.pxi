# Included by _core.pyx: each link's distance to its nearest obstacle, for rows of a single loop's
# link angles, the twin of `planner.obstacles.model.link_clearance_reference` (the same joint
# positions, bounding circles and exact distances, one row at a time in one pass).
#
# Obstacles come as flat arrays: per obstacle its kind (0 a point or a disc, 1 a convex polygon),
# centre `px, py` and `radius` (points and discs), anchor `ox, oy` and `reach` (the circle that
# holds it), and its vertices `lo .. hi` in `vx, vy` with each one's edge to the next `ex, ey`
# and `1 / |edge|^2` `einv`.

cdef enum:
    CHUNK_LINKS = 32  # links per bounding circle (planner.obstacles.model.CHUNK)


cdef inline double _segment_point2(double ax, double ay, double dx, double dy, double inv, double px,
                                   double py) noexcept nogil:
    """The squared distance from `(px, py)` to the segment from `(ax, ay)` along `(dx, dy)` (`1 / inv`
    its squared length)."""
    cdef double rx = px - ax, ry = py - ay, t
    t = rx * dx
    t = t + ry * dy
    t = t * inv
    t = 0.0 if t < 0.0 else (1.0 if t > 1.0 else t)
    rx = rx - t * dx
    ry = ry - t * dy
    return rx * rx + ry * ry


cdef double _segment_polygon(double ax, double ay, double dx, double dy, double inv, const double* vx,
                             const double* vy, const double* ex, const double* ey, const double* einv,
                             Py_ssize_t lo, Py_ssize_t hi) noexcept nogil:
    """The distance of the segment to the convex polygon of vertices `lo .. hi`: 0 where they meet
    (no separating axis among the edges' normals and the segment's own), else the least distance
    from a vertex to the segment or from an end of the segment to an edge."""
    cdef double bx = ax + dx, by = ay + dy, best = INFINITY, x0, y0, gx, gy, cross, d
    cdef bint apart = False, left = True, right = True
    cdef Py_ssize_t v
    for v in range(lo, hi):
        x0 = vx[v]
        y0 = vy[v]
        gx = ex[v]
        gy = ey[v]
        if ((ax - x0) * gy - (ay - y0) * gx) > 0 and ((bx - x0) * gy - (by - y0) * gx) > 0:
            apart = True
        cross = dx * (y0 - ay) - dy * (x0 - ax)
        left = left and cross > 0
        right = right and cross < 0
        d = _segment_point2(ax, ay, dx, dy, inv, x0, y0)
        best = d if d < best else best
        d = _segment_point2(x0, y0, gx, gy, einv[v], ax, ay)
        best = d if d < best else best
        d = _segment_point2(x0, y0, gx, gy, einv[v], bx, by)
        best = d if d < best else best
    if not (apart or left or right):
        return 0.0
    return sqrt(best)


cdef inline double _exact(Py_ssize_t j, double ax, double ay, double dx, double dy, double inv, const int* kind,
                          const double* px, const double* py, const double* radius, const Py_ssize_t* lo,
                          const Py_ssize_t* hi, const double* vx, const double* vy, const double* ex,
                          const double* ey, const double* einv) noexcept nogil:
    """The segment's exact distance to obstacle `j`."""
    cdef double d
    if kind[j] == 1:
        return _segment_polygon(ax, ay, dx, dy, inv, vx, vy, ex, ey, einv, lo[j], hi[j])
    d = sqrt(_segment_point2(ax, ay, dx, dy, inv, px[j], py[j])) - radius[j]
    return d if d > 0.0 else 0.0


cdef inline void _joints(const double* th, const double* lengths, Py_ssize_t n, double* s, double* co, double* xs,
                         double* ys) noexcept nogil:
    """The joints `xs, ys` `(n + 1,)` of one row of link angles `th` `(n,)` (the base's at the
    origin), `s, co` the angles' sines and cosines."""
    cdef Py_ssize_t i
    _sincos_row(th, n, s, co)
    xs[0] = 0.0
    ys[0] = 0.0
    for i in range(n):
        xs[i + 1] = xs[i] + lengths[i] * co[i]
        ys[i + 1] = ys[i] + lengths[i] * s[i]


cdef inline void _nearest(Py_ssize_t i, const double* xs, const double* ys, const double* inv, Py_ssize_t M,
                          const int* kind, const double* px, const double* py, const double* radius,
                          const Py_ssize_t* lo, const Py_ssize_t* hi, const double* vx, const double* vy,
                          const double* ex, const double* ey, const double* einv, double* best,
                          int64_t* arg) noexcept nogil:
    """Link `i`'s exact distance to each obstacle, `best` and `arg` lowered to the nearest one's
    where it is below `best`."""
    cdef Py_ssize_t j
    cdef double d
    for j in range(M):
        d = _exact(j, xs[i], ys[i], xs[i + 1] - xs[i], ys[i + 1] - ys[i], inv[i], kind, px, py, radius, lo, hi, vx, vy,
                   ex, ey, einv)
        if d < best[0]:
            best[0] = d
            arg[0] = j


def link_clearance(const double[:, :] theta, const double[::1] lengths, const double[:, :] caps, bint exact,
                   const int[::1] kind, const double[::1] px, const double[::1] py, const double[::1] radius,
                   const double[::1] ox, const double[::1] oy, const double[::1] reach, const Py_ssize_t[::1] lo,
                   const Py_ssize_t[::1] hi, const double[::1] vx, const double[::1] vy, const double[::1] ex,
                   const double[::1] ey, const double[::1] einv, double[:, ::1] dist, int64_t[:, ::1] which):
    """Each link's distance to its nearest obstacle `dist` and that obstacle `which` `(R, n)`, for
    link angles `theta` `(R, n)` with `lengths` `(n,)`, filled in place (`dist` starts at inf,
    `which` at 0): exactly for every link and obstacle when `exact`, else exactly only below each
    entry's cap `caps` `(R, n)` and a lower bound at or above it (from the circles round
    `CHUNK_LINKS` links together, then round each link). MemoryError if its scratch cannot be had."""
    cdef Py_ssize_t R = theta.shape[0], n = theta.shape[1], M = kind.shape[0], r, i, j, c, start, end, b
    cdef double x0, x1, y0, y1, cx, cy, rad, limit, bound, far, d, mx, my
    cdef int64_t far_arg
    cdef double* buf = <double*>malloc((6 * n + 2) * sizeof(double))
    cdef double* th = buf
    cdef double* s = buf + n
    cdef double* co = buf + 2 * n
    cdef double* xs = buf + 3 * n  # n + 1 joints
    cdef double* ys = buf + 4 * n + 1
    cdef double* inv = buf + 5 * n + 2
    cdef const int* pk = &kind[0]
    cdef const Py_ssize_t* plo = &lo[0]
    cdef const Py_ssize_t* phi = &hi[0]
    cdef const double* pvx = &vx[0] if vx.shape[0] else NULL
    cdef const double* pvy = &vy[0] if vy.shape[0] else NULL
    cdef const double* pex = &ex[0] if ex.shape[0] else NULL
    cdef const double* pey = &ey[0] if ey.shape[0] else NULL
    cdef const double* pei = &einv[0] if einv.shape[0] else NULL
    if buf == NULL:
        raise MemoryError("the compiled core's scratch for a row of link clearances")
    try:
        with nogil:
            for i in range(n):
                inv[i] = 1.0 / (lengths[i] * lengths[i])
            for r in range(R):
                for i in range(n):
                    th[i] = theta[r, i]
                _joints(th, &lengths[0], n, s, co, xs, ys)
                if exact:
                    for i in range(n):
                        _nearest(i, xs, ys, inv, M, pk, &px[0], &py[0], &radius[0], plo, phi, pvx, pvy, pex, pey, pei,
                                 &dist[r, i], &which[r, i])
                    continue
                for c in range((n + CHUNK_LINKS - 1) // CHUNK_LINKS):
                    start = c * CHUNK_LINKS
                    end = start + CHUNK_LINKS if start + CHUNK_LINKS < n else n  # the chunk's last joint
                    x0 = xs[end]
                    x1 = xs[end]
                    y0 = ys[end]
                    y1 = ys[end]
                    limit = -INFINITY
                    for i in range(start, end):
                        x0 = xs[i] if xs[i] < x0 else x0
                        x1 = xs[i] if xs[i] > x1 else x1
                        y0 = ys[i] if ys[i] < y0 else y0
                        y1 = ys[i] if ys[i] > y1 else y1
                        limit = caps[r, i] if caps[r, i] > limit else limit
                    cx = 0.5 * (x0 + x1)
                    cy = 0.5 * (y0 + y1)
                    rad = 0.5 * sqrt((x1 - x0) * (x1 - x0) + (y1 - y0) * (y1 - y0))
                    far = INFINITY
                    far_arg = 0
                    for j in range(M):
                        bound = sqrt((cx - ox[j]) * (cx - ox[j]) + (cy - oy[j]) * (cy - oy[j]))
                        bound = bound - (rad + reach[j])
                        if not bound < limit:
                            if bound < far:
                                far = bound
                                far_arg = j
                            continue
                        for i in range(start, end):  # the near chunk's links one by one
                            mx = xs[i] + 0.5 * (xs[i + 1] - xs[i])
                            my = ys[i] + 0.5 * (ys[i + 1] - ys[i])
                            d = sqrt((mx - ox[j]) * (mx - ox[j]) + (my - oy[j]) * (my - oy[j]))
                            d = d - (0.5 * lengths[i] + reach[j])
                            if d < caps[r, i]:
                                if pk[j] == 1:  # the segment's distance to the polygon's circle first
                                    d = sqrt(_segment_point2(xs[i], ys[i], xs[i + 1] - xs[i], ys[i + 1] - ys[i],
                                                             inv[i], ox[j], oy[j])) - reach[j]
                                    if d < caps[r, i]:
                                        d = _exact(j, xs[i], ys[i], xs[i + 1] - xs[i], ys[i + 1] - ys[i], inv[i],
                                                   pk, &px[0], &py[0], &radius[0], plo, phi, pvx, pvy, pex, pey,
                                                   pei)
                                else:
                                    d = _exact(j, xs[i], ys[i], xs[i + 1] - xs[i], ys[i + 1] - ys[i], inv[i], pk,
                                               &px[0], &py[0], &radius[0], plo, phi, pvx, pvy, pex, pey, pei)
                            if d < dist[r, i]:
                                dist[r, i] = d
                                which[r, i] = j
                    for i in range(start, end):
                        if far < dist[r, i]:
                            dist[r, i] = far
                            which[r, i] = far_arg
    finally:
        free(buf)


def half_travel(const double[:, :] before, const double[:, :] after, const double[::1] lengths, double[:, ::1] out):
    """The travel bound `D_i / 2` `out` `(R, n - 1)` of each moving link over the steps from
    `before` to `after` `(R, n)` (`planner.obstacles.clearance`'s rule: half the lesser of the
    links' `l_j |dtheta_j|` summed from the base either way round), filled in place; the twin of
    `clearance.half_travel`, summed in its order. MemoryError if its scratch cannot be had."""
    cdef Py_ssize_t R = before.shape[0], n = before.shape[1], r, i
    cdef double total
    cdef double* buf = <double*>malloc((2 * n + 1) * sizeof(double))
    cdef double* moved = buf
    cdef double* forward = buf + n
    if buf == NULL:
        raise MemoryError("the compiled core's scratch for a row of travel bounds")
    try:
        with nogil:
            for r in range(R):
                total = 0.0
                for i in range(n):
                    moved[i] = fabs(after[r, i] - before[r, i]) * lengths[i]
                    total = total + moved[i]
                    forward[i] = total
                total = 0.0
                for i in range(n - 1, 0, -1):
                    total = total + moved[i]
                    out[r, i - 1] = 0.5 * (forward[i] if forward[i] < total else total)
    finally:
        free(buf)
