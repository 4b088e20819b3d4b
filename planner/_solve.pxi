# Included by _core.pyx: many small dense linear systems, one per sample, by Gaussian elimination
# with partial pivoting (LAPACK's dgesv, which numpy.linalg.solve calls per matrix, is the twin).


cdef bint _solve_one(double* M, double* y, Py_ssize_t n) noexcept nogil:
    """Solve `M y' = y` in place (`M` `(n, n)` row-major, overwritten by its factors; `y` by the
    solution). False where a pivot is exactly 0 (the matrix is singular)."""
    cdef Py_ssize_t col, r, c, p
    cdef double best, v, f, inv
    for col in range(n):
        p = col
        best = fabs(M[col * n + col])
        for r in range(col + 1, n):
            v = fabs(M[r * n + col])
            if v > best:
                best = v
                p = r
        if M[p * n + col] == 0.0:
            return False
        if p != col:
            for c in range(col, n):
                v = M[col * n + c]
                M[col * n + c] = M[p * n + c]
                M[p * n + c] = v
            v = y[col]
            y[col] = y[p]
            y[p] = v
        inv = 1.0 / M[col * n + col]
        for r in range(col + 1, n):
            f = M[r * n + col] * inv
            if f != 0.0:
                for c in range(col + 1, n):
                    M[r * n + c] -= f * M[col * n + c]
                y[r] -= f * y[col]
    for r in range(n - 1, -1, -1):
        v = y[r]
        for c in range(r + 1, n):
            v -= M[r * n + c] * y[c]
        y[r] = v / M[r * n + r]
    return True


def solve_many(double[:, :, ::1] A, double[:, ::1] b) -> int:
    """Solve `A[k] x = b[k]` for every k, in place: `A` `(K, n, n)` is overwritten by its factors,
    `b` `(K, n)` by the solutions, NaN where `A[k]` is singular (a pivot exactly 0). Returns how
    many were singular."""
    cdef Py_ssize_t K = A.shape[0], n = A.shape[1], k, i
    cdef int singular = 0
    if A.shape[2] != n or b.shape[0] != K or b.shape[1] != n:
        raise ValueError(f"solve_many: A {tuple(A.shape)[:3]} and b {tuple(b.shape)[:2]} are not (K, n, n) and (K, n)")
    if n == 0:
        return 0
    with nogil:
        for k in range(K):
            if not _solve_one(&A[k, 0, 0], &b[k, 0], n):
                singular += 1
                for i in range(n):
                    b[k, i] = NAN
    return singular
