"""Corridors through clutter: topologically distinct ways around the static obstacles
(docs/model.md P7), the seeds of the planner's corridor swarms.

A swarm started on the straight line start -> goal explores the paths near it; where the
line is blocked many times over, the side on which the best path passes each obstacle (its
homotopy class) lies far from every particle, and the swarm settles in a worse class. So
the planner also seeds swarms from corridors: shortest paths on a coarse visibility graph
(16-gons circumscribing the obstacles and regions inflated by the required clearance,
``visibility.visibility_graph``), one per homotopy class. Each next corridor is the
shortest path once the nodes of the ones found are made dearer (their edges' lengths times
``PENALTY``); it counts as new only where the loop it closes with every corridor found
encloses an obstacle (two paths are homotopic among point obstacles exactly where no
obstacle lies between them). A corridor is then shortened by string pulling (each vertex
joined to the farthest later one it sees), so that its bends are the swarm's free points.
"""

from __future__ import annotations

import numpy as np

from terramj.planning.visibility import graph_path, segment_clear, visibility_graph

__all__ = [
    "corridors",
    "densified",
    "encloses",
    "pull_string",
    "SIDES",
    "SLACK",
    "PENALTY",
]

#: Sides of the polygons of the coarse graph: a 16-gon's vertices lie 2 % outside its
#: circle (an octagon's 8 % or a 12-gon's 3.5 % closes gaps that shortest paths take).
SIDES = 16
#: Clearance (m) a corridor keeps beyond the required one (a polygon's edges touch its
#: circle: with none, a corridor grazes the constraint, and every step off it violates).
SLACK = 0.01
#: Factor on the length of every edge at a node of a corridor found, per corridor.
PENALTY = 2.0


def encloses(loop, points) -> np.ndarray:
    """(P,) mask: point i lies inside the closed polygon ``loop`` (M, 2) (even-odd rule, so
    a loop that crosses itself counts each lobe)."""
    loop, points = np.asarray(loop, float), np.asarray(points, float).reshape(-1, 2)
    a, b = loop, np.roll(loop, -1, axis=0)
    px, py = points[:, 0:1], points[:, 1:2]
    straddles = (a[None, :, 1] > py) != (b[None, :, 1] > py)
    with np.errstate(divide="ignore", invalid="ignore"):
        x = a[None, :, 0] + (py - a[None, :, 1]) * (b[None, :, 0] - a[None, :, 0]) / (
            b[None, :, 1] - a[None, :, 1]
        )
    crossings = np.sum(straddles & (px < x), axis=1)
    return crossings % 2 == 1


def pull_string(path, centers, radii) -> np.ndarray:
    """``path`` with every vertex it can skip left out: from each vertex kept, the next is
    the farthest later one that the segment reaches clear of every circle."""
    path = np.asarray(path, float)
    clear = segment_clear(path, path, centers, radii)
    kept, i = [0], 0
    while i < len(path) - 1:
        visible = np.nonzero(clear[i, i + 1 :])[0]
        i = i + 1 + (int(visible[-1]) if len(visible) else 0)
        kept.append(i)
    return path[kept]


def corridors(problem, count=3, tries=None) -> list[np.ndarray]:
    """Up to ``count`` corridors from ``problem.start`` to ``problem.goal`` (polylines (M, 2),
    m), shortest first, each in its own homotopy class among the static obstacles and
    regions of ``problem`` (a ``cost.PlanningProblem``), keeping its required clearance.
    ``tries``: shortest paths drawn (default 3 ``count``). Empty where the goal is walled
    off."""
    if count <= 0:
        return []
    centers = problem.static_centers
    radii = problem.static_radii + problem.required_clearance + SLACK
    nodes, graph = visibility_graph(
        problem.start, problem.goal, centers, radii, problem.bounds, SIDES
    )
    found = []
    for _ in range(3 * count if tries is None else tries):
        _, index = graph_path(graph)
        if index is None:
            break
        path = nodes[index]
        if all(encloses(np.vstack([path, old[::-1]]), centers).any() for old in found):
            found.append(path)
            if len(found) == count:
                break
        inner = index[1:-1]
        graph = graph.copy()
        graph[inner, :] *= PENALTY
        graph[:, inner] *= PENALTY
    return [pull_string(p, centers, radii) for p in found]


def densified(path, n):
    """``path`` (M, 2) with midpoints put into its longest segments until it has ``n``
    points (its own vertices kept: a corridor's bends stay where they are)."""
    path = np.asarray(path, dtype=np.float64)
    while len(path) < n:
        k = int(np.argmax(np.linalg.norm(np.diff(path, axis=0), axis=1)))
        path = np.insert(path, k + 1, 0.5 * (path[k] + path[k + 1]), axis=0)
    return path
