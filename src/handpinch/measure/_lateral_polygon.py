"""Lateral pinch between two fixed segments: the polygon of segment parameters that meet Algorithm
2's x and y conditions, the distances it reaches, and a point at a given distance.

For fixed thumb and index segments the x condition bounds ``s1`` and the y condition is a
half-plane in ``(s1, s2)``, so the feasible set is a convex polygon; the distance, the norm of an
affine map, is convex on it, so the distances reached form exactly ``[min, max]`` over the polygon
(a vertex gives the max; the 2x2 normal equations or an edge the min), and the distance grows
monotonically along the segment from the minimiser to the maximiser, which stays inside.

``polygon`` and ``enclosure`` are the definitions, in numpy; the search calls their compiled
twins, ``intervals`` and ``bounds`` (``_lateral_kernel``), which give the same bits about nine and
seven times faster.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Segs:
    """Segments ``p0 + s (p1 - p0)``, one per row, with what the screen reads."""

    p0: np.ndarray
    u: np.ndarray

    @property
    def p1(self) -> np.ndarray:
        return self.p0 + self.u

    def take(self, idx: np.ndarray) -> Segs:
        return Segs(self.p0[idx], self.u[idx])

    def screen(self) -> tuple[np.ndarray, ...]:
        """Midpoints, half lengths, x range, y range."""
        p1 = self.p1
        return ((self.p0 + p1) / 2, np.linalg.norm(self.u, axis=1) / 2,
                np.minimum(self.p0[:, 0], p1[:, 0]), np.maximum(self.p0[:, 0], p1[:, 0]),
                np.minimum(self.p0[:, 1], p1[:, 1]), np.maximum(self.p0[:, 1], p1[:, 1]))


def segs(pos: dict[str, np.ndarray], a: str, b: str) -> Segs:
    return Segs(pos[a], pos[b] - pos[a])


def dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.einsum("ij,ij->i", a, b)


def intervals(t: Segs, i: Segs, rho: float) -> tuple[np.ndarray, ...]:
    """``polygon``, compiled (``_lateral_kernel``, the same to the last bit); degenerate rows
    divide by zero harmlessly."""
    from ._lateral_kernel import polygon_kernel

    n = t.p0.shape[0]
    out = (np.zeros(n, dtype=bool), np.empty(n), np.empty(n), np.empty((n, 2)), np.empty((n, 2)))
    polygon_kernel(*_rows(t, i), float(rho), *out)
    return out


def _rows(t: Segs, i: Segs) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    c = np.ascontiguousarray
    return c(t.p0, dtype=float), c(t.u, dtype=float), c(i.p0, dtype=float), c(i.u, dtype=float)


def polygon(t: Segs, i: Segs, rho) -> tuple[np.ndarray, ...]:
    """Distances ``|p(s1) - q(s2)|`` reached on the lateral polygon, each condition relaxed by ``rho``.

    ``t`` is the thumb segment, ``i`` the index one (rows paired). Returns ``feasible`` (n,),
    ``lo``, ``hi`` (n,) and their points ``s_lo``, ``s_hi`` (n, 2); ``rho < 0`` shrinks the polygon.

    The polygon is the rectangle ``[a1, b1] x [0, 1]`` (x condition, ``s2`` range) cut by the y
    condition's half-plane ``alpha s1 + beta s2 >= gamma``: each rectangle side is clipped by the
    half-plane alone, the half-plane's line by the four sides; the distance is minimised on each
    piece (a quadratic in its parameter) and maximised at the pieces' ends.
    """
    c, u, w = t.p0 - i.p0, t.u, i.u
    a1, b1 = x_range(t, i, rho)
    n = len(c)
    alpha, beta, gamma = u[:, 1], -w[:, 1], -rho - c[:, 1]
    nrm = np.hypot(alpha, beta)
    with np.errstate(divide="ignore", invalid="ignore"):
        hx, hy = np.where(nrm > 0, alpha / nrm, 0.0), np.where(nrm > 0, beta / nrm, 0.0)
        hc = np.where(nrm > 0, gamma / nrm, 0.0)
    # The y condition's boundary meets the unit square only within sqrt(2) of the origin.
    near = (nrm > 0) & (np.abs(hc) <= 2.0)
    hc = np.where(near, hc, 0.0)
    wide = a1 <= b1
    zero, one = np.zeros(n), np.ones(n)
    o1, o2 = hc * hx, hc * hy
    # Per piece: its origin and direction in (s1, s2), its range [t0, t1] before the half-plane,
    # the half-plane as ``a t >= b`` along it, and whether it exists.
    pieces = [((a1, zero), (zero, one), zero, one, beta, gamma - alpha * a1, wide),
              ((b1, zero), (zero, one), zero, one, beta, gamma - alpha * b1, wide),
              ((zero, zero), (one, zero), a1, b1, alpha, gamma, None),
              ((zero, one), (one, zero), a1, b1, alpha, gamma - beta, None)]
    lo, hi = np.full(n, np.inf), np.full(n, -np.inf)
    lo_t, hi_t = np.zeros(n), np.zeros(n)
    lo_k, hi_k = np.full(n, -1, dtype=np.int8), np.full(n, -1, dtype=np.int8)
    feasible = np.zeros(n, dtype=bool)
    seen = []
    for k, ((p1, p2), (e1, e2), t0, t1_, a, b, ok) in enumerate(pieces):
        with np.errstate(divide="ignore", invalid="ignore"):
            r = b / a
        t0 = np.where(a > 0, np.maximum(t0, r), t0)
        t1_ = np.where(a < 0, np.minimum(t1_, r), t1_)
        good = (a != 0) | (b <= 0)
        ok = good & (t0 <= t1_) if ok is None else ok & good & (t0 <= t1_)
        seen.append(_piece(c, u, w, (p1, p2), (e1, e2), t0, t1_, ok, k, lo, hi, lo_t, hi_t, lo_k, hi_k))
        feasible |= ok
    # The half-plane's own line, clipped by the four sides.
    e1, e2 = -hy, hx
    t0, t1_ = np.full(n, -np.inf), np.full(n, np.inf)
    ok = near & wide
    for a, b in ((e1, a1 - o1), (-e1, o1 - b1), (e2, -o2), (-e2, o2 - 1.0)):
        with np.errstate(divide="ignore", invalid="ignore"):
            r = b / a
        t0 = np.where(a > 0, np.maximum(t0, r), t0)
        t1_ = np.where(a < 0, np.minimum(t1_, r), t1_)
        ok &= (a != 0) | (b <= 0)
    ok &= t0 <= t1_
    feasible |= ok
    seen.append(_piece(c, u, w, (o1, o2), (e1, e2), t0, t1_, ok, 4, lo, hi, lo_t, hi_t, lo_k, hi_k))
    s_lo, s_hi = _points(seen, lo_k, lo_t), _points(seen, hi_k, hi_t)
    # The unconstrained minimiser, when it lies inside the polygon.
    uu, ww, uw = dot(u, u), dot(w, w), dot(u, w)
    det = uu * ww - uw * uw
    with np.errstate(divide="ignore", invalid="ignore"):
        cu, cw = dot(c, u), dot(c, w)
        s1 = (-cu * ww + cw * uw) / det
        s2 = (cw * uu - cu * uw) / det
    inner = (det > 1e-12 * uu * ww) & (s1 >= a1) & (s1 <= b1) & (s2 >= 0) & (s2 <= 1)
    inner &= alpha * s1 + beta * s2 >= gamma
    f = np.linalg.norm(c + np.where(inner, s1, 0)[:, None] * u - np.where(inner, s2, 0)[:, None] * w, axis=1)
    better = inner & (f < lo)
    lo = np.where(better, f, lo)
    s_lo = np.where(better[:, None], np.stack([s1, s2], axis=1), s_lo)
    return feasible, lo, hi, s_lo, s_hi


def _piece(c, u, w, origin, step, t0, t1_, ok, k, lo, hi, lo_t, hi_t, lo_k, hi_k):
    """Fold one piece ``origin + t step``, ``t`` in ``[t0, t1_]`` where ``ok``, into the running
    ``lo`` / ``hi`` (in place), recording the piece ``k`` and parameter of each; returns the piece."""
    (o1, o2), (e1, e2) = origin, step
    m = c + o1[:, None] * u - o2[:, None] * w
    nv = e1[:, None] * u - e2[:, None] * w
    nn, mn = dot(nv, nv), dot(m, nv)
    with np.errstate(divide="ignore", invalid="ignore"):
        tm = np.where(nn > 0, -mn / nn, t0)
    for tt, is_min in ((t0, False), (t1_, False), (np.clip(tm, t0, t1_), True)):
        tt = np.where(ok, tt, 0.0)
        f = np.linalg.norm(m + tt[:, None] * nv, axis=1)
        better_lo = ok & (f < lo)
        lo[better_lo], lo_t[better_lo], lo_k[better_lo] = f[better_lo], tt[better_lo], k
        if not is_min:
            better_hi = ok & (f > hi)
            hi[better_hi], hi_t[better_hi], hi_k[better_hi] = f[better_hi], tt[better_hi], k
    return origin, step


def _points(pieces, which: np.ndarray, tt: np.ndarray) -> np.ndarray:
    """``(s1, s2)`` at parameter ``tt`` of piece ``which`` (rows)."""
    s = np.zeros((tt.size, 2))
    for k, ((o1, o2), (e1, e2)) in enumerate(pieces):
        sel = which == k
        s[sel, 0], s[sel, 1] = (o1 + tt * e1)[sel], (o2 + tt * e2)[sel]
    return s


def x_range(t: Segs, i: Segs, rho) -> tuple[np.ndarray, np.ndarray]:
    """The ``s1`` range ``[a1, b1]`` of ``[0, 1]`` meeting the x condition relaxed by ``rho``."""
    q1x = i.p0[:, 0] + i.u[:, 0]
    x_lo, x_hi = np.minimum(i.p0[:, 0], q1x) - rho, np.maximum(i.p0[:, 0], q1x) + rho
    ux = t.u[:, 0]
    with np.errstate(divide="ignore", invalid="ignore"):
        t1, t2 = (x_lo - t.p0[:, 0]) / ux, (x_hi - t.p0[:, 0]) / ux
    inside = (x_lo <= t.p0[:, 0]) & (t.p0[:, 0] <= x_hi)
    a1 = np.where(ux > 0, t1, np.where(ux < 0, t2, np.where(inside, 0.0, 1.0)))
    b1 = np.where(ux > 0, t2, np.where(ux < 0, t1, np.where(inside, 1.0, 0.0)))
    return np.maximum(a1, 0.0), np.minimum(b1, 1.0)


def slab_empty(i: Segs, shrink: float) -> np.ndarray:
    """Rows whose index segment is too thin in x for ``prove``: its x range shrunk by ``shrink``
    on each side is empty with ``shrink`` to spare, so ``x_range(., i, -shrink)`` gives
    ``a1 > b1`` and no thumb segment meets the x condition (rounding is far below ``shrink``)."""
    q1x = i.p0[:, 0] + i.u[:, 0]
    return np.maximum(i.p0[:, 0], q1x) - np.minimum(i.p0[:, 0], q1x) < shrink


def bounds(t: Segs, i: Segs, rho: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``enclosure``, compiled (``_lateral_kernel``, the same to the last bit)."""
    from ._lateral_kernel import bounds_kernel

    n = t.p0.shape[0]
    out = (np.zeros(n, dtype=bool), np.empty(n), np.empty(n))
    bounds_kernel(*_rows(t, i), float(rho), *out)
    return out


