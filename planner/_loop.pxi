# Included by _core.pyx: a single loop's closure, row by row (the twins of
# `planner.loop.geometry.closure_residual_reference` and `projected_onto_closure_reference`).


def closure_sums(const double[:, :] theta, const double[::1] lengths, double[::1] x, double[::1] y):
    """The loop's end `x, y` `(R,)` (`sum_i l_i cos theta_i`, `sum_i l_i sin theta_i`) for each row
    of `theta` `(R, n)`, filled in place. MemoryError if its scratch cannot be had."""
    cdef Py_ssize_t R = theta.shape[0], n = theta.shape[1], r, i
    cdef double sx, sy
    cdef double* buf = <double*>malloc((3 * n + 1) * sizeof(double))
    cdef double* th = buf
    cdef double* s = buf + n
    cdef double* c = buf + 2 * n
    if buf == NULL:
        raise MemoryError("the compiled core's scratch for a row of angles")
    try:
        with nogil:
            for r in range(R):
                for i in range(n):
                    th[i] = theta[r, i]
                _sincos_row(th, n, s, c)
                sx = 0.0
                sy = 0.0
                for i in range(n):
                    sx = sx + lengths[i] * c[i]
                    sy = sy + lengths[i] * s[i]
                x[r] = sx
                y[r] = sy
    finally:
        free(buf)


def closure_relative(const double[::1] theta, const double[::1] lengths, double total):
    """One configuration's relative closure residual `|sum_i l_i u_i| / total` (`theta` and
    `lengths` `(n,)`, `total` their sum as numpy sums them, so that a row of a path gives the same):
    NaN when an angle is not finite. MemoryError if its scratch cannot be had."""
    cdef Py_ssize_t n = theta.shape[0], i
    cdef double sx = 0.0, sy = 0.0
    cdef double* buf
    if n == 0:
        return NAN
    buf = <double*>malloc(2 * n * sizeof(double))
    if buf == NULL:
        raise MemoryError("the compiled core's scratch for a row of angles")
    with nogil:
        _sincos_row(&theta[0], n, buf, buf + n)
        for i in range(n):
            sx = sx + lengths[i] * buf[n + i]
            sy = sy + lengths[i] * buf[i]
    free(buf)
    return hypot(sx, sy) / total


def singularity_rows(const double[:, :] theta, const double[::1] lengths, double[::1] out):
    """Each row's distance from a singular configuration (`planner.mechanism.report`'s
    `singularity_distance`: `sqrt(1 - |sum_i w_i e^(2 i theta_i)|^2 / W^2)`, `w_i = l_i^2` and
    `W` their sum, the base left out) for `theta` `(R, n)`, into `out` `(R,)`. MemoryError if its
    scratch cannot be had."""
    cdef Py_ssize_t R = theta.shape[0], n = theta.shape[1], m = n - 1, r, i
    cdef double p, q, d, W = 0.0
    cdef double* buf = <double*>malloc((4 * m + 1) * sizeof(double))
    cdef double* w = buf
    cdef double* th = buf + m
    cdef double* s = buf + 2 * m
    cdef double* c = buf + 3 * m
    if buf == NULL:
        raise MemoryError("the compiled core's scratch for a row of angles")
    try:
        with nogil:
            for i in range(m):
                w[i] = lengths[i + 1] * lengths[i + 1]
                W = W + w[i]
            for r in range(R):
                for i in range(m):
                    th[i] = theta[r, i + 1] * 2.0
                _sincos_row(th, m, s, c)
                p = 0.0
                q = 0.0
                for i in range(m):
                    p = p + w[i] * c[i]
                    q = q + w[i] * s[i]
                d = 1.0 - (p * p + q * q) / (W * W)
                out[r] = sqrt(0.0 if d < 0.0 else (1.0 if d > 1.0 else d))  # clipped as numpy's twin; NaN stays
    finally:
        free(buf)


