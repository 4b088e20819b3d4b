# Included by _core.pyx: the structured refine's Newton step by the null space of each knot's two
# closure rows, knot by knot (the twins of `refine._structured._null_bases_reference` and
# `refine._structured._Reduced.step_reference`, which call LAPACK's QR and banded Cholesky).


cdef void _reflector(double* x, Py_ssize_t n, double* beta, double* tau) noexcept nogil:
    """LAPACK's dlarfg on `x` `(n,)`: the reflector `I - tau v v^T` (v[0] = 1) that maps `x` to
    `beta e_0`; `x[1:]` is overwritten by `v[1:]`."""
    cdef Py_ssize_t i
    cdef double alpha = x[0], norm = 0.0, b, scale
    for i in range(1, n):
        norm += x[i] * x[i]
    norm = sqrt(norm)
    if norm == 0.0:
        tau[0] = 0.0
        beta[0] = alpha
        return
    b = -hypot(alpha, norm) if alpha >= 0.0 else hypot(alpha, norm)
    tau[0] = (b - alpha) / b
    scale = 1.0 / (alpha - b)
    for i in range(1, n):
        x[i] *= scale
    beta[0] = b


def null_bases(const double[:, ::1] ax, const double[:, ::1] ay, const double[:, ::1] closure, double[:, :, ::1] z,
               double[:, ::1] rng, double[:, ::1] tri):
    """For each knot k of the closure Jacobian's rows `ax, ay` `(m, n)`: the QR factorisation of
    `[ax_k, ay_k]` `(n, 2)` by two Householder reflectors (LAPACK's dgeqrf and dorgqr, as
    `numpy.linalg.qr(mode="complete")` computes it), giving the null-space basis `z[k]` `(n, n - 2)`
    (the last columns of Q), `tri[k] = (r11, r12, r22)` and the minimum-norm solution `rng[k]`
    `(n,)` of `A_k dX = -closure[:, k]` (`closure` `(2, m)`); all filled in place. MemoryError if
    its scratch cannot be had."""
    cdef Py_ssize_t m = ax.shape[0], n = ax.shape[1], k, i, j
    cdef double r11, r12, r22, tau1, tau2, dot, y1, y2
    cdef double* buf
    cdef double* v1
    cdef double* v2
    cdef double* u
    if n < 3 or ay.shape[0] != m or ay.shape[1] != n or closure.shape[0] != 2 or closure.shape[1] != m \
            or z.shape[0] != m or z.shape[1] != n or z.shape[2] != n - 2 or rng.shape[0] != m or rng.shape[1] != n \
            or tri.shape[0] != m or tri.shape[1] != 3:
        raise ValueError(f"null_bases: ax {tuple(ax.shape)[:2]}, ay {tuple(ay.shape)[:2]}, closure "
                         f"{tuple(closure.shape)[:2]} are not (m, n >= 3), (m, n), (2, m) with outputs to match")
    buf = <double*>malloc(3 * n * sizeof(double))
    if buf == NULL:
        raise MemoryError("the compiled core's scratch for a knot's null space")
    v1, v2, u = buf, buf + n, buf + 2 * n
    try:
        with nogil:
            for k in range(m):
                for i in range(n):
                    v1[i] = ax[k, i]
                    v2[i] = ay[k, i]
                _reflector(v1, n, &r11, &tau1)
                v1[0] = 1.0
                dot = 0.0
                for i in range(n):
                    dot += v1[i] * v2[i]
                for i in range(n):
                    v2[i] -= tau1 * dot * v1[i]
                r12 = v2[0]
                _reflector(v2 + 1, n - 1, &r22, &tau2)
                v2[0] = 0.0
                v2[1] = 1.0
                tri[k, 0] = r11
                tri[k, 1] = r12
                tri[k, 2] = r22
                y1 = -closure[0, k] / r11
                y2 = (-closure[1, k] - r12 * y1) / r22
                for j in range(n):  # Q e_j = H1 (H2 e_j)
                    for i in range(n):
                        u[i] = 0.0
                    u[j] = 1.0
                    if j >= 1:
                        dot = 0.0
                        for i in range(1, n):
                            dot += v2[i] * u[i]
                        for i in range(1, n):
                            u[i] -= tau2 * dot * v2[i]
                    dot = 0.0
                    for i in range(n):
                        dot += v1[i] * u[i]
                    for i in range(n):
                        u[i] -= tau1 * dot * v1[i]
                    if j == 0:
                        for i in range(n):
                            rng[k, i] = u[i] * y1
                    elif j == 1:
                        for i in range(n):
                            rng[k, i] += u[i] * y2
                    else:
                        for i in range(n):
                            z[k, i, j - 2] = u[i]
    finally:
        free(buf)