def enclosure(t: Segs, i: Segs, rho) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Cheap enclosure of ``polygon``: the x condition's ``s1`` range, y at the best corner,
    bounding spheres below and the farthest corner above."""
    a1, b1 = x_range(t, i, rho)
    c = t.p0 - i.p0
    alpha, beta = t.u[:, 1], -i.u[:, 1]
    y_best = np.maximum(alpha * a1, alpha * b1) + np.maximum(beta, 0.0) + rho + c[:, 1]
    feasible = (a1 <= b1) & (y_best >= 0)
    pa, pb = t.p0 + a1[:, None] * t.u, t.p0 + b1[:, None] * t.u
    q1 = i.p0 + i.u
    hi = np.maximum(np.maximum(norm(pa - i.p0), norm(pa - q1)), np.maximum(norm(pb - i.p0), norm(pb - q1)))
    lo = norm((pa + pb - i.p0 - q1) / 2) - norm(pb - pa) / 2 - norm(i.u) / 2
    # The gap between the bounding boxes is a lower bound too, and the sharper one near contact.
    gap = np.maximum(np.minimum(pa, pb) - np.maximum(i.p0, q1), np.minimum(i.p0, q1) - np.maximum(pa, pb))
    return feasible, np.maximum(lo, norm(np.maximum(gap, 0.0))), hi


def norm(v: np.ndarray) -> np.ndarray:
    return np.sqrt(np.einsum("ij,ij->i", v, v))


def point(t: Segs, i: Segs, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    return t.p0 + s[:, :1] * t.u, i.p0 + s[:, 1:] * i.u


def bisect(t: Segs, i: Segs, s_lo: np.ndarray, s_hi: np.ndarray, d: np.ndarray) -> np.ndarray:
    """A point of the segment ``s_lo -> s_hi`` at distance ``d`` (its nearer end if none is).

    Along the segment the difference of the two points is affine in its parameter, so the
    squared distance is a quadratic and the crossing is its root, in closed form; the distance
    grows monotonically from ``s_lo`` (the polygon's nearest point) to ``s_hi``, so the root is
    unique. Rows where rounding leaves the root off by more than a relative 1e-12 are halved
    to it instead.
    """
    p0, q0 = point(t, i, s_lo)
    p1, q1 = point(t, i, s_hi)
    base, slope = p0 - q0, (p1 - q1) - (p0 - q0)
    aa, bb, cc = dot(slope, slope), dot(base, slope), dot(base, base) - d * d
    with np.errstate(divide="ignore", invalid="ignore"):
        root = (-bb + np.sqrt(np.maximum(bb * bb - aa * cc, 0.0))) / aa
    root = np.clip(np.where(np.isfinite(root), root, 0.0), 0.0, 1.0)
    s = np.clip(s_lo + root[:, None] * (s_hi - s_lo), 0.0, 1.0)
    p, q = point(t, i, s)
    miss = np.abs(norm(p - q) - d) > 1e-12 * (1.0 + d)
    if miss.any():
        m = np.flatnonzero(miss)
        s[m] = _halve(t.take(m), i.take(m), s_lo[m], s_hi[m], d[m])
    return s


def _halve(t: Segs, i: Segs, s_lo: np.ndarray, s_hi: np.ndarray, d: np.ndarray) -> np.ndarray:
    """``bisect`` by 64 halvings."""
    a, b = np.zeros(len(d)), np.ones(len(d))
    for _ in range(64):
        mid = (a + b) / 2
        p, q = point(t, i, s_lo + mid[:, None] * (s_hi - s_lo))
        below = np.linalg.norm(p - q, axis=1) < d
        a, b = np.where(below, mid, a), np.where(below, b, mid)
    # The polygon's corners may sit a rounding error outside the unit square.
    return np.clip(s_lo + ((a + b) / 2)[:, None] * (s_hi - s_lo), 0.0, 1.0)


def lateral_holds(p_jt, p_et, a, b, s1, s2, d, tol) -> np.ndarray:
    """Algorithm 2's conditions, distance within ``tol``, at segment parameters ``s1, s2`` (rows)."""
    p_lat = p_jt + np.asarray(s1)[..., None] * (p_et - p_jt)
    p_lai = a + np.asarray(s2)[..., None] * (b - a)
    dist = np.linalg.norm(p_lat - p_lai, axis=-1)
    x = p_lat[..., 0]
    return ((np.abs(dist - d) <= tol) & (p_lat[..., 1] >= p_lai[..., 1])
            & (np.minimum(a[..., 0], b[..., 0]) <= x) & (x <= np.maximum(a[..., 0], b[..., 0])))


def prove(t: Segs, i: Segs, d: np.ndarray, tol: float, shrink: float) -> tuple[np.ndarray, np.ndarray]:
    """Rows where ``d`` is reached exactly on the (shrunk) polygon, and the point ``(s1, s2)``."""
    feasible, lo, hi, s_lo, s_hi = intervals(t, i, -shrink)
    ok = feasible & (lo - tol <= d) & (d <= hi + tol)
    s = bisect(t, i, s_lo, s_hi, d)
    ok &= lateral_holds(t.p0, t.p1, i.p0, i.p1, s[:, 0], s[:, 1], d, tol)
    return ok, s


def violation(t: Segs, i: Segs, s: np.ndarray) -> np.ndarray:
    """How far the points at ``s`` are from meeting the y and x conditions (model units)."""
    p, q = point(t, i, s)
    q1x = i.p0[:, 0] + i.u[:, 0]
    return (np.maximum(q[:, 1] - p[:, 1], 0.0) + np.maximum(np.minimum(i.p0[:, 0], q1x) - p[:, 0], 0.0)
            + np.maximum(p[:, 0] - np.maximum(i.p0[:, 0], q1x), 0.0))