def project_rows(double[:, ::1] theta, const double[::1] lengths, int iterations, double tol,
                 unsigned char[::1] closed):
    """Move each row of `theta` `(R, n)` (in place) onto closure by minimum-norm Newton steps that
    leave angle 0 (the base) alone, until its end is within `tol` (absolute) of the start or for
    `iterations` steps; `closed` `(R,)` says which rows were seen within `tol`. MemoryError if its
    scratch cannot be had."""
    cdef Py_ssize_t R = theta.shape[0], n = theta.shape[1], r, i
    cdef int it
    cdef double rx, ry, a11, a12, a22, det, lx, ly, jx, jy
    cdef double* buf = <double*>malloc((2 * n + 1) * sizeof(double))
    cdef double* s = buf
    cdef double* c = buf + n
    if buf == NULL:
        raise MemoryError("the compiled core's scratch for a row of angles")
    try:
        with nogil:
            for r in range(R):
                closed[r] = 0
                for it in range(iterations):
                    _sincos_row(&theta[r, 0], n, s, c)
                    rx = 0.0
                    ry = 0.0
                    for i in range(n):
                        rx = rx + lengths[i] * c[i]
                        ry = ry + lengths[i] * s[i]
                    if sqrt(rx * rx + ry * ry) <= tol:
                        closed[r] = 1
                        break
                    # J = [[-l s], [l c]] without the base's column; J J^T is 2 x 2
                    a11 = 0.0
                    a12 = 0.0
                    a22 = 0.0
                    for i in range(1, n):
                        jx = -lengths[i] * s[i]
                        jy = lengths[i] * c[i]
                        a11 = a11 + jx * jx
                        a12 = a12 + jx * jy
                        a22 = a22 + jy * jy
                    det = a11 * a22 - a12 * a12
                    if not fabs(det) > 1e-300:
                        break
                    lx = (-rx * a22 + ry * a12) / det
                    ly = (-ry * a11 + rx * a12) / det
                    for i in range(1, n):
                        theta[r, i] = theta[r, i] + (-lengths[i] * s[i]) * lx + (lengths[i] * c[i]) * ly
    finally:
        free(buf)


cdef inline void _rotation(double a, double b, double c, double* co, double* si) noexcept nogil:
    """Cosine and sine (>= 0) of the angle opposite side `c` of the triangle with sides `a`, `b`, `c`
    (`planner.loop.geometry.triangle_rotation`'s half-angle form, clamped where rounding breaks the
    triangle inequality)."""
    cdef double num = ((c - a) + b) * ((c + a) - b), den, ab = a + b, total
    num = num if num > 0.0 else 0.0
    den = (ab + c) * (ab - c)
    den = den if den > 0.0 else 0.0
    total = num + den
    co[0] = (den - num) / total
    si[0] = (sqrt(num * den) * 2.0) / total


cdef void _chart_row(const double* d, Py_ssize_t ds, const signed char* sigma, Py_ssize_t ss, const double* L,
                     Py_ssize_t m, const Py_ssize_t* unit_of_link, const double* offsets, Py_ssize_t n,
                     double base_angle, double* phi, double* out, Py_ssize_t os) noexcept nogil:
    """One row of `chart_angles`: diagonals `d` and signs `sigma` (element strides `ds`, `ss`), the
    link angles into `out` (stride `os`); `phi` is scratch of `m` entries."""
    cdef Py_ssize_t j
    cdef double b, co, si, tr, ti, pr, pi_, sr, si_, lr, li, shift
    tr = 1.0  # the running product of the rotations
    ti = 0.0
    lr = d[0]  # the partial sum s_0 = d_0 (turn_0 = 1)
    li = 0.0
    phi[0] = _atan2(li, lr)
    for j in range(1, m - 1):
        b = d[j * ds]
        _rotation(d[(j - 1) * ds], b, L[j], &co, &si)
        si = si * sigma[(j - 1) * ss]
        pr = co * tr - si * ti  # the rotation times the running product
        pi_ = co * ti + si * tr
        tr = pr
        ti = pi_
        sr = tr * b  # s_j = turn_j d_j
        si_ = ti * b
        phi[j] = _atan2(si_ - li, sr - lr)
        lr = sr
        li = si_
    phi[m - 1] = _atan2(-li, -lr)
    for j in range(n):
        out[j * os] = phi[unit_of_link[j]] + offsets[j]
    shift = base_angle - out[0]
    for j in range(n):
        out[j * os] = out[j * os] + shift


def chart_angles(const double[:, :] d, const signed char[:, :] sigma, const double[::1] L,
                 const Py_ssize_t[::1] unit_of_link, const double[::1] offsets, double base_angle, double[:, :] out):
    """Link angles `out` `(K, n)` of the chart points with diagonals `d` `(K, m - 1)` and triangle
    signs `sigma` `(K, m - 2)` (any strides: a broadcast row too), units of lengths `L` `(m,)`
    (`planner.loop.chart.Chart._angles_into`'s arithmetic, row by row): each triangle's rotation
    from its sides, their running product, the partial sums' differences and one atan2 per
    unit. MemoryError if its scratch cannot be had."""
    cdef Py_ssize_t K = d.shape[0], m = L.shape[0], n = out.shape[1], k
    cdef Py_ssize_t ds = d.strides[1] // sizeof(double), ss = sigma.strides[1], os = out.strides[1] // sizeof(double)
    cdef double* phi = <double*>malloc((m + 1) * sizeof(double))
    if phi == NULL:
        raise MemoryError("the compiled core's scratch for a row of link angles")
    try:
        with nogil:
            for k in range(K):
                _chart_row(&d[k, 0], ds, &sigma[k, 0], ss, &L[0], m, &unit_of_link[0], &offsets[0], n, base_angle,
                           phi, &out[k, 0], os)
    finally:
        free(phi)
