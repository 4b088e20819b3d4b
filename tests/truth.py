"""Ground truth and a path validator written from first principles for the tests.

Nothing here calls the planner's geometry: closure is summed from cos and sin, the topology
is the table of planner-math.md section 2 on sorted normalised lengths, the component is the
sign of a cross product of two long links' directions.
"""

from __future__ import annotations

import math

import numpy as np


def long_three(lengths) -> tuple[int, int, int] | None:
    """Indices (ascending) of the three long links when L2 + L3 > 1/2 of the total, else None."""
    lengths = [float(x) for x in lengths]
    total = sum(lengths)
    idx = sorted(range(len(lengths)), key=lambda i: -lengths[i])
    if (lengths[idx[1]] + lengths[idx[2]]) / total > 0.5:
        return tuple(sorted(idx[:3]))  # type: ignore[return-value]
    return None


def truth_component(lengths, theta) -> int:
    """+1/-1: the sign of cross(u_a, u_b) for the first two long links (by index)."""
    a, b, _ = long_three(lengths)
    cross = math.cos(theta[a]) * math.sin(theta[b]) - math.sin(theta[a]) * math.cos(theta[b])
    return 1 if cross > 0 else -1


def truth_exists(lengths, start, goal) -> bool:
    """A path exists iff C-space is connected or start and goal share the component."""
    if long_three(lengths) is None:
        return True
    return truth_component(lengths, start) == truth_component(lengths, goal)


def residuals(lengths, path) -> np.ndarray:
    """Relative closure residual of each row of `path (K, n)`."""
    lengths = np.asarray(lengths, dtype=float)
    x = (np.cos(path) * lengths).sum(axis=1)
    y = (np.sin(path) * lengths).sum(axis=1)
    return np.sqrt(x * x + y * y) / lengths.sum()


def check_path(lengths, start, goal, path, max_step, closure_tol=1e-9) -> None:
    """Raise AssertionError unless `path` is a valid motion from `start` to `goal`."""
    lengths = np.asarray(lengths, dtype=float)
    n = lengths.size
    path = np.asarray(path, dtype=float)
    if path.ndim != 2 or path.shape[1] != n or path.shape[0] < 2:
        raise AssertionError(f"path has shape {path.shape}, expected (K>=2, {n})")
    if not np.all(np.isfinite(path)):
        raise AssertionError("path has non-finite entries")
    if not np.array_equal(path[0], np.asarray(start, dtype=float)):
        raise AssertionError(f"path[0] != start: max diff {np.abs(path[0] - start).max():.3e}")
    turns = (path[-1] - np.asarray(goal)) / (2 * math.pi)
    off = np.abs(turns - np.round(turns)).max() * 2 * math.pi
    if off > 1e-9:
        raise AssertionError(f"path[-1] != goal modulo 2 pi: off by {off:.3e}")
    res = residuals(lengths, path)
    if path.shape[0] > 2 and res[1:-1].max() > closure_tol:
        k = int(np.argmax(res[1:-1])) + 1
        raise AssertionError(f"sample {k} does not close: residual {res[k]:.3e} > {closure_tol:.0e}")
    steps = np.abs(np.diff(path, axis=0)).max(axis=1)
    if steps.max() > max_step * (1 + 1e-12):
        k = int(np.argmax(steps))
        raise AssertionError(f"step {k}->{k + 1} changes an angle by {steps[k]:.4g} > max_step {max_step}")
    if np.abs(path[:, 0] - path[0, 0]).max() > 1e-12:
        raise AssertionError("the base angle moves")
    if long_three(lengths) is not None:
        comps = {truth_component(lengths, row) for row in path}
        if len(comps) != 1:
            raise AssertionError("the component sign changes along the path")


def fewest_samples(path, ranges, max_step) -> int:
    """The fewest samples any sampling of these pieces of `path (K, n)` could have with steps of
    at most `max_step`: each piece's length in the largest-angle norm (summed over its steps)
    over `max_step`, rounded up, plus one. `ranges`: each piece's inclusive sample range."""
    steps = np.abs(np.diff(np.asarray(path, dtype=float), axis=0)).max(axis=1)
    return 1 + sum(max(1, math.ceil(steps[a:b].sum() / max_step - 1e-9)) for a, b in ranges)



def singularity_distance(lengths, path) -> np.ndarray:
    """`sqrt(det(J J^T)) / (W / 2)` `(K,)` of each row of `path (K, n)`, from the closure Jacobian
    itself: `J (2, n-1)` has columns `l_i (-sin, cos) theta_i` (the base excluded) and
    `W = sum l_i^2` over those links; 0 exactly at singular configurations, 1 at most."""
    lengths = np.asarray(lengths, dtype=float)
    path = np.atleast_2d(np.asarray(path, dtype=float))
    jx = -lengths[1:] * np.sin(path[:, 1:])
    jy = lengths[1:] * np.cos(path[:, 1:])
    gram = np.stack([np.stack([(jx * jx).sum(1), (jx * jy).sum(1)], -1),
                     np.stack([(jx * jy).sum(1), (jy * jy).sum(1)], -1)], -2)
    w = float((lengths[1:] ** 2).sum())
    return np.sqrt(np.clip(4.0 * np.linalg.det(gram) / w**2, 0.0, None))


