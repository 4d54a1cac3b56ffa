"""Exact signed distance between a polytope (box, convex mesh, segment) and a cylinder.

GJK/EPA converge only linearly on curved shapes, and near contact (|gap| < 1e-6 m) coal's
box-cylinder distances are off by up to 1e-7 m whatever its tolerances. This module
makes them exact, from the support-function form of the signed distance of two convex
bodies, valid apart and overlapping alike:

    sd(A, B) = max over unit n of  f(n) = -h_A(n) - h_B(-n),

(``h`` the support functions; the maximiser is the contact normal from A to B). Every
``f(n)`` is a lower bound of ``sd``, so the maximum of ``f`` over a finite candidate set
that contains the maximiser is exact, and extra candidates are harmless. The maximiser is
a critical normal of one pair of features (a polytope face, edge or vertex against the
cylinder's end discs, side or rims); the candidates are all of them, in closed form
except edge-rim pairs, whose critical points are the roots of a trigonometric
polynomial of degree 2 (a quartic, solved as a companion eigenproblem and polished by
Newton's method).
"""

from __future__ import annotations

import numpy as np


def _unit_rows(v: np.ndarray, eps: float) -> np.ndarray:
    n = np.linalg.norm(v, axis=-1)
    keep = n > eps
    return v[keep] / n[keep, None]


def _edge_rim_angles(p0: np.ndarray, e: np.ndarray, radius: float, z: float) -> np.ndarray:
    """Critical angles of the distance between the rim circle (radius, height z) and the lines ``p0 + t e``.

    ``p0`` and ``e`` (K, 3), ``e`` unit. Returns (K, 6) angles (some spurious: harmless).
    """
    w0 = np.array([0.0, 0.0, z]) - p0
    w0e = np.einsum("ij,ij->i", w0, e)
    ue, ve = e[:, 0], e[:, 1]
    a = 2.0 * radius * (w0[:, 0] - w0e * ue)
    b = 2.0 * radius * (w0[:, 1] - w0e * ve)
    c = -0.5 * radius**2 * (ue * ue - ve * ve)
    s = -(radius**2) * ue * ve
    # D'(t) = -a sin t + b cos t - 2c sin 2t + 2s cos 2t = 0; with x = exp(i t), times 2 x^2:
    # (2s + 2ic) x^4 + (b + ia) x^3 + (b - ia) x + (2s - 2ic) = 0
    lead = 2.0 * s + 2.0j * c
    scale = np.maximum(np.abs(lead), 1e-300)
    usable = np.abs(lead) > 1e-9 * (np.abs(a) + np.abs(b) + np.abs(lead))
    k = len(p0)
    comp = np.zeros((k, 4, 4), dtype=complex)
    comp[:, 1, 0] = comp[:, 2, 1] = comp[:, 3, 2] = 1.0
    coeffs = np.stack([b + 1j * a, np.zeros(k), b - 1j * a, 2.0 * s - 2.0j * c], axis=1) / np.where(usable, lead, scale)[:, None]
    comp[:, 0, :] = -coeffs
    comp[~usable] = np.diag(np.ones(3), -1)  # placeholder; their angles come from the first-order terms
    roots = np.linalg.eigvals(comp)
    t = np.angle(roots)
    t[~usable] = 0.0
    first = np.arctan2(b, a)  # roots of -a sin t + b cos t (exact when c = s = 0)
    t = np.concatenate([t, first[:, None], first[:, None] + np.pi], axis=1)
    aa, bb, cc, ss = a[:, None], b[:, None], c[:, None], s[:, None]
    for _ in range(4):  # Newton on D'(t)
        d1 = -aa * np.sin(t) + bb * np.cos(t) - 2 * cc * np.sin(2 * t) + 2 * ss * np.cos(2 * t)
        d2 = -aa * np.cos(t) - bb * np.sin(t) - 4 * cc * np.cos(2 * t) - 4 * ss * np.sin(2 * t)
        step = np.where(np.abs(d2) > 1e-300, d1 / np.where(d2 == 0.0, 1.0, d2), 0.0)
        t = t - np.clip(step, -0.5, 0.5)
    return t


def _segment_point_distance(p0: np.ndarray, p1: np.ndarray, q: np.ndarray) -> np.ndarray:
    d = p1 - p0
    t = np.clip(np.einsum("ij,ij->i", q - p0, d) / np.einsum("ij,ij->i", d, d), 0.0, 1.0)
    return np.linalg.norm(p0 + t[:, None] * d - q, axis=1)


