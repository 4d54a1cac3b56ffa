"""Per-mesh indexes that make distances to fine convex meshes cost about what coarse ones do.

A :class:`MeshIndex` is built once per :class:`~.shapes.ConvexMesh` (kept by
:func:`mesh_index`) and holds:

* the unique edges, the outward unit face normals, and each face's three edge ids;
* a k-d tree of the face centroids with each face's circumradius about its centroid, so that
  :meth:`MeshIndex.local_features` finds every face (and its edges and vertices) within a
  distance of a point in O(log F + k), not O(F);
* the vertex adjacency (CSR), so that :meth:`MeshIndex.support` finds the support vertex by
  hill climbing (exact on a convex polytope: a vertex no neighbour of which is farther along
  ``u`` is a global maximiser) in O(sqrt V) steps from a good start, compiled with numba.
"""

from __future__ import annotations

import numpy as np
from ..jit import njit  # numba's, one specialisation per kernel (softrigid.jit)

_STARTS = 64
"""Vertices spread over the mesh (farthest-point order) among which the climb starts."""
_CAGE = 16
"""The first of them, added to local features (see :meth:`MeshIndex.local_features`)."""


@njit(cache=True)
def _climb(v, indptr, indices, starts, u0, u1, u2):
    """Index of a vertex of ``v`` farthest along ``u``: the best start, then steepest ascent."""
    best = starts[0]
    top = v[best, 0] * u0 + v[best, 1] * u1 + v[best, 2] * u2
    for k in range(1, starts.shape[0]):
        i = starts[k]
        p = v[i, 0] * u0 + v[i, 1] * u1 + v[i, 2] * u2
        if p > top:
            top, best = p, i
    moved = True
    while moved:
        moved = False
        nxt = best
        for k in range(indptr[best], indptr[best + 1]):
            j = indices[k]
            p = v[j, 0] * u0 + v[j, 1] * u1 + v[j, 2] * u2
            if p > top:
                top, nxt = p, j
                moved = True
        best = nxt
    return best, top


@njit(cache=True)
def _ties(v, indptr, indices, first, u0, u1, u2, floor):
    """The vertices connected to ``first`` through vertices at or above ``floor`` along ``u`` (a face or edge)."""
    seen = np.zeros(v.shape[0], dtype=np.bool_)
    stack = np.empty(v.shape[0], dtype=np.int64)
    out = np.empty(v.shape[0], dtype=np.int64)
    n_out, top = 0, 0
    stack[0] = first
    seen[first] = True
    top = 1
    while top > 0:
        top -= 1
        i = stack[top]
        out[n_out] = i
        n_out += 1
        for k in range(indptr[i], indptr[i + 1]):
            j = indices[k]
            if not seen[j]:
                seen[j] = True
                if v[j, 0] * u0 + v[j, 1] * u1 + v[j, 2] * u2 >= floor:
                    stack[top] = j
                    top += 1
    return out[:n_out]