def cross_product(lengths, path) -> np.ndarray:
    """`sin(theta_b - theta_a)` `(K,)` for the first two long links a < b (three long links)."""
    a, b, _ = long_three(lengths)
    path = np.atleast_2d(np.asarray(path, dtype=float))
    return np.cos(path[:, a]) * np.sin(path[:, b]) - np.sin(path[:, a]) * np.cos(path[:, b])


def joints(lengths, theta) -> list[tuple[float, float]]:
    """The joint positions p_0 = (0, 0), p_{i+1} = p_i + l_i (cos, sin) of one configuration."""
    out, x, y = [(0.0, 0.0)], 0.0, 0.0
    for length, angle in zip(lengths, theta, strict=True):
        x, y = x + float(length) * math.cos(angle), y + float(length) * math.sin(angle)
        out.append((x, y))
    return out


def obstacle_shape(spec: dict):
    """The shapely geometry of a request's obstacle and its radius (a disc: its centre and r)."""
    from shapely.geometry import MultiPoint, Point

    if "point" in spec:
        return Point(spec["point"]), 0.0
    if "disc" in spec:
        return Point(spec["disc"]["center"]), float(spec["disc"]["radius"])
    return MultiPoint([tuple(p) for p in spec["polygon"]]).convex_hull, 0.0


def link_distances(lengths, theta, specs: list[dict]) -> np.ndarray:
    """`(n, m)`: each link's distance to each obstacle of one configuration, by shapely (exact:
    0 where a link meets a polygon; a disc is its centre's distance less the radius, floored)."""
    from shapely.geometry import LineString

    p = joints(lengths, theta)
    shapes = [obstacle_shape(s) for s in specs]
    out = np.empty((len(lengths), len(specs)))
    for i in range(len(lengths)):
        segment = LineString([p[i], p[i + 1]])
        for j, (shape, radius) in enumerate(shapes):
            out[i, j] = max(segment.distance(shape) - radius, 0.0)
    return out


def winding_number(points: list[tuple[float, float]], x: tuple[float, float]) -> int:
    """The winding number of the closed polygon `points` about `x` by signed crossings of the
    ray from `x` towards +x (an edge crossing upwards counts +1, downwards -1)."""
    w = 0
    for (ax, ay), (bx, by) in zip(points, points[1:] + points[:1], strict=True):
        if (ay <= x[1]) != (by <= x[1]):
            at = ax + (x[1] - ay) * (bx - ax) / (by - ay)
            if at > x[0]:
                w += 1 if by > ay else -1
    return w


def resampled(lengths, path, factor: int = 10) -> np.ndarray:
    """`factor - 1` closed configurations between each two samples of `path (K, n)` (angles
    interpolated, then projected onto closure moving each link in proportion to how far the
    step moves it, so that a link the step leaves in place stays: the motions the certified
    check speaks of move each angle monotonically between samples), with the samples themselves:
    where the clearance promised between samples is checked."""
    path = np.asarray(path, dtype=float)
    t = np.arange(factor) / factor
    moved = np.diff(path, axis=0)
    inner = path[:-1, None, :] + t[None, :, None] * moved[:, None, :]
    weights = np.abs(moved[:, 1:])
    weights[weights.max(axis=1) == 0.0] = 1.0  # a step that moves nothing: its rows are its sample
    weights += 1e-6 * weights.max(axis=1, keepdims=True)  # two links that move, whatever the step
    weights = np.concatenate([np.repeat(weights, factor, axis=0), np.ones((1, path.shape[1] - 1))])
    return closed(lengths, np.concatenate([inner.reshape(-1, path.shape[1]), path[-1:]]), weights=weights)


def closed(lengths, rows, iterations: int = 8, weights=None) -> np.ndarray:
    """`rows (K, n)` moved onto closure with the base fixed: Gauss-Newton's steps on the two
    closure equations (written here from cos and sin, not the planner's projection), least norm
    in the metric of `weights (K, n-1)` (each link's share of the motion; default all 1)."""
    L = np.asarray(lengths, dtype=float)
    th = np.array(rows, dtype=float)
    w = np.ones((th.shape[0], th.shape[1] - 1)) if weights is None else np.asarray(weights, dtype=float)
    for _ in range(iterations):
        r = np.stack([(L * np.cos(th)).sum(axis=1), (L * np.sin(th)).sum(axis=1)], axis=1)  # (K, 2)
        J = np.stack([-L[1:] * np.sin(th[:, 1:]), L[1:] * np.cos(th[:, 1:])], axis=1)  # (K, 2, n-1)
        JW = J * w[:, None, :]
        step = np.einsum("kin,ki->kn", JW, np.linalg.solve(JW @ J.transpose(0, 2, 1), r[..., None])[..., 0])
        th[:, 1:] -= step
    return th


