# cython: language_level=3, boundscheck=False, wraparound=False, cdivision=True, initializedcheck=False
"""nbar's compiled core: the hot loops, each the twin of a numpy reference in the package that the
tests compare it with on random and adversarial inputs. Kernels take typed memoryviews (no numpy
C-API at build time) and run without the GIL.

`linkage_positions`: a linkage's constructions (`planner.linkages.construct`) evaluated from the
program `Construction.program` compiles (per step a kind, its integer operands and its constants;
the layouts are in `planner/linkages/program.py`), over blocks of samples: within a block every
point is a row of the block's samples, so each step's loop over them is independent arithmetic
the compiler vectorises, and the block stays in the first-level cache. The cranks' sines and
cosines come from Cephes' polynomials in a loop that vectorises too (about an ulp from libm's,
which takes over for huge, infinite and NaN angles).

`topp_ra` (`_topp.pxi`): TOPP-RA's backward and forward passes over a path's stages, each stage's
polygon in (path acceleration, squared speed) projected exactly onto the squared speed; the twin of
toppra (`refine._timing.parameterize_reference`).

`link_clearance` (`_clearance.pxi`): each link's distance to its nearest obstacle for rows of a
single loop's angles, exact or capped (bounding circles first), one row at a time; the twin of
`planner.obstacles.model.link_clearance_reference`; and `half_travel`, each link's travel bound over
a step (the twin of `planner.obstacles.clearance.half_travel`).

`closure_sums`, `project_rows` and `chart_angles` (`_loop.pxi`): a single loop's closure for rows
of angles, their Newton projection onto it, and the link angles of points of a chart of
diagonals; the twins of `planner.loop.geometry`'s references and of `Chart._angles_into`'s numpy.

`sample_lines` and `sample_torus` (`_sample.pxi`): the samples of straight legs in a chart, or of the
three-long-link move's torus geodesic, at about the fewest that a largest step allows (pilot,
bisection, placement, refinement) in one call; the twins of `planner.loop.sampling.sample_segments`
with `planner.loop.flips.leg_segments` and with `planner.loop._torus._evaluator`.

`path_measures` and `unwrap_rows` (`_path.pxi`): what the path contract bounds, in one pass over a
path, and the unwrapping that assembles a sampled path; the twins of `Linkage.check_path`'s numpy
checks and of `planner.loop.sampling.assemble`.

`flip_points` and `chart_coordinates` (`_chart.pxi`): the points where the fast route's legs flip
triangles (greedy points, and a face's point where one misses), and the coordinates of
configurations in a chart of single links; the twins of `planner.loop.flips.flip_legs` and of
`planner.loop.chart.Chart.coordinates`.

`solve_many` (`_solve.pxi`): many small dense systems, one per sample, by Gaussian elimination with
partial pivoting; the twin of numpy's `linalg.solve` (`planner.linalg`).

`null_bases` and `reduced_step` (`_reduced.pxi`): the structured refine's Newton step by the null
space of each knot's closure rows (Householder QR per knot, the block-pentadiagonal reduced Hessian
in band storage, its banded Cholesky and solve); the twins of `refine._structured`'s numpy QR and
LAPACK's banded Cholesky.
"""

from libc.math cimport INFINITY, NAN, atan2, cos, fabs, hypot, rint, sin, sqrt
from libc.stdint cimport int64_t
from libc.stdlib cimport free, malloc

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
    BLOCK = 64  # samples per block of `linkage_positions`

# Cephes' sin and cos: pi / 4 in three parts, and the polynomials on [-pi / 4, pi / 4]
cdef double DP1 = 7.85398125648498535156E-1
cdef double DP2 = 3.77489470793079817668E-8
cdef double DP3 = 2.69515142907905952645E-15
cdef double FOPI = 1.27323954473516268615  # 4 / pi
cdef double LOSSLESS = 1.073741824e9  # below this the three-part reduction loses nothing


