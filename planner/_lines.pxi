# Included by _core.pyx (after _clearance.pxi, _certify.pxi and _loop.pxi): straight lines of a
# chart certified clear of obstacles, line by line in one pass (the twin of
# `planner.obstacles._lines.certify_lines_reference`: the same angles, exact distances, travel
# bounds and decisions, stage by stage).

cdef double TWO_PI_D = 6.283185307179586  # 2 pi as numpy's 2.0 * np.pi


cdef inline double _wrapped(double x) noexcept nogil:
    """`planner.loop.geometry.wrap`: the nearest multiple of 2 pi removed."""
    return x - TWO_PI_D * rint(x / TWO_PI_D)


def certify_lines(const double[:, ::1] d_from, const double[:, ::1] d_to, const signed char[:, ::1] sigma,
                  const double[::1] L, const Py_ssize_t[::1] unit_of_link, const double[::1] offsets,
                  double base_angle, const double[::1] lengths, double margin, bint strict,
                  const double[::1] t_all, const Py_ssize_t[::1] t_start,
                  const int[::1] kind, const double[::1] px, const double[::1] py, const double[::1] radius,
                  const double[::1] ox, const double[::1] oy, const double[::1] reach, const Py_ssize_t[::1] lo,
                  const Py_ssize_t[::1] hi, const double[::1] vx, const double[::1] vy, const double[::1] ex,
                  const double[::1] ey, const double[::1] einv, unsigned char[::1] ok):
    """Which straight lines `d_from -> d_to` `(E, m - 1)` of a chart (units `L` `(m,)`,
    `unit_of_link`, `offsets`, `base_angle`) with signs `sigma` `(E, m - 2)` are certified clear
    of the obstacles (`Packed.per_obstacle`'s arrays) with `margin`, into `ok` `(E,)` (0 or 1):
    stage `s` samples each line still undecided at the parameters `t_all[t_start[s]:t_start[s +
    1]]` (0 .. 1), measures every moving link exactly, and certifies the line when every step's
    bound (the lesser clearance of its ends less half its travel) is clear, or drops it when a
    sample is not clear. Returns how many configurations it evaluated. MemoryError if its
    scratch cannot be had."""
    cdef Py_ssize_t E = d_from.shape[0], m = L.shape[0], n = lengths.shape[0], M = kind.shape[0]
    cdef Py_ssize_t S = t_start.shape[0] - 1, P = 0, e, s, k, i, j, c, count, used = 0
    cdef double t, total, bound, x
    cdef int64_t nearest
    cdef bint hit, certified
    for s in range(S):
        c = t_start[s + 1] - t_start[s]
        P = c if c > P else P
    # rows of angles and distances for a stage, a line's diagonals, phi, sines, cosines, joints,
    # 1 / l^2, the travel of a step and its forward sums
    cdef double* buf = <double*>malloc((2 * P * n + 2 * m + 1 + 5 * n + 2 + 3 * n + 4) * sizeof(double))
    cdef double* th = buf
    cdef double* dist = th + P * n
    cdef double* dl = dist + P * n
    cdef double* delta = dl + m
    cdef double* phi = delta + m
    cdef double* sn = phi + m + 1
    cdef double* cs = sn + n
    cdef double* xs = cs + n
    cdef double* ys = xs + n + 1
    cdef double* inv = ys + n + 1
    cdef double* moved = inv + n
    cdef double* forward = moved + n
    cdef const double* pvx = &vx[0] if vx.shape[0] else NULL
    cdef const double* pvy = &vy[0] if vy.shape[0] else NULL
    cdef const double* pex = &ex[0] if ex.shape[0] else NULL
    cdef const double* pey = &ey[0] if ey.shape[0] else NULL
    cdef const double* pei = &einv[0] if einv.shape[0] else NULL
    if buf == NULL:
        raise MemoryError("the compiled core's scratch for certifying lines")
    try:
        with nogil:
            for i in range(n):
                inv[i] = 1.0 / (lengths[i] * lengths[i])
            for e in range(E):
                ok[e] = 0
                for j in range(m - 1):
                    delta[j] = d_to[e, j] - d_from[e, j]
                for s in range(S):
                    count = t_start[s + 1] - t_start[s]
                    used = used + count
                    for k in range(count):  # the samples' link angles and their links' exact distances
                        t = t_all[t_start[s] + k]
                        for j in range(m - 1):
                            dl[j] = d_from[e, j] + t * delta[j]
                        _chart_row(dl, 1, &sigma[e, 0], 1, &L[0], m, &unit_of_link[0], &offsets[0], n, base_angle,
                                   phi, th + k * n, 1)
                        _joints(th + k * n, &lengths[0], n, sn, cs, xs, ys)
                        for i in range(1, n):  # the base's distance is not needed
                            dist[k * n + i] = INFINITY
                            _nearest(i, xs, ys, inv, M, &kind[0], &px[0], &py[0], &radius[0], &lo[0], &hi[0], pvx, pvy,
                                     pex, pey, pei, dist + k * n + i, &nearest)
                    hit = False
                    for k in range(count):
                        for i in range(1, n):
                            if _not_clear(dist[k * n + i] - margin, strict):
                                hit = True
                    certified = True
                    for k in range(count - 1):
                        total = 0.0
                        for i in range(n):
                            moved[i] = fabs(_wrapped(th[(k + 1) * n + i] - th[k * n + i])) * lengths[i]
                            total = total + moved[i]
                            forward[i] = total
                        total = 0.0
                        for i in range(n - 1, 0, -1):
                            total = total + moved[i]
                            bound = _min_nan(dist[k * n + i] - margin, dist[(k + 1) * n + i] - margin)
                            x = 0.5 * _min_nan(forward[i], total)
                            if _not_clear(bound - x, strict):
                                certified = False
                                break
                        if not certified:
                            break
                    if certified:
                        ok[e] = 1
                        break
                    if hit:
                        break
    finally:
        free(buf)
    return used