class MeshIndex:
    """Features, adjacency and a face locator of one convex mesh (its own frame)."""

    def __init__(self, vertices: np.ndarray, faces: np.ndarray):
        from scipy.spatial import cKDTree

        v, f = vertices, faces
        e_all = np.sort(np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]]), axis=1)
        edges, inverse = np.unique(e_all, axis=0, return_inverse=True)
        self.vertices = v
        self.faces = f
        self.edges = edges
        self.face_edges = inverse.reshape(3, -1).T.copy()  # (F, 3) edge ids of each face
        normals = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
        self.normals = normals / np.linalg.norm(normals, axis=1)[:, None]
        centres = v[f].mean(axis=1)
        self.face_radius = np.linalg.norm(v[f] - centres[:, None, :], axis=2).max(axis=1)
        self.max_face_radius = float(self.face_radius.max())
        self.tree = cKDTree(centres)
        # vertex adjacency (CSR) from the edges
        both = np.concatenate([edges, edges[:, ::-1]])
        order = np.lexsort((both[:, 1], both[:, 0]))
        both = both[order]
        self.indptr = np.searchsorted(both[:, 0], np.arange(len(v) + 1)).astype(np.int64)
        self.indices = both[:, 1].astype(np.int64).copy()
        used = np.unique(f)  # vertices on no face (inside the hull) are never a support vertex
        self.starts = used[_spread(v[used], min(_STARTS, len(used)))]
        self.extent = float(np.ptp(v, axis=0).max())
        lengths = np.linalg.norm(v[edges[:, 0]] - v[edges[:, 1]], axis=1)
        self.facet_width = float(np.median(lengths[self.face_edges].min(axis=1)))  # m: a face's shortest edge, median
        for a in (self.edges, self.face_edges, self.normals, self.face_radius, self.indptr, self.indices, self.starts):
            a.setflags(write=False)

    def support(self, u: np.ndarray) -> tuple[int, float]:
        """``(index, u . v[index])`` of a vertex farthest along ``u`` (3,), mesh frame."""
        i, top = _climb(self.vertices, self.indptr, self.indices, self.starts, float(u[0]), float(u[1]), float(u[2]))
        return int(i), float(top)

    def support_set(self, u: np.ndarray, tol: float) -> np.ndarray:
        """The vertices within ``tol`` of the farthest along ``u``: the support face, edge or vertex."""
        i, top = self.support(u)
        return _ties(self.vertices, self.indptr, self.indices, i, float(u[0]), float(u[1]), float(u[2]), top - tol)

    def local_features(self, points: np.ndarray, reach: float, cage: bool = False):
        """Faces with a point within ``reach`` of one of ``points`` (K, 3), mesh frame, and their edges and vertices.

        Returns ``(vertex ids, edges as pairs of positions in the vertex ids, face ids)``, or
        ``None`` if no face is that near: every face, edge and vertex within ``reach`` of a
        point is in them (every edge and vertex belongs to a face, and a face is within
        ``reach`` only if its centroid is within ``reach`` plus its circumradius). With
        ``cage``, the vertex ids also hold the climb's spread vertices (on no edge), which
        keep a support taken over the ids from falling far short of the mesh's along any
        direction.
        """
        points = np.atleast_2d(points)
        found = self.tree.query_ball_point(points, reach + self.max_face_radius)
        cand = np.unique(np.concatenate([np.asarray(c, dtype=np.int64) for c in found]))
        if len(cand) == 0:
            return None
        d = np.min(np.linalg.norm(self.tree.data[cand][:, None, :] - points[None, :, :], axis=2), axis=1)
        faces = cand[d <= reach + self.face_radius[cand]]
        if len(faces) == 0:
            return None
        verts = np.unique(self.faces[faces]) if not cage else np.unique(np.concatenate([self.faces[faces].ravel(),
                                                                                        self.starts[:_CAGE]]))
        edge_ids = np.unique(self.face_edges[faces])
        local = np.searchsorted(verts, self.edges[edge_ids])
        return verts, local, faces


def _spread(v: np.ndarray, k: int) -> np.ndarray:
    """``k`` vertex indices in farthest-point order (a deterministic spread over the mesh)."""
    chosen = [int(np.argmax(np.linalg.norm(v - v.mean(axis=0), axis=1)))]
    d = np.linalg.norm(v - v[chosen[0]], axis=1)
    for _ in range(k - 1):
        i = int(np.argmax(d))
        chosen.append(i)
        d = np.minimum(d, np.linalg.norm(v - v[i], axis=1))
    return np.array(chosen, dtype=np.int64)


def mesh_index(mesh) -> MeshIndex:
    """The :class:`MeshIndex` of a :class:`~.shapes.ConvexMesh`, built on first use and kept on the mesh."""
    index = mesh.__dict__.get("_index")
    if index is None:
        index = MeshIndex(mesh.vertices, mesh.faces)
        mesh.__dict__["_index"] = index  # a cache beside the frozen fields (dropped when pickled)
    return index


__all__ = ["MeshIndex", "mesh_index"]
