# The sampling of smooth segments (included by _core.pyx): `planner.loop.sampling.sample_segments` in one
# call, its segments a chart's straight legs (`planner.loop.flips.leg_segments`) or the three-long-link
# move's torus geodesic (`planner.loop._torus._evaluator`). The numpy flow is its twin: the same
# pilot, bisection rounds, placement and refinement rounds, in the same order and arithmetic.

from libc.math cimport ceil, hypot, rint
from libc.stdlib cimport qsort, realloc

cdef double TWO_PI_C = 6.283185307179586  # 2 pi, as planner.loop.geometry.TWO_PI
cdef double INV_TWO_PI = 1.0 / 6.283185307179586
cdef double TINY_C = 2.2250738585072014e-308  # the smallest positive normal float

# sample_lines' answers besides rows (its statuses)
cdef enum:
    SAMPLED = 0
    OVER_BUDGET = 1  # more samples than max_samples
    DISCONTINUOUS = 2  # an interval that cannot be refined
    NOT_CONVERGED = 3
    NO_MEMORY = 4


cdef struct Interval:
    Py_ssize_t seg
    double a_u
    double b_u
    Py_ssize_t a_id
    Py_ssize_t b_id
    double step


cdef struct Intervals:
    Interval* p
    Py_ssize_t n
    Py_ssize_t cap


cdef struct Legs:
    # the segments: straight lines d_from[s] + t delta[s] in a chart, t = 3u^2 - 2u^3, signs sigma[s];
    # or (torus) one torus geodesic
    bint torus
    const double* d_from  # (S, m - 1)
    const double* delta  # (S, m - 1)
    const signed char* sigma  # (S, m - 2)
    const double* L  # (m,)
    const Py_ssize_t* unit_of_link  # (n,)
    const double* offsets  # (n,)
    double base_angle
    Py_ssize_t m
    Py_ssize_t n
    double* d  # scratch (m - 1,)
    double* phi  # scratch (m + 1,)
    # the torus geodesic: the short units (shorts (ns,), their lengths ls) turn from psi_x by u * turn
    # relative to the long unit a; the long units b, c (lengths la, lb, lc) close the loop, elbow +1 or -1
    Py_ssize_t ns
    const Py_ssize_t* shorts
    const double* psi_x
    const double* turn
    const double* ls
    double la
    double lb
    double lc
    double elbow
    Py_ssize_t a
    Py_ssize_t b
    Py_ssize_t c
    double* scratch  # (3 ns,)
    double* rows  # the samples evaluated so far, (capacity, n)
    Py_ssize_t count
    Py_ssize_t capacity
    Py_ssize_t used  # samples charged (planner.loop.sampling.Sampling.used)
    Py_ssize_t max_samples  # -1: no bound
    # planner.loop.sampling's constants (KERNEL_RULES), stated there once
    double safety
    double settle
    double additive
    double smooth_max
    Py_ssize_t max_levels
    Py_ssize_t max_rounds
    double min_width
    Py_ssize_t max_parts


cdef int _push(Intervals* a, Interval iv) noexcept nogil:
    cdef Py_ssize_t cap
    cdef Interval* p
    if a.n == a.cap:
        cap = 2 * a.cap if a.cap else 64
        p = <Interval*>realloc(a.p, cap * sizeof(Interval))
        if p == NULL:
            return -1
        a.p, a.cap = p, cap
    a.p[a.n] = iv
    a.n += 1
    return 0


cdef int _charge(Legs* g, Py_ssize_t rows) noexcept nogil:
    """Sampling.charge: 1 past the bound."""
    g.used += rows
    return 1 if g.max_samples >= 0 and g.used > g.max_samples else 0