cdef void _sincos_row(const double* x, Py_ssize_t nb, double* s, double* c) noexcept nogil:
    """sin and cos of a row of `x` to about an ulp (Cephes' reduction and polynomials, branch-free so
    that the loop vectorises), libm's beyond `LOSSLESS` and for NaN or infinite values."""
    cdef Py_ssize_t j
    cdef double ax, y, z, zz, ps, pc, sq, cq, neg
    cdef int i, q
    for j in range(nb):
        ax = fabs(x[j])
        ax = ax if ax < LOSSLESS else 0.0  # the rest is done by libm below
        i = <int>(ax * FOPI)
        i = i + (i & 1)
        y = <double>i
        q = (i >> 1) & 3
        z = ((ax - y * DP1) - y * DP2) - y * DP3
        zz = z * z
        ps = z + z * (zz * (((((1.58962301576546568060E-10 * zz - 2.50507477628578072866E-8) * zz
                              + 2.75573136213857245213E-6) * zz - 1.98412698295895385996E-4) * zz
                             + 8.33333333332211858878E-3) * zz - 1.66666666666666307295E-1))
        pc = 1.0 - 0.5 * zz + zz * zz * (((((-1.13585365213876817300E-11 * zz + 2.08757008419747316778E-9) * zz
                                            - 2.75573141792967388112E-7) * zz + 2.48015872888517045348E-5) * zz
                                          - 1.38888888888730564116E-3) * zz + 4.16666666666665929218E-2)
        sq = pc if (q & 1) else ps
        cq = ps if (q & 1) else pc
        sq = -sq if (q & 2) else sq
        cq = -cq if ((q + 1) & 2) else cq
        s[j] = -sq if x[j] < 0.0 else sq
        c[j] = cq
    for j in range(nb):
        if not fabs(x[j]) < LOSSLESS:
            s[j] = sin(x[j])
            c[j] = cos(x[j])


cdef double T3P8 = 2.41421356237309504880  # tan(3 pi / 8)
cdef double MOREBITS = 6.123233995736765886130E-17  # pi / 2 less its double


cdef inline double _atan2(double y, double x) noexcept nogil:
    """atan2 to about an ulp: Cephes' atan of y / x, its reduction by pi / 4 or pi / 2 and the
    quadrant; libm's where either is 0 (the signed zeros) or not finite."""
    cdef double t, w, z, base
    cdef bint negative
    if x == 0.0 or y == 0.0 or not (fabs(x) < INFINITY and fabs(y) < INFINITY):
        return atan2(y, x)
    t = y / x
    negative = t < 0.0
    t = fabs(t)
    if t > T3P8:
        base = 1.57079632679489661923
        t = -(1.0 / t)
        w = MOREBITS
    elif t <= 0.66:
        base = 0.0
        w = 0.0
    else:
        base = 0.78539816339744830962
        t = (t - 1.0) / (t + 1.0)
        w = 0.5 * MOREBITS
    z = t * t
    z = z * ((((-8.750608600031904122785E-1 * z - 1.615753718733365076637E1) * z - 7.500855792314704667340E1) * z
              - 1.228866684490136173410E2) * z - 6.485021904942025371773E1) / (
        ((((z + 2.485846490142306297962E1) * z + 1.650270098316988542046E2) * z + 4.328810604912902668951E2) * z
         + 4.853903996359136964868E2) * z + 1.945506571482613964425E2)
    z = t * z + t
    z = base + (z + w)
    z = -z if negative else z
    if x < 0.0:
        z = z + (3.14159265358979323846 if y > 0.0 else -3.14159265358979323846)
    return z


cdef inline double _sqrt0(double d) noexcept nogil:
    """sqrt(max(d, 0)) with numpy's NaN: a NaN stays NaN."""
    return sqrt(0.0 if d < 0.0 else d)


cdef void _line(const double* xb, Py_ssize_t nb, const int* n, const double* c, double* qx, double* qy, double* ex,
                double* ey) noexcept nogil:
    """A slot's point and direction for each sample of a block, into rows `qx`, `qy`, `ex`, `ey`:
    operands n[0] (1: on a link), n[1], n[2] (its frame points), constants c[0:4] (the point's
    and the direction's local coordinates, or on the ground the point and the direction)."""
    cdef Py_ssize_t j
    cdef const double* ax
    cdef const double* ay
    cdef const double* bx
    cdef const double* by
    cdef double vx, vy, q0 = c[0], q1 = c[1], e0 = c[2], e1 = c[3]  # locals: no store can change them
    if n[0] == 0:
        for j in range(nb):
            qx[j] = q0
            qy[j] = q1
            ex[j] = e0
            ey[j] = e1
        return
    ax = xb + 2 * n[1] * BLOCK
    ay = ax + BLOCK
    bx = xb + 2 * n[2] * BLOCK
    by = bx + BLOCK
    for j in range(nb):
        vx = bx[j] - ax[j]
        vy = by[j] - ay[j]
        qx[j] = ax[j] + vx * q0 - vy * q1
        qy[j] = ay[j] + vy * q0 + vx * q1
        ex[j] = vx * e0 - vy * e1
        ey[j] = vy * e0 + vx * e1