def reduced_step(const double[:, :, ::1] z, const double[:, ::1] rng, const double[:, ::1] h, const double[:, ::1] g,
                 const double[::1] q0, const double[::1] q1, const double[::1] q2, double shift, double[:, ::1] out) -> bool:
    """The Newton step `out` `(m, n)` = `rng + Z zz`, where `zz` solves the reduced system
    `Z^T (Q + diag(h + shift)) Z zz = -Z^T (g + (Q + diag(h + shift)) rng)`: `z` `(m, n, r)` the
    knots' null-space bases, `rng` `(m, n)` the minimum-norm closure step, curvature `h` and
    gradient `g` `(m, n)` knot-major, `Q` pentadiagonal along the knots by its diagonals `q0` `(m,)`,
    `q1` `(m - 1,)`, `q2` `(m - 2,)`. The reduced matrix is block-pentadiagonal (half-bandwidth
    `3 r - 1`), assembled in lower band storage and factored by a banded Cholesky (LAPACK's dpbtrf
    fails on the same pivots: not positive, or NaN). False, `out` undefined, where the factorisation
    fails (the KKT matrix has the wrong inertia) or the step is not finite. MemoryError if its
    scratch cannot be had."""
    cdef Py_ssize_t m = z.shape[0], n = z.shape[1], r = z.shape[2], w = 3 * z.shape[2] - 1
    cdef Py_ssize_t N = z.shape[0] * z.shape[2], W = 3 * z.shape[2], k, e, a, b, i, j, p, lo
    cdef double s, t, qe, c
    cdef double* band
    cdef double* x
    cdef bint ok = True
    if rng.shape[0] != m or rng.shape[1] != n or h.shape[0] != m or h.shape[1] != n or g.shape[0] != m \
            or g.shape[1] != n or out.shape[0] != m or out.shape[1] != n or q0.shape[0] != m \
            or q1.shape[0] != (m - 1 if m else 0) or q2.shape[0] != (m - 2 if m > 1 else 0) or r < 1:
        raise ValueError(f"reduced_step: z {tuple(z.shape)[:3]}, rng {tuple(rng.shape)[:2]}, h {tuple(h.shape)[:2]}, "
                         f"g {tuple(g.shape)[:2]}, q0 {q0.shape[0]}, q1 {q1.shape[0]}, q2 {q2.shape[0]} do not match "
                         "(m, n, r >= 1), (m, n) and diagonals of m, m - 1, m - 2")
    if m == 0:
        return True
    band = <double*>malloc((N * W + N) * sizeof(double))
    if band == NULL:
        raise MemoryError("the compiled core's band of a reduced Newton system")
    x = band + N * W
    try:
        with nogil:
            for j in range(N * W):
                band[j] = 0.0
            for k in range(m):  # column (k, a) holds A[(k, b), (k, a)] for b >= a, then the blocks below
                for a in range(r):
                    for b in range(a, r):
                        s = 0.0
                        for i in range(n):
                            s += z[k, i, a] * (h[k, i] + shift) * z[k, i, b]
                        if a == b:
                            s += q0[k]
                        band[(k * r + a) * W + b - a] = s
                for e in range(1, 3):
                    if k + e >= m:
                        break
                    qe = q1[k] if e == 1 else q2[k]
                    for a in range(r):
                        for b in range(r):
                            s = 0.0
                            for i in range(n):
                                s += z[k, i, a] * z[k + e, i, b]
                            band[(k * r + a) * W + e * r + b - a] = qe * s
                for a in range(r):  # the right-hand side -Z_k^T (g + (Q + diag(h + shift)) rng)
                    x[k * r + a] = 0.0
                for i in range(n):
                    t = q0[k] * rng[k, i] + (h[k, i] + shift) * rng[k, i]
                    if k >= 1:
                        t += q1[k - 1] * rng[k - 1, i]
                    if k + 1 < m:
                        t += q1[k] * rng[k + 1, i]
                    if k >= 2:
                        t += q2[k - 2] * rng[k - 2, i]
                    if k + 2 < m:
                        t += q2[k] * rng[k + 2, i]
                    t += g[k, i]
                    for a in range(r):
                        x[k * r + a] -= z[k, i, a] * t
            for j in range(N):  # banded Cholesky, left-looking: L[i, j] at band[j * W + i - j]
                lo = j - w if j > w else 0
                s = band[j * W]
                for p in range(lo, j):
                    c = band[p * W + j - p]
                    s -= c * c
                if not s > 0.0:
                    ok = False
                    break
                s = sqrt(s)
                band[j * W] = s
                for i in range(j + 1, j + w + 1 if j + w + 1 < N else N):
                    t = band[j * W + i - j]
                    for p in range(i - w if i > w else 0, j):
                        t -= band[p * W + i - p] * band[p * W + j - p]
                    band[j * W + i - j] = t / s
            if ok:
                for j in range(N):  # L y = rhs
                    t = x[j]
                    for p in range(j - w if j > w else 0, j):
                        t -= band[p * W + j - p] * x[p]
                    x[j] = t / band[j * W]
                for j in range(N - 1, -1, -1):  # L^T x = y
                    t = x[j]
                    for i in range(j + 1, j + w + 1 if j + w + 1 < N else N):
                        t -= band[j * W + i - j] * x[i]
                    x[j] = t / band[j * W]
                for k in range(m):
                    for i in range(n):
                        t = rng[k, i]
                        for a in range(r):
                            t += z[k, i, a] * x[k * r + a]
                        if not fabs(t) < INFINITY:
                            ok = False
                        out[k, i] = t
    finally:
        free(band)
    return ok