def least_distance(lengths, path, specs: list[dict], moving: bool = True) -> float:
    """The least distance, by shapely, of any (moving) link to any obstacle over `path (K, n)`."""
    return min(float(link_distances(lengths, th, specs)[1 if moving else 0:].min()) for th in path)


def closure_jacobian(lengths, theta) -> np.ndarray:
    """`(2, n-1)`: d(p_n)/d(theta_1 .. theta_{n-1}) of one configuration, from cos and sin."""
    L = np.asarray(lengths, dtype=float)
    return np.array([[-L[j] * math.sin(theta[j]) for j in range(1, len(L))],
                     [L[j] * math.cos(theta[j]) for j in range(1, len(L))]])


def consistent_motion(lengths, theta, rng) -> tuple[np.ndarray, np.ndarray]:
    """Link-angle rates and accelerations `(n,)` (base 0) that keep `theta` closed: rates in the
    closure Jacobian's null space, accelerations with `J qdd = sum_j l_j u_j qd_j^2`."""
    L = np.asarray(lengths, dtype=float)
    J = closure_jacobian(L, theta)
    free = rng.normal(size=J.shape[1])
    rates = free - np.linalg.pinv(J) @ (J @ free)
    bias = np.array([sum(L[j + 1] * math.cos(theta[j + 1]) * rates[j] ** 2 for j in range(len(rates))),
                     sum(L[j + 1] * math.sin(theta[j + 1]) * rates[j] ** 2 for j in range(len(rates)))])
    free = rng.normal(size=J.shape[1])
    acc = free - np.linalg.pinv(J) @ (J @ free - bias)
    return np.concatenate([[0.0], rates]), np.concatenate([[0.0], acc])


def newton_euler(lengths, theta, rates, acc, mass, com, inertia, gravity, forces, torques, actuated):
    """Joint torques `(a,)` and pin forces `(n, 2)` of one sample by every moving link's free-body
    equations (force and moment about its centre of mass), solved with the pin forces as one
    linear system. `forces`: (link, along, normal, (fx, fy)); `torques` (n,) on the links; pin j's
    force is the one link j-1 exerts on link j (pin 0: link n-1 on the base)."""
    L = np.asarray(lengths, dtype=float)
    n = len(L)
    p = [np.zeros(2)]
    for i in range(n):
        p.append(p[-1] + L[i] * np.array([math.cos(theta[i]), math.sin(theta[i])]))

    def point(i, a, b):  # position and acceleration of the point (a, b) of link i
        u = np.array([math.cos(theta[i]), math.sin(theta[i])])
        w = np.array([-u[1], u[0]])
        pos = p[i] + L[i] * (a * u + b * w)
        acc_p = np.zeros(2)
        for j in range(i):
            uj = np.array([math.cos(theta[j]), math.sin(theta[j])])
            wj = np.array([-uj[1], uj[0]])
            acc_p += L[j] * (wj * acc[j] - uj * rates[j] ** 2)
        acc_p += L[i] * ((a * w - b * u) * acc[i] - (a * u + b * w) * rates[i] ** 2)
        return pos, acc_p

    a_idx = {j: c for c, j in enumerate(actuated)}
    size = 2 * n + len(actuated)  # unknowns: F_1 .. F_n (F_n: link n-1 on the base) and the torques
    rows, rhs = [], []

    def cross(r, col):  # the moment r x F of unknown force column `col` as a row
        row = np.zeros(size)
        row[col], row[col + 1] = -r[1], r[0]
        return row

    for i in range(1, n):
        c, a_c = point(i, com[i][0], com[i][1])
        fi, fo = 2 * (i - 1), 2 * i  # F_i acts on link i at p_i; -F_{i+1} at p_{i+1}
        ext, moment = mass[i] * np.asarray(gravity, float), float(torques[i])
        for link, al, nm, fv in forces:
            if link == i:
                x, _ = point(i, al, nm)
                ext = ext + np.asarray(fv, float)
                moment += (x - c)[0] * fv[1] - (x - c)[1] * fv[0]
        for axis in range(2):
            row = np.zeros(size)
            row[fi + axis], row[fo + axis] = 1.0, -1.0
            rows.append(row)
            rhs.append(mass[i] * a_c[axis] - ext[axis])
        row = cross(p[i] - c, fi) - cross(p[i + 1] - c, fo)
        if i in a_idx:
            row[2 * n + a_idx[i]] += 1.0
        nxt = (i + 1) % n
        if nxt in a_idx:
            row[2 * n + a_idx[nxt]] -= 1.0
        rows.append(row)
        rhs.append(inertia[i] * acc[i] - moment)
    sol = np.linalg.solve(np.array(rows), np.array(rhs))
    pins = sol[: 2 * n].reshape(n, 2)  # F_1 .. F_n
    return sol[2 * n:], np.vstack([pins[-1:], pins[:-1]])  # pin 0 first, then pins 1 .. n-1