cdef void _step(int kind, const int* n, const double* c, Py_ssize_t nb, double* xb, const double* ub,
                const double* cb, const double* sb, const double* gb, double* db, double* tmp) noexcept nogil:
    """One step for every sample of a block: the block's points `xb` (x and y rows per point),
    inputs `ub` with their cosines `cb` and sines `sb` (a row per input), signs `gb` and
    discriminants `db` (a row per signed step), `tmp` eight scratch rows."""
    cdef Py_ssize_t j
    cdef double* px = xb + 2 * n[0] * BLOCK
    cdef double* py = px + BLOCK
    cdef const double* ax
    cdef const double* ay
    cdef const double* bx
    cdef const double* by
    cdef const double* u
    cdef const double* sg
    cdef double* d
    cdef double* qx = tmp
    cdef double* qy = tmp + BLOCK
    cdef double* ex = tmp + 2 * BLOCK
    cdef double* ey = tmp + 3 * BLOCK
    cdef double* rx = tmp + 4 * BLOCK
    cdef double* ry = tmp + 5 * BLOCK
    cdef double* fx = tmp + 6 * BLOCK
    cdef double* fy = tmp + 7 * BLOCK
    cdef double vx, vy, d2, a2, b2, kk, delta, h, inv, r, f, t, e, ell, w0, w1, num, gx, gy, lam, mu
    if kind == GROUND:
        gx = c[0]
        gy = c[1]
        for j in range(nb):
            px[j] = gx
            py[j] = gy
    elif kind == RIGID:
        ax = xb + 2 * n[1] * BLOCK
        ay = ax + BLOCK
        bx = xb + 2 * n[2] * BLOCK
        by = bx + BLOCK
        lam = c[0]
        mu = c[1]
        for j in range(nb):
            vx = bx[j] - ax[j]
            vy = by[j] - ay[j]
            px[j] = ax[j] + vx * lam - vy * mu
            py[j] = ay[j] + vy * lam + vx * mu
    elif kind == CRANK:
        ax = xb + 2 * n[1] * BLOCK
        ay = ax + BLOCK
        u = cb + n[2] * BLOCK
        sg = sb + n[2] * BLOCK
        r = c[0]
        if n[3] < 0:
            for j in range(nb):
                px[j] = ax[j] + u[j] * r
                py[j] = ay[j] + sg[j] * r
        else:
            bx = xb + 2 * n[3] * BLOCK
            by = bx + BLOCK
            f = r / c[1]
            for j in range(nb):
                gx = (xb[2 * n[4] * BLOCK + j] - bx[j]) * f
                gy = (xb[(2 * n[4] + 1) * BLOCK + j] - by[j]) * f
                px[j] = ax[j] + u[j] * gx - sg[j] * gy
                py[j] = ay[j] + u[j] * gy + sg[j] * gx
    elif kind == SLIDER:
        _line(xb, nb, n + 2, c, qx, qy, ex, ey)
        u = ub + n[1] * BLOCK
        for j in range(nb):
            px[j] = qx[j] + ex[j] * u[j]
            py[j] = qy[j] + ey[j] * u[j]
    elif kind == TRANSLATE:
        _line(xb, nb, n + 2, c + 1, qx, qy, ex, ey)
        ax = xb + 2 * n[1] * BLOCK
        ay = ax + BLOCK
        ell = c[0]
        for j in range(nb):
            px[j] = ax[j] + ex[j] * ell
            py[j] = ay[j] + ey[j] * ell
    elif kind == PP:
        _line(xb, nb, n + 1, c, qx, qy, ex, ey)
        w0 = c[4]
        w1 = c[5]
        if n[4] == 0:  # PRP: the second line is a slot of a known body
            _line(xb, nb, n + 5, c + 6, rx, ry, fx, fy)
        else:  # RPP: a known pin in the link's own slot
            ax = xb + 2 * n[5] * BLOCK
            ay = ax + BLOCK
            lam = c[6]
            mu = c[7]
            for j in range(nb):
                rx[j] = ax[j]
                ry[j] = ay[j]
                fx[j] = ex[j] * lam - ey[j] * mu
                fy[j] = ey[j] * lam + ex[j] * mu
        for j in range(nb):
            gx = ex[j] * w0 - ey[j] * w1
            gy = ey[j] * w0 + ex[j] * w1
            num = (rx[j] - qx[j] - gx) * fy[j] - (ry[j] - qy[j] - gy) * fx[j]
            t = num * (1.0 / (ex[j] * fy[j] - ey[j] * fx[j]))
            px[j] = qx[j] + ex[j] * t
            py[j] = qy[j] + ey[j] * t
    elif kind == RRR:
        ax = xb + 2 * n[1] * BLOCK
        ay = ax + BLOCK
        bx = xb + 2 * n[2] * BLOCK
        by = bx + BLOCK
        sg = gb + n[3] * BLOCK
        d = db + n[3] * BLOCK
        b2 = c[1] * c[1]
        a2 = c[0] * c[0]
        if n[4] >= 0:  # an actuator's length: the arm's squares in a scratch row
            u = ub + n[4] * BLOCK
            for j in range(nb):
                rx[j] = u[j] * u[j]
        else:
            for j in range(nb):
                rx[j] = a2
        for j in range(nb):
            vx = bx[j] - ax[j]
            vy = by[j] - ay[j]
            d2 = vx * vx + vy * vy
            kk = d2 + (rx[j] - b2)
            delta = d2 * (4.0 * rx[j]) - kk * kk
            d[j] = delta
            h = _sqrt0(delta) * sg[j]
            inv = 1.0 / (d2 * 2.0)
            px[j] = ax[j] + (kk * vx - h * vy) * inv
            py[j] = ay[j] + (kk * vy + h * vx) * inv
    elif kind == RRP:
        ax = xb + 2 * n[1] * BLOCK
        ay = ax + BLOCK
        sg = gb + n[2] * BLOCK
        d = db + n[2] * BLOCK
        _line(xb, nb, n + 3, c + 1, qx, qy, ex, ey)
        a2 = c[0] * c[0]
        for j in range(nb):
            vx = ax[j] - qx[j]
            vy = ay[j] - qy[j]
            t = vx * ex[j] + vy * ey[j]
            e = vx * ey[j] - vy * ex[j]
            delta = a2 - e * e
            d[j] = delta
            t = t + _sqrt0(delta) * sg[j]
            px[j] = qx[j] + ex[j] * t
            py[j] = qy[j] + ey[j] * t
    else:  # RPR
        bx = xb + 2 * n[1] * BLOCK
        by = bx + BLOCK
        ax = xb + 2 * n[2] * BLOCK
        ay = ax + BLOCK
        sg = gb + n[3] * BLOCK
        d = db + n[3] * BLOCK
        e = c[0]
        ell = c[1]
        for j in range(nb):
            vx = ax[j] - bx[j]
            vy = ay[j] - by[j]
            r = vx * vx + vy * vy
            delta = r - e * e
            d[j] = delta
            h = _sqrt0(delta) * sg[j]
            inv = (1.0 / r) * ell
            px[j] = bx[j] + (h * vx + vy * e) * inv
            py[j] = by[j] + (h * vy - vx * e) * inv


