# Included by _core.pyx: a sampled path's measures for the path contract, the unwrapping that
# assembles it and its largest steps (the twins of `planner.loop.linkage.Linkage.check_path`'s numpy
# checks, of `planner.loop.sampling.assemble` and of `planner.loop.geometry.largest_steps`).

from libc.math cimport M_PI, hypot


def path_measures(const double[:, ::1] theta, const double[::1] lengths, const double[::1] start,
                  const double[::1] goal) -> tuple:
    """What the path contract bounds, for a path `theta (K, n)` (C-contiguous) with `K >= 2` and `lengths (n,)`:
    `(finite, inner, ends, step, base, start_off, goal_off)`: whether every angle is finite (the
    rest is not measured when not), the largest relative closure residual over the inner rows and
    over the two ends, the largest change of any angle between consecutive rows, how far the base
    angle moves from its first value, and the largest wrapped difference of `start`, `goal` `(n,)`
    from the first and the last row. MemoryError if its scratch cannot be had."""
    cdef Py_ssize_t K = theta.shape[0], n = theta.shape[1], r, i
    cdef double sx, sy, total = 0.0, res, inner = 0.0, ends = 0.0, step = 0.0, v, lo, hi, off_s = 0.0, off_g = 0.0
    cdef bint finite = True
    cdef const double* row
    cdef const double* before
    cdef double* buf = <double*>malloc((2 * n + 1) * sizeof(double))
    cdef double* s = buf
    cdef double* c = buf + n
    if buf == NULL:
        raise MemoryError("the compiled core's scratch for a row of angles")
    try:
        with nogil:
            for i in range(n):
                total = total + lengths[i]
            lo = hi = theta[0, 0]
            for r in range(K):
                for i in range(n):
                    finite = finite and fabs(theta[r, i]) < INFINITY  # not NaN, not infinite
                if not finite:
                    break
                _sincos_row(&theta[r, 0], n, s, c)
                sx = 0.0
                sy = 0.0
                for i in range(n):
                    sx = sx + lengths[i] * c[i]
                    sy = sy + lengths[i] * s[i]
                res = hypot(sx, sy) / total
                if r == 0 or r == K - 1:
                    ends = res if res > ends else ends
                else:
                    inner = res if res > inner else inner
                if r:
                    row, before = &theta[r, 0], &theta[r - 1, 0]
                    for i in range(n):
                        v = fabs(row[i] - before[i])
                        step = v if v > step else step
                lo = theta[r, 0] if theta[r, 0] < lo else lo
                hi = theta[r, 0] if theta[r, 0] > hi else hi
            if finite:
                for i in range(n):
                    v = start[i] - theta[0, i]
                    v = fabs(v - TWO_PI_C * rint(v / TWO_PI_C))
                    off_s = v if v > off_s else off_s
                    v = goal[i] - theta[K - 1, i]
                    v = fabs(v - TWO_PI_C * rint(v / TWO_PI_C))
                    off_g = v if v > off_g else off_g
    finally:
        free(buf)
    v = hi - theta[0, 0]
    return finite, inner, ends, step, (v if v > theta[0, 0] - lo else theta[0, 0] - lo), off_s, off_g


def unwrap_rows(double[:, ::1] path, const double[::1] start, const double[::1] goal):
    """`planner.loop.sampling.assemble` in place on `path (K, n)`: row 0 becomes `start`, every later
    row loses the whole turns its steps from the sampled row before it gained, and the last row
    becomes `goal (n,)` on the branch that continues the path. MemoryError if its scratch cannot be had."""
    cdef Py_ssize_t K = path.shape[0], n = path.shape[1], r, i
    cdef double here
    cdef double* previous = <double*>malloc(2 * n * sizeof(double))  # each angle as sampled in the row before
    cdef double* turns
    if previous == NULL:
        raise MemoryError("the compiled core's scratch for a row of angles")
    turns = previous + n
    try:
        with nogil:
            for i in range(n):
                path[0, i] = start[i]
                previous[i] = start[i]
                turns[i] = 0.0
            for r in range(1, K):
                for i in range(n):
                    here = path[r, i]
                    turns[i] = turns[i] + rint((here - previous[i]) * INV_TWO_PI)
                    previous[i] = here
                    path[r, i] = here - turns[i] * TWO_PI_C
            for i in range(n):
                path[K - 1, i] = goal[i] + TWO_PI_C * rint((path[K - 1, i] - goal[i]) / TWO_PI_C)
    finally:
        free(previous)


def largest_steps(const double[:, ::1] path, double[::1] out):
    """Each step's largest change of any angle, `out (K-1,)` for `path (K, n)` (not wrapped; NaN
    where an angle is NaN, as NumPy's maximum): the twin of `planner.loop.geometry.largest_steps`."""
    cdef Py_ssize_t K = path.shape[0], n = path.shape[1], r, i
    cdef double v, top
    with nogil:
        for r in range(K - 1):
            top = 0.0
            for i in range(n):
                v = fabs(path[r + 1, i] - path[r, i])
                if v > top or v != v:  # a NaN stays: nothing is greater than it
                    top = v
            out[r] = top