def polytope_cylinder(vertices: np.ndarray, edges: np.ndarray, face_normals: np.ndarray,
                      radius: float, half_length: float, hint: np.ndarray | None = None,
                      near_a: np.ndarray | None = None, near_b: np.ndarray | None = None, reach: float = np.inf):
    """Signed distance from a polytope A to the cylinder B, both in B's frame (axis z, centred).

    ``vertices`` (V, 3), ``edges`` (E, 2) vertex indices, ``face_normals`` (F, 3) (may be
    empty for a segment); ``hint`` an approximate normal. Edge-rim pairs (the costly
    candidates) are limited to the edges within ``reach`` of ``near_a`` and the rims within
    ``reach`` of ``near_b`` (approximate witness points on A and B). Returns ``(gap, normal)``,
    the normal from A to B.
    """
    v = vertices
    size = max(float(np.ptp(v, axis=0).max()), radius, half_length)
    eps = 1e-12 * size
    r, h = radius, half_length
    cands = [face_normals, np.array([[0.0, 0.0, 1.0]])]
    if hint is not None:
        cands.append(np.asarray(hint, dtype=float)[None, :])
    if len(edges):
        p0 = v[edges[:, 0]]
        d = v[edges[:, 1]] - p0
        e = d / np.linalg.norm(d, axis=1)[:, None]
        cands.append(_unit_rows(np.cross(e, [0.0, 0.0, 1.0]), 1e-12))
    rho = np.hypot(v[:, 0], v[:, 1])
    off_axis = rho > eps
    radial = np.zeros_like(v)
    radial[off_axis, :2] = v[off_axis, :2] / rho[off_axis, None]
    cands.append(radial[off_axis])
    if len(edges) and near_a is not None and np.isfinite(reach):
        close = _segment_point_distance(v[edges[:, 0]], v[edges[:, 1]], near_a) <= reach
        p0, e = p0[close], e[close]
    for z in (h, -h):
        for sign in (1.0, -1.0):  # nearest and farthest rim point of each vertex
            q = sign * r * radial[off_axis]
            q[:, 2] = z
            cands.append(_unit_rows(q - v[off_axis], eps))
        if near_b is not None and (abs(near_b[2] - z) > reach or np.hypot(near_b[0], near_b[1]) < r - reach):
            continue
        if len(edges) and len(p0):
            t = _edge_rim_angles(p0, e, r, z)  # (E, 6)
            circle = np.stack([r * np.cos(t), r * np.sin(t), np.full_like(t, z)], axis=-1)  # (E, 6, 3)
            along = np.einsum("ekj,ej->ek", circle - p0[:, None, :], e)
            line = p0[:, None, :] + along[..., None] * e[:, None, :]
            # the common normal: e x tangent (well conditioned near contact, where circle - line
            # is tiny), or circle - line where the edge is tangent to the rim
            tangent = np.stack([-np.sin(t), np.cos(t), np.zeros_like(t)], axis=-1)
            common = np.cross(e[:, None, :], tangent)
            apart = circle - line
            skew = np.linalg.norm(common, axis=-1) > 1e-6
            cands.append(_unit_rows(np.where(skew[..., None], common, apart).reshape(-1, 3), eps))
    n = np.concatenate([c for c in cands if len(c)], axis=0)
    n = np.concatenate([n, -n], axis=0)
    h_a = (n @ v.T).max(axis=1)
    h_b = r * np.hypot(n[:, 0], n[:, 1]) + h * np.abs(n[:, 2])
    f = -h_a - h_b
    i = int(np.argmax(f))
    return float(f[i]), n[i]


def cylinder_support(direction: np.ndarray, radius: float, half_length: float, tol: float):
    """The cylinder's unique support point along ``direction`` (its frame), or ``None`` if it is not unique."""
    rho = float(np.hypot(direction[0], direction[1]))
    if rho <= tol or abs(direction[2]) <= tol:
        return None
    return np.array([radius * direction[0] / rho, radius * direction[1] / rho, np.copysign(half_length, direction[2])])


def polytope_support(vertices: np.ndarray, direction: np.ndarray, tol: float):
    """The polytope's unique support vertex along ``direction``, or ``None`` if it is not unique."""
    proj = vertices @ direction
    top = proj.max()
    near = np.flatnonzero(proj >= top - tol)
    return vertices[near[0]] if len(near) == 1 else None