cdef Py_ssize_t _evaluate(Legs* g, Py_ssize_t s, double u) noexcept nogil:
    """Append the row of segment `s` at `u`; its id, or -1 without memory."""
    cdef Py_ssize_t j, w = g.m - 1, cap
    cdef double t
    cdef double* p
    if g.count == g.capacity:
        cap = 2 * g.capacity if g.capacity else 256
        p = <double*>realloc(g.rows, cap * g.n * sizeof(double))
        if p == NULL:
            return -1
        g.rows, g.capacity = p, cap
    if g.torus:
        _torus_row(g, u, g.rows + g.count * g.n)
        g.count += 1
        return g.count - 1
    t = u * u * (3.0 - 2.0 * u)
    for j in range(w):
        g.d[j] = g.d_from[s * w + j] + g.delta[s * w + j] * t
    _chart_row(g.d, 1, g.sigma + s * (g.m - 2), 1, g.L, g.m, g.unit_of_link, g.offsets, g.n, g.base_angle, g.phi,
               g.rows + g.count * g.n, 1)
    g.count += 1
    return g.count - 1


cdef void _torus_row(Legs* g, double u, double* out) noexcept nogil:
    """The torus geodesic's row at `u` into `out (n,)` (`torus_segment`'s evaluate with the gap's exact sum)."""
    cdef Py_ssize_t j, ns = g.ns
    cdef double* psi = g.scratch
    cdef double* sn = g.scratch + ns
    cdef double* cs = g.scratch + 2 * ns
    cdef double fx = g.la, fy = 0.0, gx, gy, co, si, phi_b, phi_c, shift
    for j in range(ns):
        psi[j] = g.psi_x[j] + u * g.turn[j]
    _sincos_row(psi, ns, sn, cs)
    for j in range(ns):  # the gap the long units b and c close: A + the short units
        fx = fx + cs[j] * g.ls[j]
        fy = fy + sn[j] * g.ls[j]
    gx = -fx
    gy = -fy
    _rotation(hypot(gx, gy), g.lb, g.lc, &co, &si)  # the angle opposite lc
    phi_b = _atan2(gy, gx) - g.elbow * _atan2(si, co)
    phi_c = _atan2(gy - g.lb * sin(phi_b), gx - g.lb * cos(phi_b))
    g.phi[g.a] = 0.0
    for j in range(ns):
        g.phi[g.shorts[j]] = psi[j]
    g.phi[g.b] = phi_b
    g.phi[g.c] = phi_c
    for j in range(g.n):
        out[j] = g.phi[g.unit_of_link[j]] + g.offsets[j]
    shift = g.base_angle - out[0]
    for j in range(g.n):
        out[j] = out[j] + shift


cdef double _largest_step(Legs* g, Py_ssize_t a, Py_ssize_t b) noexcept nogil:
    """The largest wrapped angle change from row `a` to row `b` (NaN if any is)."""
    cdef Py_ssize_t j
    cdef double v, top = 0.0
    cdef const double* ra = g.rows + a * g.n
    cdef const double* rb = g.rows + b * g.n
    for j in range(g.n):
        v = rb[j] - ra[j]
        v = fabs(v - TWO_PI_C * rint(v * INV_TWO_PI))
        if j == 0 or v != v or v > top:
            top = v
    return top


cdef int _by_place(const void* x, const void* y) noexcept nogil:
    cdef const Interval* a = <const Interval*>x
    cdef const Interval* b = <const Interval*>y
    if a.seg != b.seg:
        return -1 if a.seg < b.seg else 1
    if a.a_u != b.a_u:
        return -1 if a.a_u < b.a_u else 1
    return 0


cdef int _halves(Legs* g, Interval* iv, Interval* left, Interval* right) noexcept nogil:
    """`iv` cut in two equal parameter halves (the middle row evaluated); -1 without memory."""
    cdef double mid = iv.a_u + (iv.b_u - iv.a_u) * 0.5
    cdef Py_ssize_t at = _evaluate(g, iv.seg, mid)
    if at < 0:
        return -1
    left[0] = Interval(iv.seg, iv.a_u, mid, iv.a_id, at, _largest_step(g, iv.a_id, at))
    right[0] = Interval(iv.seg, mid, iv.b_u, at, iv.b_id, _largest_step(g, at, iv.b_id))
    return 0


