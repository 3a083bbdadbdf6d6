"""Formation generators: triangulated grids and Delaunay formations in 2-D and 3-D.

Each generator is deterministic given its seed. The layout functions return
plain arrays (leaders first, for benchmarks at n = 100,000 without a spec);
:func:`generate_spec` wraps a layout into a spec dict with the paper's
default dynamics (24), bound ``1/(t+1)``, gains ``a = 10, b = 2`` and
follower initial positions = targets + a seeded Gaussian perturbation;
:func:`spec_to_yaml` writes it with one robot per line.

Two leaders are chosen, half the formation's width apart (see
:func:`_leaders_first`).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
import yaml
from scipy.spatial import Delaunay

from bearingcert.types import FloatArray, IntArray

__all__ = [
    "KINDS",
    "Layout",
    "grid_layout",
    "delaunay_layout",
    "make_layout",
    "layout_to_graph",
    "generate_spec",
    "generate_graph",
    "spec_to_yaml",
]

#: The generator kinds.
KINDS = ("grid", "delaunay")
GeneratorKind = Literal["grid", "delaunay"]


@dataclass(frozen=True)
class Layout:
    """A generated formation as arrays, leaders first.

    Attributes
    ----------
    kind : str
        ``"grid"`` or ``"delaunay"``.
    positions : ndarray, shape (n, p)
        Target positions; robots ``0 .. n_leaders-1`` are the leaders.
    edges : ndarray, shape (m, 2)
        Edges as index pairs ``(i, j)`` with ``i < j``.
    n_leaders : int
        Number of leaders (2).
    seed : int
        The seed used.
    """

    kind: str
    positions: FloatArray
    edges: IntArray
    n_leaders: int
    seed: int

    @property
    def n(self) -> int:
        """Number of robots."""
        return int(self.positions.shape[0])

    @property
    def m(self) -> int:
        """Number of edges."""
        return int(self.edges.shape[0])

    @property
    def dimension(self) -> int:
        """The dimension p."""
        return int(self.positions.shape[1])


def _check(n: int, dimension: int) -> None:
    if dimension not in (2, 3):
        raise ValueError(f"dimension must be 2 or 3, got {dimension}")
    if n < dimension + 1:
        raise ValueError(f"n must be at least {dimension + 1} for dimension {dimension}, got {n}")


def _leaders_first(positions: FloatArray, edges: IntArray) -> tuple[FloatArray, IntArray]:
    """Reorder so the two leaders come first.

    The leaders are the robots nearest to the points a quarter of the
    formation's width left and right of its centroid (along the widest axis):
    far-apart leaders fix the scale well, so ``lambda_min(B_ff)`` decays like
    ``1/n`` rather than ``1/n^2`` as with two adjacent leaders.
    """
    n = positions.shape[0]
    c = positions.mean(axis=0)
    width = positions.max(axis=0) - positions.min(axis=0)
    axis = int(np.argmax(width))
    shift = np.zeros(positions.shape[1])
    shift[axis] = 0.25 * width[axis]
    first = int(np.argmin(np.linalg.norm(positions - (c - shift), axis=1)))
    dist = np.linalg.norm(positions - (c + shift), axis=1)
    dist[first] = np.inf
    second = int(np.argmin(dist))
    rest = np.setdiff1d(np.arange(n), [first, second])
    order = np.concatenate([[first, second], rest])
    new = np.empty(n, dtype=np.int64)
    new[order] = np.arange(n)
    e = np.sort(new[edges], axis=1)
    e = e[np.lexsort((e[:, 1], e[:, 0]))]
    return positions[order], e


def grid_layout(n: int, dimension: int = 2, *, spacing: float = 1.0, seed: int = 0) -> Layout:
    """A triangulated grid: the first ``n`` points of a ``k^p`` lattice, Kuhn triangulation.

    Edges join lattice points ``v`` and ``v + s`` for every nonzero 0/1 offset
    ``s`` (``(1,0), (0,1), (1,1)`` in 2-D, seven offsets in 3-D), which
    triangulates every cell (so about ``3 n`` edges in 2-D and ``7 n`` in 3-D).

    Parameters
    ----------
    n : int
        Number of robots.
    dimension : int
        2 or 3.
    spacing : float
        Lattice spacing.
    seed : int
        Recorded only (the grid is deterministic).

    Returns
    -------
    Layout

    Examples
    --------
    >>> g = grid_layout(9)
    >>> g.n, g.m, g.n_leaders
    (9, 16, 2)
    """
    _check(n, dimension)
    p = dimension
    k = math.ceil(round(n ** (1.0 / p), 9))
    while k**p < n:
        k += 1
    idx = np.arange(n)
    coords = np.stack([(idx // k**a) % k for a in range(p)], axis=1)
    lookup = np.full((k + 1,) * p, -1, dtype=np.int64)
    lookup[tuple(coords.T)] = idx
    offsets = [np.array(s) for s in np.ndindex(*(2,) * p) if any(s)]
    parts = []
    for s in offsets:
        nb = coords + s
        inside = np.all(nb < k, axis=1)
        j = np.full(n, -1, dtype=np.int64)
        j[inside] = lookup[tuple(nb[inside].T)]
        ok = j >= 0
        parts.append(np.stack([idx[ok], j[ok]], axis=1))
    edges = np.concatenate(parts)
    pos, e = _leaders_first(coords.astype(float) * spacing, edges)
    return Layout("grid", pos, e, 2, seed)


def delaunay_layout(n: int, dimension: int = 2, *, seed: int = 0, spacing: float = 1.0) -> Layout:
    """A Delaunay formation: ``n`` uniform random points (unit density) and their Delaunay graph.

    Points are rounded to 6 decimals (so they are exact decimals in a spec) and
    sorted in strips for locality; in 2-D the graph has about ``3 n`` edges.

    Parameters
    ----------
    n : int
        Number of robots.
    dimension : int
        2 or 3.
    seed : int
        Seed of :func:`numpy.random.default_rng`.
    spacing : float
        Mean spacing (the side of the box is ``spacing n^(1/p)``).

    Returns
    -------
    Layout

    Examples
    --------
    >>> d = delaunay_layout(200, seed=1)
    >>> d.n, 2.5 * d.n < d.m < 3 * d.n
    (200, True)
    """
    _check(n, dimension)
    p = dimension
    rng = np.random.default_rng(seed)
    side = spacing * n ** (1.0 / p)
    pts = np.round(rng.uniform(0.0, side, size=(n, p)), 6)
    strip = np.floor(pts[:, 1] / (4 * spacing))
    pts = pts[np.lexsort((pts[:, 0], strip))] if p == 2 else pts[
        np.lexsort((pts[:, 0], np.floor(pts[:, 1] / (4 * spacing)), np.floor(pts[:, 2] / (4 * spacing))))]
    tri = Delaunay(pts)
    simp = tri.simplices
    pairs = np.concatenate([simp[:, [a, b]] for a in range(p + 1) for b in range(a + 1, p + 1)])
    pairs = np.unique(np.sort(pairs, axis=1), axis=0)
    pos, e = _leaders_first(pts, pairs)
    return Layout("delaunay", pos, e, 2, seed)


def make_layout(kind: GeneratorKind, n: int, dimension: int = 2, *, seed: int = 0) -> Layout:
    """Build a layout of the given kind.

    Parameters
    ----------
    kind : {'grid', 'delaunay'}
        Generator.
    n : int
        Number of robots.
    dimension : int
        2 or 3.
    seed : int
        Seed.

    Returns
    -------
    Layout

    Examples
    --------
    >>> make_layout("grid", 27, 3).m
    98
    """
    if kind == "grid":
        return grid_layout(n, dimension, seed=seed)
    if kind == "delaunay":
        return delaunay_layout(n, dimension, seed=seed)
    raise ValueError(f"unknown generator {kind!r} (use {', '.join(KINDS)})")


def layout_to_graph(layout: Layout) -> tuple[Any, dict[int, tuple[float, ...]], list[int]]:
    """Return ``(networkx.Graph, positions, leaders)`` with nodes ``1 .. n`` (spec ids).

    Parameters
    ----------
    layout : Layout
        A generated layout.

    Returns
    -------
    graph : networkx.Graph
    positions : dict
        Node -> target coordinates.
    leaders : list of int
        The leader nodes.

    Examples
    --------
    >>> G, pos, leaders = layout_to_graph(grid_layout(9))
    >>> G.number_of_edges(), leaders
    (16, [1, 2])
    """
    import networkx as nx

    G = nx.Graph()
    G.add_nodes_from(range(1, layout.n + 1))
    G.add_edges_from((layout.edges + 1).tolist())
    pos = {k + 1: tuple(map(float, row)) for k, row in enumerate(layout.positions)}
    return G, pos, list(range(1, layout.n_leaders + 1))


def _number(v: float) -> int | float:
    r = round(float(v), 6)
    return int(r) if r == int(r) else r


def generate_spec(
    kind: GeneratorKind,
    n: int,
    dimension: int = 2,
    *,
    seed: int = 0,
    perturbation: float = 0.2,
    name: str | None = None,
    horizon: float = 30.0,
) -> dict[str, Any]:
    """Generate a formation spec dict (loadable by :func:`bearingcert.model.formation_from_dict`).

    Parameters
    ----------
    kind : {'grid', 'delaunay'}
        Generator.
    n : int
        Number of robots (ids ``1 .. n``; 1 and 2 are the leaders).
    dimension : int
        2 or 3.
    seed : int
        Seed of the layout and of the initial perturbation.
    perturbation : float
        Standard deviation of the followers' initial offset from their targets
        (in units of the spacing, rounded to 4 decimals).
    name : str, optional
        Spec name; default ``"{kind}-{n}"`` (with ``-3d`` in 3-D).
    horizon : float
        Simulation horizon.

    Returns
    -------
    dict

    Examples
    --------
    >>> s = generate_spec("grid", 9)
    >>> s["name"], len(s["robots"]), len(s["edges"]), s["robots"][0]["role"]
    ('grid-9', 9, 16, 'leader')
    """
    lay = make_layout(kind, n, dimension, seed=seed)
    p = dimension
    rng = np.random.default_rng([seed, 1])
    offset = np.round(rng.normal(0.0, perturbation, size=(n, p)), 4)
    robots = []
    for k in range(n):
        target = [_number(v) for v in lay.positions[k]]
        if k < lay.n_leaders:
            robots.append({"id": k + 1, "role": "leader", "target": target})
        else:
            init = [_number(v) for v in lay.positions[k] + offset[k]]
            robots.append({"id": k + 1, "role": "follower", "target": target, "initial": init})
    xs = [f"x{a + 1}" for a in range(p)]
    return {
        "name": name or f"{kind}-{n}{'-3d' if p == 3 else ''}",
        "description": f"Generated {kind} formation, n = {n}, p = {p}, seed {seed}, 2 leaders.",
        "notes": f"bearingcert.design.generators.generate_spec({kind!r}, {n}, {p}, seed={seed}, "
                 f"perturbation={perturbation})",
        "dimension": p,
        "robots": robots,
        "edges": (lay.edges + 1).tolist(),
        "dynamics": {"default": [f"0.5*sin(i*{x})/(t+1)" for x in xs]},
        "bound": "1/(t+1)",
        "leaders": {"velocity": None},
        "gains": {"a": 10, "b": 2},
        "gain_limits": {"a": [1, 50], "b": [0.5, 4]},
        "sigma": "auto",
        "simulation": {"horizon": horizon, "rtol": 1.0e-6, "atol": 1.0e-8, "regularization": 1.0e-6},
    }


def generate_graph(
    kind: GeneratorKind, n: int, dimension: int = 2, *, seed: int = 0
) -> tuple[Any, dict[int, tuple[float, ...]], list[int]]:
    """Generate ``(networkx.Graph, positions, leaders)`` for :func:`~bearingcert.rigidity.analyze.rigidity_from_graph`.

    Parameters
    ----------
    kind : {'grid', 'delaunay'}
        Generator.
    n : int
        Number of robots.
    dimension : int
        2 or 3.
    seed : int
        Seed.

    Returns
    -------
    tuple
        As :func:`layout_to_graph`.

    Examples
    --------
    >>> G, pos, leaders = generate_graph("delaunay", 50, seed=3)
    >>> G.number_of_nodes(), len(pos), leaders
    (50, 50, [1, 2])
    """
    return layout_to_graph(make_layout(kind, n, dimension, seed=seed))


def spec_to_yaml(spec: dict[str, Any], header: str = "") -> str:
    """Write a spec dict as YAML, one robot and one edge per line.

    Parameters
    ----------
    spec : dict
        A spec as from :func:`generate_spec`.
    header : str
        Comment text put at the top (each line prefixed with ``#``).

    Returns
    -------
    str

    Examples
    --------
    >>> text = spec_to_yaml(generate_spec("grid", 4), header="made by a doctest")
    >>> text.splitlines()[0], yaml.safe_load(text)["name"]
    ('# made by a doctest', 'grid-4')
    """
    lines = [f"# {line}".rstrip() for line in header.splitlines()]
    for key, value in spec.items():
        if key == "robots":
            lines.append("robots:")
            for r in value:
                fields = ", ".join(f"{k}: {json.dumps(v)}" for k, v in r.items())
                lines.append(f"  - {{{fields}}}")
        elif key == "edges":
            lines.append("edges:")
            lines.extend(f"  - {json.dumps(e)}" for e in value)
        elif isinstance(value, (dict, list)):
            flow = yaml.safe_dump(value, sort_keys=False, default_flow_style=True, width=1000)
            lines.append(f"{key}: {flow.strip()}")
        else:
            lines.append(yaml.safe_dump({key: value}, sort_keys=False, width=1000).rstrip())
    return "\n".join(lines) + "\n"