def linkage_positions(const int[::1] kinds, const int[:, ::1] ints, const double[:, ::1] reals, const double[:, :] U,
                      const double[:, :] signs, double[:, :, ::1] X, double[:, ::1] D):
    """Every point `X` `(K, P, 2)` and every signed step's discriminant `D` `(K, m)` for inputs `U`
    `(K, a)` and per-sample signs `signs` `(K, m)` (each already times its `keep`: 0 holds a step
    in line; any strides, a broadcast row too), filled in place. MemoryError if its block's scratch
    cannot be had."""
    cdef Py_ssize_t K = U.shape[0], S = kinds.shape[0], P = X.shape[1], m = D.shape[1], a = U.shape[1]
    cdef Py_ssize_t k0, nb, j, i, s, blk, rows = 2 * P + 3 * a + 2 * m + 8
    cdef double* buf = <double*>malloc(rows * BLOCK * sizeof(double))
    cdef double* xb = buf
    cdef double* ub
    cdef double* cb
    cdef double* sb
    cdef double* gb
    cdef double* db
    cdef double* tmp
    if buf == NULL:
        raise MemoryError("the compiled core's scratch for a block of samples")
    ub = xb + 2 * P * BLOCK
    cb = ub + a * BLOCK
    sb = cb + a * BLOCK
    gb = sb + a * BLOCK
    db = gb + m * BLOCK
    tmp = db + m * BLOCK
    try:
        with nogil:
            for blk in range((K + BLOCK - 1) // BLOCK):
                k0 = blk * BLOCK
                nb = K - k0 if K - k0 < BLOCK else BLOCK
                for i in range(a):
                    for j in range(nb):
                        ub[i * BLOCK + j] = U[k0 + j, i]
                    _sincos_row(ub + i * BLOCK, nb, sb + i * BLOCK, cb + i * BLOCK)
                for i in range(m):
                    for j in range(nb):
                        gb[i * BLOCK + j] = signs[k0 + j, i]
                for s in range(S):
                    _step(kinds[s], &ints[s, 0], &reals[s, 0], nb, xb, ub, cb, sb, gb, db, tmp)
                for j in range(nb):
                    for i in range(P):
                        X[k0 + j, i, 0] = xb[2 * i * BLOCK + j]
                        X[k0 + j, i, 1] = xb[(2 * i + 1) * BLOCK + j]
                    for i in range(m):
                        D[k0 + j, i] = db[i * BLOCK + j]
    finally:
        free(buf)


include "_topp.pxi"
include "_solve.pxi"
include "_clearance.pxi"
include "_certify.pxi"
include "_loop.pxi"
include "_sample.pxi"
include "_path.pxi"
include "_chart.pxi"
include "_lines.pxi"
include "_reduced.pxi"