cdef int _settle(Legs* g, Intervals* active, Intervals* settled, double target) noexcept nogil:
    """planner.loop.sampling._settle: bisect the pilot's intervals until each is short or smooth;
    `settled` gets them. A status."""
    cdef Intervals keep, halves
    cdef Interval left, right
    cdef Py_ssize_t level, i
    cdef double width
    for level in range(g.max_levels):
        keep = Intervals(NULL, 0, 0)
        for i in range(active.n):
            if active.p[i].step <= g.settle * target:
                if _push(settled, active.p[i]) < 0:
                    free(keep.p)
                    return NO_MEMORY
            elif _push(&keep, active.p[i]) < 0:
                free(keep.p)
                return NO_MEMORY
        free(active.p)
        active[0] = keep
        if active.n == 0:
            return SAMPLED
        width = INFINITY
        for i in range(active.n):
            if active.p[i].b_u - active.p[i].a_u < width:
                width = active.p[i].b_u - active.p[i].a_u
        if width < g.min_width:
            break
        if _charge(g, active.n):
            return OVER_BUDGET
        halves = Intervals(NULL, 0, 0)
        for i in range(active.n):
            if _halves(g, &active.p[i], &left, &right) < 0:
                free(halves.p)
                return NO_MEMORY
            if ((left.step + right.step <= (1.0 + g.additive) * active.p[i].step)
                    and (left.step if left.step >= right.step or left.step != left.step else right.step) <= g.smooth_max * target):
                if _push(settled, left) < 0 or _push(settled, right) < 0:
                    free(halves.p)
                    return NO_MEMORY
            elif _push(&halves, left) < 0 or _push(&halves, right) < 0:
                free(halves.p)
                return NO_MEMORY
        free(active.p)
        active[0] = halves
    for i in range(active.n):  # the final check refines what is left
        if _push(settled, active.p[i]) < 0:
            return NO_MEMORY
    return SAMPLED


cdef int _pilot(Legs* g, Py_ssize_t count, const double* pu, Py_ssize_t per, Intervals* out) noexcept nogil:
    """planner.loop.sampling._pilot: `per + 1` rows per segment at the parameters `pu`, and their intervals."""
    cdef Py_ssize_t s, i, at
    if _charge(g, count * (per + 1)):
        return OVER_BUDGET
    for s in range(count):
        for i in range(per + 1):
            if _evaluate(g, s, pu[i]) < 0:
                return NO_MEMORY
    for s in range(count):
        for i in range(per):
            at = s * (per + 1) + i
            if _push(out, Interval(s, pu[i], pu[i + 1], at, at + 1, _largest_step(g, at, at + 1))) < 0:
                return NO_MEMORY
    return SAMPLED


