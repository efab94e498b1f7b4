"""Shortest path among static circular obstacles (the optimum the planners are measured by).

Each obstacle's circle, inflated by the required clearance, is replaced by the regular
``sides``-gon that circumscribes it; the visibility graph over the polygon vertices, the start
and the goal (an edge wherever a segment keeps clear of every inflated circle) is searched
with Dijkstra (scipy). With 64 sides the polygon overestimates an arc by at most 0.08 %.
"""

from __future__ import annotations

import numpy as np
from scipy.sparse import csgraph

__all__ = ["shortest_path", "visibility_graph", "graph_path", "segment_clear"]


def segment_clear(a, b, centers, radii, tol=1e-9):
    """(len(a), len(b)) mask: segment a_i -> b_j keeps clear of every circle."""
    d = b[None, :, :] - a[:, None, :]  # (A, B, 2)
    L2 = np.maximum(np.einsum("abk,abk->ab", d, d), 1e-300)
    clear = np.ones(L2.shape, dtype=bool)
    for c, r in zip(centers, radii):
        ac = c - a  # (A, 2)
        u = np.clip(np.einsum("ak,abk->ab", ac, d) / L2, 0.0, 1.0)
        q = a[:, None, :] + u[..., None] * d - c
        clear &= np.einsum("abk,abk->ab", q, q) >= (r - tol) ** 2
    return clear


def visibility_graph(start, goal, centers, radii, bounds=None, sides=64):
    """(nodes (N, 2), graph (N, N)) of the visibility graph among circles of ``radii`` m:
    nodes 0 and 1 are the start and the goal, the rest the vertices of the ``sides``-gons
    circumscribing the circles (those inside another circle or outside ``bounds`` left
    out); graph[i, j] the length of the segment i -> j where it keeps clear of every circle,
    else 0 (no edge)."""
    start, goal = np.asarray(start, float), np.asarray(goal, float)
    centers = np.asarray(centers, float).reshape(-1, 2)
    radii = np.asarray(radii, float).reshape(-1)
    ang = np.linspace(0.0, 2 * np.pi, sides, endpoint=False)
    ring = np.stack([np.cos(ang), np.sin(ang)], axis=1) / np.cos(np.pi / sides)
    verts = (centers[:, None, :] + radii[:, None, None] * ring[None]).reshape(-1, 2)
    if len(verts):
        inside = np.zeros(len(verts), dtype=bool)
        for c, r in zip(centers, radii):
            inside |= np.linalg.norm(verts - c, axis=1) < r - 1e-9
        if bounds is not None:
            b = np.asarray(bounds, float)
            inside |= np.any(verts < 0, axis=1) | np.any(verts > b, axis=1)
        verts = verts[~inside]
    nodes = np.vstack([start, goal, verts])
    clear = segment_clear(nodes, nodes, centers, radii)
    dist = np.linalg.norm(nodes[:, None] - nodes[None], axis=-1)
    graph = np.where(clear, dist, 0.0)
    np.fill_diagonal(graph, 0.0)
    return nodes, graph


def graph_path(graph):
    """(length, node indices (M,)) of the shortest path from node 0 to node 1 of ``graph``
    (Dijkstra), or (inf, None) where there is none."""
    lengths, pred = csgraph.dijkstra(graph, directed=False, indices=0, return_predecessors=True)
    if not np.isfinite(lengths[1]):
        return np.inf, None
    path, k = [1], 1
    while k != 0:
        k = pred[k]
        path.append(k)
    return float(lengths[1]), np.asarray(path[::-1])


def shortest_path(start, goal, centers, radii, clearance=0.0, bounds=None, sides=64):
    """(length, path (N, 2)) of the shortest path keeping ``clearance`` m from every circle.

    Returns (inf, None) if the goal cannot be reached.
    """
    radii = np.asarray(radii, float).reshape(-1) + clearance
    nodes, graph = visibility_graph(start, goal, centers, radii, bounds, sides)
    length, index = graph_path(graph)
    return length, (None if index is None else nodes[index])
