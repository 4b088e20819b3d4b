# Included by _core.pyx: TOPP-RA's two passes (Pham and Pham 2018), the twin of toppra's
# `TOPPRA.compute_parameterization` (refine/_timing.py keeps toppra as the reference).
#
# A path's gridpoints s_0 .. s_N, the squared path speed x_i = sd(s_i)^2 and a constant path
# acceleration u_i from s_i to s_{i+1} (x_{i+1} = x_i + 2 delta_i u_i). Each gridpoint's rows
# `lo <= a u + b x <= hi` (velocity's bound is `0 <= x <= xmax`); discretised by interpolation, stage
# i keeps the rows of gridpoint i at x_i and those of gridpoint i + 1 at x_{i+1}. Each stage's
# constraints are a polygon in (u, x): eliminating u (Fourier-Motzkin: every bound of u from above
# against every one from below) projects it exactly onto an interval of x, which is the backward
# pass's controllable set; the forward pass takes the largest u each stage allows.

cdef enum:
    TOPP_OK = 0
    TOPP_UNCONTROLLABLE = 1  # a stage's controllable set is empty (its index returned)
    TOPP_START = 2  # the start's speed lies outside the first controllable set
    TOPP_FORWARD = 3  # the forward pass found no acceleration at a stage (rounding past its retries)
    TOPP_RETRIES = 10  # times a stage's speed is lowered when rounding leaves it no acceleration

cdef double TOPP_RTOL = 1e-9  # bounds that cross by less than this share of their size agree


cdef Py_ssize_t _stage_rows(Py_ssize_t i, Py_ssize_t R, double delta, const double* a, const double* b, const double* lo,
                            const double* hi, double klo, double khi, double* uq, double* ur, Py_ssize_t* nu,
                            double* lq, double* lr, Py_ssize_t* nl, double* zq, double* zr) noexcept nogil:
    """Stage i's one-sided constraints `p u + q x <= r`, each divided by |p|: bounds of u from above
    `u <= ur - uq x` (nu of them) and from below `u >= lq x - lr` (nl), and those without u `zq x <= zr`
    (the count returned)."""
    cdef Py_ssize_t g, r, at, nz = 0
    cdef double p, q, two = 2.0 * delta, bound, sgn
    cdef int side
    nu[0] = 0
    nl[0] = 0
    # x + 2 delta u within the next stage's controllable set
    uq[0] = 1.0 / two
    ur[0] = khi / two
    lq[0] = -1.0 / two
    lr[0] = -klo / two
    nu[0] = 1
    nl[0] = 1
    for g in range(2):
        for r in range(R):
            at = (i + g) * R + r
            p = a[at]
            q = b[at]
            if g == 1:  # gridpoint i + 1's row at x + 2 delta u
                p = p + two * q
            for side in range(2):
                # side 0: p u + q x <= hi; side 1: -p u - q x <= -lo
                bound = hi[at] if side == 0 else -lo[at]
                if bound == INFINITY:
                    continue
                sgn = 1.0 if side == 0 else -1.0
                if p * sgn > 0:
                    uq[nu[0]] = q * sgn / fabs(p)
                    ur[nu[0]] = bound / fabs(p)
                    nu[0] += 1
                elif p * sgn < 0:
                    lq[nl[0]] = q * sgn / fabs(p)
                    lr[nl[0]] = bound / fabs(p)
                    nl[0] += 1
                else:
                    zq[nz] = q * sgn
                    zr[nz] = bound
                    nz += 1
    return nz


cdef bint _project(Py_ssize_t nu, const double* uq, const double* ur, Py_ssize_t nl, const double* lq, const double* lr,
                   Py_ssize_t nz, const double* zq, const double* zr, double xmax, double* xlo, double* xhi) noexcept nogil:
    """The stage's interval of x `[xlo, xhi]` within `[0, xmax]`: every bound of u from above against
    every one from below (`(uq + lq) x <= ur + lr`) and the constraints without u. False if empty."""
    cdef Py_ssize_t j, k
    cdef double q, r, lo = 0.0, hi = xmax, tol
    for j in range(nz):
        q = zq[j]
        r = zr[j]
        if q > 0:
            hi = min(hi, r / q)
        elif q < 0:
            lo = max(lo, r / q)
        elif r < 0:
            return False
    for j in range(nu):
        for k in range(nl):
            q = uq[j] + lq[k]
            r = ur[j] + lr[k]
            if q > 0:
                hi = min(hi, r / q)
            elif q < 0:
                lo = max(lo, r / q)
            elif r < -TOPP_RTOL * (fabs(ur[j]) + fabs(lr[k])):
                return False
    if lo > hi:
        if lo - hi > TOPP_RTOL * max(fabs(lo), fabs(hi)):
            return False
        lo = hi
    xlo[0] = lo
    xhi[0] = hi
    return True