cdef int _place(Intervals* settled, Py_ssize_t count, double target, Py_ssize_t* bounds, Py_ssize_t** which_out,
                double** u_out, Py_ssize_t* K_out) noexcept nogil:
    """planner.loop.sampling._placement (with `_monotone_cubic`): the samples' segments and
    parameters (`K_out` of them, malloc'd) and each segment's first sample `bounds (count + 1,)`."""
    cdef Py_ssize_t N = settled.n, i, s, k, K, lo, hi, mid
    cdef double eps = 1e-12 * target, xq, t, v, den
    cdef double* x = <double*>malloc((N + 1) * 7 * sizeof(double))
    cdef Py_ssize_t* first = <Py_ssize_t*>malloc((2 * count + 2) * sizeof(Py_ssize_t))
    cdef double* y
    cdef double* slope
    cdef double* c1
    cdef double* c2
    cdef double* c3
    cdef double* secant
    cdef Py_ssize_t* parts
    cdef Py_ssize_t* which = NULL
    cdef double* u = NULL
    if x == NULL or first == NULL:
        free(x)
        free(first)
        return NO_MEMORY
    y, slope, c1, c2, c3, secant = x + (N + 1), x + 2 * (N + 1), x + 3 * (N + 1), x + 4 * (N + 1), x + 5 * (N + 1), x + 6 * (N + 1)
    parts = first + count + 1
    qsort(settled.p, N, sizeof(Interval), _by_place)
    x[0] = 0.0
    for i in range(N):
        x[i + 1] = x[i] + (settled.p[i].step + eps)  # strictly increasing, even where a segment rests
        y[i] = <double>settled.p[i].seg + settled.p[i].a_u
    y[N] = <double>count
    i = 0
    for s in range(count + 1):  # np.searchsorted(seg, s): where each segment starts
        while i < N and settled.p[i].seg < s:
            i += 1
        first[s] = i
    K = 1
    for s in range(count):
        v = ceil((x[first[s + 1]] - x[first[s]]) / target)
        parts[s] = <Py_ssize_t>v if v > 1.0 else 1
        K += parts[s]
    for i in range(N):  # Fritsch-Butland slopes: harmonic means of the neighbouring secants
        secant[i] = (y[i + 1] - y[i]) / (x[i + 1] - x[i])
    slope[0] = secant[0]
    slope[N] = secant[N - 1]
    for i in range(1, N):
        den = secant[i - 1] + secant[i]
        if den < TINY_C:
            den = TINY_C
        slope[i] = (secant[i - 1] * secant[i]) * 2.0 / den
    for i in range(N):
        c1[i] = (x[i + 1] - x[i]) * slope[i]
        c3[i] = (x[i + 1] - x[i]) * slope[i + 1]
        c2[i] = 3.0 * (y[i + 1] - y[i]) - 2.0 * c1[i] - c3[i]
        c3[i] = c3[i] + (c1[i] - 2.0 * (y[i + 1] - y[i]))
    which = <Py_ssize_t*>malloc(K * sizeof(Py_ssize_t))
    u = <double*>malloc(K * sizeof(double))
    if which == NULL or u == NULL:
        free(x)
        free(first)
        free(which)
        free(u)
        return NO_MEMORY
    which[0] = 0
    u[0] = 0.0
    bounds[0] = 0
    i = 1
    for s in range(count):
        for k in range(1, parts[s] + 1):
            xq = x[first[s]] + (x[first[s + 1]] - x[first[s]]) * (<double>k / <double>parts[s])
            lo, hi = 0, N + 1  # np.searchsorted(x, xq, side="right") - 1, at most N - 1
            while lo < hi:
                mid = (lo + hi) // 2
                if x[mid] <= xq:
                    lo = mid + 1
                else:
                    hi = mid
            mid = lo - 1
            if mid > N - 1:
                mid = N - 1
            if mid < 0:
                mid = 0
            t = (xq - x[mid]) / (x[mid + 1] - x[mid])
            v = ((c3[mid] * t + c2[mid]) * t + c1[mid]) * t + y[mid]
            v = v - <double>s
            if k == parts[s]:
                v = 1.0
            if v > 1.0:
                v = 1.0
            if v < 0.0:
                v = 0.0
            which[i] = s
            u[i] = v
            i += 1
        bounds[s + 1] = i - 1
    free(x)
    free(first)
    which_out[0], u_out[0], K_out[0] = which, u, K
    return SAMPLED


cdef int _refine(Legs* g, Intervals* final, double max_step, double target, double* info) noexcept nogil:
    """planner.loop.sampling.sample_segments' refinement rounds: split every interval whose step
    exceeds `max_step` into equal parts until none does. DISCONTINUOUS with `info` = (u, step)."""
    cdef Intervals next_
    cdef Interval* iv
    cdef Py_ssize_t r, i, k, p, bad, fresh, prev_id, at
    cdef double span, least, at_u, worst, prev_u, uk, width
    for r in range(g.max_rounds):
        bad, fresh, least, at_u, worst = 0, 0, INFINITY, 0.0, 0.0
        for i in range(final.n):
            iv = &final.p[i]
            if iv.step > max_step:
                bad += 1
                span = iv.b_u - iv.a_u
                if span < least:
                    least, at_u = span, iv.a_u
                if iv.step > worst:
                    worst = iv.step
                p = <Py_ssize_t>ceil(iv.step / target)
                fresh += (p if p < g.max_parts else g.max_parts) - 1
        if bad == 0:
            return SAMPLED
        if least < g.min_width:
            info[0], info[1] = at_u, worst
            return DISCONTINUOUS
        if _charge(g, fresh):
            return OVER_BUDGET
        next_ = Intervals(NULL, 0, 0)
        for i in range(final.n):
            if not final.p[i].step > max_step and _push(&next_, final.p[i]) < 0:
                free(next_.p)
                return NO_MEMORY
        for i in range(final.n):
            iv = &final.p[i]
            if not iv.step > max_step:
                continue
            p = <Py_ssize_t>ceil(iv.step / target)
            p = p if p < g.max_parts else g.max_parts
            width = iv.b_u - iv.a_u
            prev_id, prev_u = iv.a_id, iv.a_u
            for k in range(1, p):
                uk = iv.a_u + width * (<double>k / <double>p)
                at = _evaluate(g, iv.seg, uk)
                if at < 0 or _push(&next_, Interval(iv.seg, prev_u, uk, prev_id, at, _largest_step(g, prev_id, at))) < 0:
                    free(next_.p)
                    return NO_MEMORY
                prev_id, prev_u = at, uk
            if _push(&next_, Interval(iv.seg, prev_u, iv.b_u, prev_id, iv.b_id, _largest_step(g, prev_id, iv.b_id))) < 0:
                free(next_.p)
                return NO_MEMORY
        free(final.p)
        final[0] = next_
    return NOT_CONVERGED