def mechanical_energy_rate(lengths, theta, rates, acc, mass, com, inertia, gravity) -> float:
    """d/dt of kinetic plus gravitational potential energy of the moving links, from each
    centre of mass's velocity and acceleration."""
    L = np.asarray(lengths, dtype=float)
    total = 0.0
    for i in range(1, len(L)):
        v, a = np.zeros(2), np.zeros(2)
        for j in range(i + 1):
            uj = np.array([math.cos(theta[j]), math.sin(theta[j])])
            wj = np.array([-uj[1], uj[0]])
            al, nm = (1.0, 0.0) if j < i else com[i]
            lever = L[j] * (al * wj - nm * uj)
            v += lever * rates[j]
            a += lever * acc[j] - L[j] * (al * uj + nm * wj) * rates[j] ** 2
        total += mass[i] * float(v @ a) + inertia[i] * rates[i] * acc[i] - mass[i] * float(np.asarray(gravity) @ v)
    return total


def forward_accelerations(lengths, theta, rates, mass, com, inertia, gravity, torques_at_joints, alpha=10.0):
    """Link-angle accelerations `(n,)` (base 0) of the closed chain under joint torques
    `torques_at_joints (n,)` (one per joint, 0 without a motor) and gravity: every moving link's
    free-body equations with the pin forces as unknowns, plus the closure's acceleration row with
    Baumgarte's stabilisation (`alpha`) of the closure's velocity and position errors."""
    L = np.asarray(lengths, dtype=float)
    n = len(L)
    u = [np.array([math.cos(t), math.sin(t)]) for t in theta]
    w = [np.array([-x[1], x[0]]) for x in u]
    p = [np.zeros(2)]
    for i in range(n):
        p.append(p[-1] + L[i] * u[i])
    m_free = n - 1  # unknown accelerations of links 1 .. n-1, then F_1 .. F_n
    size = m_free + 2 * n
    rows, rhs = [], []
    for i in range(1, n):
        al, nm = com[i]
        c = p[i] + L[i] * (al * u[i] + nm * w[i])
        lin = np.zeros((2, size))  # the centre of mass's acceleration: linear in the accelerations ...
        const = np.zeros(2)  # ... plus the rates' terms
        for j in range(1, i + 1):
            lever = L[j] * (w[j] if j < i else (al * w[i] - nm * u[i]))
            lin[:, j - 1] += lever
            const -= L[j] * (u[j] if j < i else (al * u[i] + nm * w[i])) * rates[j] ** 2
        fi, fo = m_free + 2 * (i - 1), m_free + 2 * i
        for axis in range(2):  # m a = F_i - F_{i+1} + m g
            row = mass[i] * lin[axis].copy()
            row[fi + axis] -= 1.0
            row[fo + axis] += 1.0
            rows.append(row)
            rhs.append(mass[i] * gravity[axis] - mass[i] * const[axis])
        row = np.zeros(size)  # I th_i'' = (p_i - c) x F_i - (p_{i+1} - c) x F_{i+1} + tau_i - tau_{i+1}
        row[i - 1] = inertia[i]
        for col, r, sign in ((fi, p[i] - c, -1.0), (fo, p[i + 1] - c, 1.0)):
            row[col] += sign * -r[1]
            row[col + 1] += sign * r[0]
        rows.append(row)
        rhs.append(torques_at_joints[i] - torques_at_joints[(i + 1) % n])
    closure = sum(L[j] * u[j] for j in range(n))
    velocity = sum(L[j] * w[j] * rates[j] for j in range(n))
    for axis in range(2):  # d2/dt2 of the closure = -2 alpha (its rate) - alpha^2 (itself)
        row = np.zeros(size)
        for j in range(1, n):
            row[j - 1] = L[j] * w[j][axis]
        rows.append(row)
        rhs.append(sum(L[j] * u[j][axis] * rates[j] ** 2 for j in range(n)) - 2 * alpha * velocity[axis]
                   - alpha * alpha * closure[axis])
    sol = np.linalg.solve(np.array(rows), np.array(rhs))
    return np.concatenate([[0.0], sol[:m_free]])
