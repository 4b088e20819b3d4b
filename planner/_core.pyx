# cython: language_level=3, boundscheck=False, wraparound=False, cdivision=True, initializedcheck=False
"""nbar's compiled core: the hot loops, each the twin of a numpy reference in the package that the
tests compare it with on random and adversarial inputs. Kernels take typed memoryviews (no numpy
C-API at build time) and run without the GIL.

`linkage_positions`: a linkage's constructions (`planner.linkages.construct`) evaluated sample by
sample from the program `Construction.program` compiles: per step a kind, its integer operands and
its constants (the layouts are in `planner/linkages/program.py`).
"""

from libc.math cimport sqrt

# step kinds (planner/linkages/program.py states the same numbers and each kind's operands)
cdef enum:
    GROUND = 0
    RIGID = 1
    CRANK = 2
    SLIDER = 3
    TRANSLATE = 4
    PP = 5
    RRR = 6
    RRP = 7
    RPR = 8
    BLOCK = 32  # samples per block of `linkage_positions`


cdef inline double _sqrt0(double d) noexcept nogil:
    """sqrt(max(d, 0)) with numpy's NaN: a NaN stays NaN."""
    if d > 0.0:
        return sqrt(d)
    return 0.0 if d <= 0.0 else d


cdef inline void _line(const double* x, const int* n, const double* c, double* qx, double* qy, double* ex,
                       double* ey) noexcept nogil:
    """A slot's point and direction at one sample's points `x` (x, y per point): operands n[0] (1: on
    a link), n[1], n[2] (its frame points), constants c[0:4] (the point's and the direction's local
    coordinates, or on the ground the point and the direction themselves)."""
    cdef double vx, vy, axx, ayy
    if n[0] == 0:
        qx[0] = c[0]
        qy[0] = c[1]
        ex[0] = c[2]
        ey[0] = c[3]
        return
    axx = x[2 * n[1]]
    ayy = x[2 * n[1] + 1]
    vx = x[2 * n[2]] - axx
    vy = x[2 * n[2] + 1] - ayy
    qx[0] = axx + vx * c[0] - vy * c[1]
    qy[0] = ayy + vy * c[0] + vx * c[1]
    ex[0] = vx * c[2] - vy * c[3]
    ey[0] = vy * c[2] + vx * c[3]