def sample_lines(const double[:, ::1] d_from, const double[:, ::1] delta, const signed char[:, ::1] sigma,
                 const double[::1] L, const Py_ssize_t[::1] unit_of_link, const double[::1] offsets, double base_angle,
                 const double[::1] pilot_u, double max_step, Py_ssize_t used, Py_ssize_t max_samples, tuple rules):
    """Samples of the straight legs `d_from[s] -> d_from[s] + delta[s]` (`(S, m - 1)`, signs
    `sigma (S, m - 2)`) of a chart (`L (m,)`, `unit_of_link (n,)`, `offsets (n,)`, `base_angle`),
    each leg's line parameter `3u^2 - 2u^3`, as `planner.loop.sampling.sample_segments` takes them:
    its pilot at `pilot_u (per + 1,)` per leg, its rules `rules` (`KERNEL_RULES`), `used` samples
    charged before and at most `max_samples` (-1: no bound).

    Returns `(status, rows, bounds, used, u, step)`: status 0 with the rows `(K, n)` and each
    leg's first row `bounds (S + 1,)`; 1 past `max_samples`; 2 when an interval near `u` with a
    step of `step` cannot be refined; 3 when the refinement did not converge (rows None then).
    `used` counts the samples charged. MemoryError if its memory cannot be had."""
    cdef Legs g
    g.torus = False
    g.d_from, g.delta, g.sigma = &d_from[0, 0], &delta[0, 0], &sigma[0, 0]
    g.L, g.unit_of_link, g.offsets, g.base_angle, g.m, g.n = &L[0], &unit_of_link[0], &offsets[0], base_angle, L.shape[0], unit_of_link.shape[0]
    g.scratch = NULL
    return _sampled(&g, d_from.shape[0], pilot_u, max_step, used, max_samples, rules)


def sample_torus(const Py_ssize_t[::1] shorts, const double[::1] psi_x, const double[::1] turn, const double[::1] ls,
                 double la, double lb, double lc, double elbow, Py_ssize_t a, Py_ssize_t b, Py_ssize_t c, Py_ssize_t m,
                 const Py_ssize_t[::1] unit_of_link, const double[::1] offsets, double base_angle,
                 const double[::1] pilot_u, double max_step, Py_ssize_t used, Py_ssize_t max_samples, tuple rules):
    """`sample_lines` for the three-long-link move's one segment (`planner.loop._torus._evaluator`
    with the gap's exact sum): the short units `shorts (ns,)` of lengths `ls (ns,)` at angles
    `psi_x + u turn` relative to the long unit `a`, the long units `b` and `c` closing the loop
    with elbow `elbow`; `la`, `lb`, `lc` the long units' lengths, `m` the units. The same answer."""
    cdef Legs g
    cdef Py_ssize_t ns = shorts.shape[0]
    g.torus = True
    g.ns, g.shorts, g.psi_x, g.turn, g.ls = ns, &shorts[0], &psi_x[0], &turn[0], &ls[0]
    g.la, g.lb, g.lc, g.elbow, g.a, g.b, g.c = la, lb, lc, elbow, a, b, c
    g.unit_of_link, g.offsets, g.base_angle, g.m, g.n = &unit_of_link[0], &offsets[0], base_angle, m, unit_of_link.shape[0]
    g.scratch = <double*>malloc((3 * ns + 1) * sizeof(double))
    if g.scratch == NULL:
        raise MemoryError("the compiled core's scratch for sampling a torus move")
    try:
        return _sampled(&g, 1, pilot_u, max_step, used, max_samples, rules)
    finally:
        free(g.scratch)