cdef bint _largest_u(double x, Py_ssize_t nu, const double* uq, const double* ur, Py_ssize_t nl, const double* lq,
                     const double* lr, double* u) noexcept nogil:
    """The largest u the stage allows at x (False if its bounds cross by more than rounding)."""
    cdef Py_ssize_t j
    cdef double top = INFINITY, bottom = -INFINITY
    for j in range(nu):
        top = min(top, ur[j] - uq[j] * x)
    for j in range(nl):
        bottom = max(bottom, lq[j] * x - lr[j])
    if bottom > top and bottom - top > TOPP_RTOL * max(fabs(top), fabs(bottom)):
        return False
    u[0] = top
    return True


def topp_ra(const double[::1] delta, const double[::1] xmax, const double[:, ::1] a, const double[:, ::1] b,
            const double[:, ::1] lo, const double[:, ::1] hi, double x_start, double x_end,
            double[:, ::1] K, double[::1] x, double[::1] u):
    """TOPP-RA on N stages: `delta` `(N,)` the gridpoints' spacing, `xmax` `(N + 1,)` each
    gridpoint's bound on the squared speed, rows `lo <= a u + b x <= hi` `(N + 1, R)` (an infinite
    bound is absent; R >= 1), discretised by interpolation, from the squared speed `x_start` to `x_end`. Fills the controllable sets `K` `(N + 1, 2)`, the
    squared speeds `x` `(N + 1,)` and the path accelerations `u` `(N,)`; returns `(status, stage)`:
    status 0 when timed, else 1 (stage's controllable set empty), 2 (the start outside the first)
    or 3 (the forward pass stuck at stage). MemoryError if its scratch cannot be had."""
    cdef Py_ssize_t N = delta.shape[0], R = a.shape[1], i, nu, nl, nz, tries, rows = 4 * R + 2
    cdef double klo, khi, step
    cdef int status = TOPP_OK
    cdef Py_ssize_t where = -1
    cdef double* buf = <double*>malloc(6 * rows * sizeof(double))
    cdef double* uq = buf
    cdef double* ur = buf + rows
    cdef double* lq = buf + 2 * rows
    cdef double* lr = buf + 3 * rows
    cdef double* zq = buf + 4 * rows
    cdef double* zr = buf + 5 * rows
    cdef const double* pa = &a[0, 0]
    cdef const double* pb = &b[0, 0]
    cdef const double* plo = &lo[0, 0]
    cdef const double* phi = &hi[0, 0]
    if buf == NULL:
        raise MemoryError("the compiled core's scratch for TOPP-RA's stages")
    try:
        with nogil:
            K[N, 0] = x_end
            K[N, 1] = x_end
            for i in range(N - 1, -1, -1):
                nz = _stage_rows(i, R, delta[i], pa, pb, plo, phi, K[i + 1, 0], K[i + 1, 1],
                                 uq, ur, &nu, lq, lr, &nl, zq, zr)
                if not _project(nu, uq, ur, nl, lq, lr, nz, zq, zr, xmax[i], &K[i, 0], &K[i, 1]):
                    status = TOPP_UNCONTROLLABLE
                    where = i
                    break
            if status == TOPP_OK and (x_start < K[0, 0] - TOPP_RTOL * K[0, 0] or x_start > K[0, 1] + TOPP_RTOL * K[0, 1]):
                status = TOPP_START
                where = 0
            if status == TOPP_OK:
                x[0] = min(max(x_start, K[0, 0]), K[0, 1])
                i = 0
                tries = 0
                while i < N:
                    _stage_rows(i, R, delta[i], pa, pb, plo, phi, K[i + 1, 0], K[i + 1, 1],
                                uq, ur, &nu, lq, lr, &nl, zq, zr)
                    if _largest_u(x[i], nu, uq, ur, nl, lq, lr, &u[i]):
                        x[i + 1] = min(max(x[i] + 2.0 * delta[i] * u[i], K[i + 1, 0]), K[i + 1, 1])
                        u[i] = (x[i + 1] - x[i]) / (2.0 * delta[i])
                        tries = 0
                        i += 1
                    elif i > 0 and tries < TOPP_RETRIES:  # rounding: arrive a little slower
                        tries += 1
                        x[i] = max(x[i] * (1.0 - 1e-7 * (1 << tries)), K[i, 0])
                        u[i - 1] = (x[i] - x[i - 1]) / (2.0 * delta[i - 1])
                    else:
                        status = TOPP_FORWARD
                        where = i
                        break
    finally:
        free(buf)
    return status, where