def linkage_positions(const int[::1] kinds, const int[:, ::1] ints, const double[:, ::1] reals, const double[:, ::1] U,
                      const double[:, ::1] cosines, const double[:, ::1] sines, const double[:, ::1] signs,
                      double[:, :, ::1] X, double[:, ::1] D):
    """Every point `X` `(K, P, 2)` and every signed step's discriminant `D` `(K, m)` for inputs `U`
    `(K, a)` (with their `cosines` and `sines` `(K, a)`, which numpy's vectorised functions give
    faster than a call per sample) and per-sample signs `signs` `(K, m)` (each already times its
    `keep`: 0 holds a step in line), filled in place."""
    cdef Py_ssize_t K = U.shape[0], S = kinds.shape[0], k, s
    cdef int kind, p, a, b, g
    cdef double* x
    cdef const int* n
    cdef const double* c
    cdef const double* uk
    cdef const double* ck
    cdef const double* snk
    cdef const double* sk
    cdef double* dk
    cdef double ax, ay, bx, by, vx, vy, d2, a2, b2, kk, delta, h, inv, u, cu, su, r, f
    cdef double qx, qy, ex, ey, px, py, fx, fy, wx, wy, t, e, ell, sg, w0, w1, num
    cdef Py_ssize_t P2 = 2 * X.shape[1], m = D.shape[1], a_ = U.shape[1], k0, k1, blk
    with nogil:
        # blocks of samples, step by step within a block: the samples' work is independent, so each
        # step's loop runs at the arithmetic's throughput rather than its latency chain down the
        # steps, and a block's points stay in the first-level cache
        for blk in range((K + BLOCK - 1) // BLOCK):
            k0 = blk * BLOCK
            k1 = min(k0 + BLOCK, K)
            for s in range(S):
                kind = kinds[s]
                n = &ints[s, 0]
                c = &reals[s, 0]
                p = n[0]
                for k in range(k0, k1):
                    x = &X[0, 0, 0] + k * P2
                    uk = &U[0, 0] + k * a_
                    ck = &cosines[0, 0] + k * a_
                    snk = &sines[0, 0] + k * a_
                    sk = &signs[0, 0] + k * m if m else NULL
                    dk = &D[0, 0] + k * m if m else NULL
                    if kind == GROUND:
                        x[2 * p] = c[0]
                        x[2 * p + 1] = c[1]
                    elif kind == RIGID:
                        a = n[1]
                        b = n[2]
                        ax = x[2 * a]
                        ay = x[2 * a + 1]
                        vx = x[2 * b] - ax
                        vy = x[2 * b + 1] - ay
                        x[2 * p] = ax + vx * c[0] - vy * c[1]
                        x[2 * p + 1] = ay + vy * c[0] + vx * c[1]
                    elif kind == CRANK:
                        cu = ck[n[2]]
                        su = snk[n[2]]
                        a = n[1]
                        r = c[0]
                        if n[3] < 0:
                            x[2 * p] = x[2 * a] + cu * r
                            x[2 * p + 1] = x[2 * a + 1] + su * r
                        else:
                            g = n[3]
                            b = n[4]
                            f = r / c[1]
                            vx = (x[2 * b] - x[2 * g]) * f
                            vy = (x[2 * b + 1] - x[2 * g + 1]) * f
                            x[2 * p] = x[2 * a] + cu * vx - su * vy
                            x[2 * p + 1] = x[2 * a + 1] + cu * vy + su * vx
                    elif kind == SLIDER:
                        _line(x, n + 2, c, &qx, &qy, &ex, &ey)
                        u = uk[n[1]]
                        x[2 * p] = qx + ex * u
                        x[2 * p + 1] = qy + ey * u
                    elif kind == TRANSLATE:
                        _line(x, n + 2, c + 1, &qx, &qy, &ex, &ey)
                        a = n[1]
                        x[2 * p] = x[2 * a] + ex * c[0]
                        x[2 * p + 1] = x[2 * a + 1] + ey * c[0]
                    elif kind == PP:
                        _line(x, n + 1, c, &qx, &qy, &ex, &ey)
                        w0 = c[4]
                        w1 = c[5]
                        if n[4] == 0:  # PRP: the second line is a slot of a known body
                            _line(x, n + 5, c + 6, &px, &py, &fx, &fy)
                        else:  # RPP: a known pin in the link's own slot
                            a = n[5]
                            px = x[2 * a]
                            py = x[2 * a + 1]
                            fx = ex * c[6] - ey * c[7]
                            fy = ey * c[6] + ex * c[7]
                        wx = ex * w0 - ey * w1
                        wy = ey * w0 + ex * w1
                        num = (px - qx - wx) * fy - (py - qy - wy) * fx
                        t = num * (1.0 / (ex * fy - ey * fx))
                        x[2 * p] = qx + ex * t
                        x[2 * p + 1] = qy + ey * t
                    elif kind == RRR:
                        a = n[1]
                        b = n[2]
                        g = n[3]
                        sg = sk[g]
                        ax = x[2 * a]
                        ay = x[2 * a + 1]
                        if n[4] >= 0:
                            a2 = uk[n[4]]
                            a2 = a2 * a2
                        else:
                            a2 = c[0] * c[0]
                        b2 = c[1] * c[1]
                        vx = x[2 * b] - ax
                        vy = x[2 * b + 1] - ay
                        d2 = vx * vx + vy * vy
                        kk = d2 + (a2 - b2)
                        delta = d2 * (4.0 * a2) - kk * kk
                        dk[g] = delta
                        h = _sqrt0(delta) * sg
                        inv = 1.0 / (d2 * 2.0)
                        x[2 * p] = ax + (kk * vx - h * vy) * inv
                        x[2 * p + 1] = ay + (kk * vy + h * vx) * inv
                    elif kind == RRP:
                        a = n[1]
                        g = n[2]
                        sg = sk[g]
                        _line(x, n + 3, c + 1, &qx, &qy, &ex, &ey)
                        wx = x[2 * a] - qx
                        wy = x[2 * a + 1] - qy
                        t = wx * ex + wy * ey
                        e = wx * ey - wy * ex
                        delta = c[0] * c[0] - e * e
                        dk[g] = delta
                        t = t + _sqrt0(delta) * sg
                        x[2 * p] = qx + ex * t
                        x[2 * p + 1] = qy + ey * t
                    else:  # RPR
                        b = n[1]
                        a = n[2]
                        g = n[3]
                        sg = sk[g]
                        e = c[0]
                        ell = c[1]
                        bx = x[2 * b]
                        by = x[2 * b + 1]
                        vx = x[2 * a] - bx
                        vy = x[2 * a + 1] - by
                        r = vx * vx + vy * vy
                        delta = r - e * e
                        dk[g] = delta
                        h = _sqrt0(delta) * sg
                        inv = (1.0 / r) * ell
                        x[2 * p] = bx + (h * vx + vy * e) * inv
                        x[2 * p + 1] = by + (h * vy - vx * e) * inv