cdef tuple _sampled(Legs* gp, Py_ssize_t S, const double[::1] pilot_u, double max_step, Py_ssize_t used,
                    Py_ssize_t max_samples, tuple rules):
    """The sampling of `S` segments described by `gp` (sample_lines' answer)."""
    import numpy as np
    cdef Legs g = gp[0]
    cdef Py_ssize_t m = g.m, n = g.n, per = pilot_u.shape[0] - 1
    cdef Intervals active = Intervals(NULL, 0, 0), settled = Intervals(NULL, 0, 0)
    cdef Py_ssize_t* which = NULL
    cdef double* u = NULL
    cdef Py_ssize_t K = 0, k, N, s, src
    cdef int status
    cdef double target = rules[0] * max_step
    cdef double info[2]
    cdef double worst
    cdef Py_ssize_t[::1] bounds = np.empty(S + 1, dtype=np.intp)
    cdef double[:, ::1] rows
    info[0], info[1] = NAN, NAN
    g.rows, g.count, g.capacity, g.used, g.max_samples = NULL, 0, 0, used, max_samples
    g.safety, g.settle, g.additive, g.smooth_max = rules[0], rules[1], rules[2], rules[3]
    g.max_levels, g.max_rounds, g.min_width, g.max_parts = rules[4], rules[5], rules[6], rules[7]
    g.d = <double*>malloc((2 * m + 2) * sizeof(double))
    if g.d == NULL:
        raise MemoryError("the compiled core's scratch for sampling legs")
    g.phi = g.d + m
    try:
        with nogil:
            status = _pilot(&g, S, &pilot_u[0], per, &active)
            if status == SAMPLED:
                status = _settle(&g, &active, &settled, target)
            if status == SAMPLED:
                status = _place(&settled, S, target, &bounds[0], &which, &u, &K)
            if status == SAMPLED:
                status = OVER_BUDGET if _charge(&g, K) else SAMPLED
            if status == SAMPLED:
                g.count = 0  # the pilot's rows are dropped
                for k in range(K):
                    if _evaluate(&g, which[k], u[k]) < 0:
                        status = NO_MEMORY
                        break
            if status == SAMPLED:
                worst = 0.0
                free(active.p)
                active = Intervals(NULL, 0, 0)
                for k in range(K - 1):
                    if _push(&active, Interval(which[k + 1], u[k] if which[k] == which[k + 1] else 0.0, u[k + 1], k, k + 1,
                                               _largest_step(&g, k, k + 1))) < 0:
                        status = NO_MEMORY
                        break
                    if active.p[k].step != active.p[k].step or active.p[k].step > worst:
                        worst = active.p[k].step  # NumPy's max: a NaN stays
            if status == SAMPLED and not worst <= max_step:
                status = _refine(&g, &active, max_step, target, info)
                if status == SAMPLED:  # planner.loop.sampling._joined: the rows in order
                    N = active.n
                    qsort(active.p, N, sizeof(Interval), _by_place)
                    k = 0
                    for s in range(S):
                        while k < N and active.p[k].seg < s:
                            k += 1
                        bounds[s] = k
                    bounds[S] = N
                    K = -1
        if status == NO_MEMORY:
            raise MemoryError("the compiled core's memory for sampling legs")
        if status != SAMPLED:
            return status, None, None, g.used, info[0], info[1]
        if K >= 0:
            out = np.empty((K, n))
            rows = out
            for k in range(K):
                for s in range(n):
                    rows[k, s] = g.rows[k * n + s]
        else:
            N = active.n
            out = np.empty((N + 1, n))
            rows = out
            for k in range(N + 1):
                src = active.p[k].a_id if k < N else active.p[N - 1].b_id
                for s in range(n):
                    rows[k, s] = g.rows[src * n + s]
        return SAMPLED, out, np.asarray(bounds), g.used, info[0], info[1]
    finally:
        free(g.d)
        free(g.rows)
        free(active.p)
        free(settled.p)
        free(which)
        free(u)
