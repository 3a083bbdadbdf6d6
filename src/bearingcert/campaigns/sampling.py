"""Deterministic, seeded sampling: starts around ``x*``, gain points, parameter points, radii
(and the samples per radius).

Every draw comes from its own :class:`numpy.random.SeedSequence` with the
campaign's seed as entropy and a *spawn key* naming what is drawn, so a
result depends only on the seed and that key, never on how the work is
split into batches, how many workers run it, or in which order:

* the start of sample ``j`` at radius index ``r``: key ``(0, r, j)``. The
  same starts are used at every gain point, speed factor and parameter point
  (common random numbers: differences between gain points are not sampling
  noise of the starts);
* random gain points: key ``(1,)``; random parameter points: key ``(2,)``;
* the measurement-noise seed of sample ``j`` at radius index ``r`` of a
  sampled-data level: key ``(3, r, j)``, the same at every implementation
  level (common random numbers again: two noise levels scale the same
  standard normals, and two periods draw from the same stream).

The followers' initial error ``e_f(0) = x_f(0) - x*_f`` (``n_f p`` numbers,
the stacked norm of :mod:`bearingcert.proofs.ball`) is drawn uniformly on
the sphere ``||e_f(0)|| = r`` (a normalised Gaussian vector) or in the
ball ``||e_f(0)|| <= r`` (that direction times ``r U^(1/d)``, ``d = n_f p``).
Leaders start at their targets.

Examples
--------
>>> import numpy as np
>>> from bearingcert.model import load_formation
>>> f = load_formation("square")
>>> x0 = sample_start(f.targets, f.n_leaders, 0.3, "sphere", seed=7, radius_index=0, index=5)
>>> x0.shape, round(float(np.linalg.norm(x0 - f.targets[2:])), 12)
((2, 2), 0.3)
>>> bool(np.array_equal(x0, sample_start(f.targets, 2, 0.3, "sphere", 7, 0, 5)))
True
"""

from __future__ import annotations

import itertools
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from bearingcert.errors import ArgumentError
from bearingcert.types import FloatArray

__all__ = [
    "START_KEY",
    "GAINS_KEY",
    "PARAMETERS_KEY",
    "NOISE_KEY",
    "generator",
    "sample_start",
    "noise_seed",
    "gain_points",
    "parameter_points",
    "default_radii",
    "samples_per_radius",
]

#: First spawn-key entry of the starts, the random gain points and the random parameter points.
START_KEY, GAINS_KEY, PARAMETERS_KEY = 0, 1, 2
#: First spawn-key entry of the sampled-data runs' noise seeds.
NOISE_KEY = 3


def generator(seed: int, *key: int) -> np.random.Generator:
    """The random generator of one draw: the campaign's seed and the draw's spawn key.

    Parameters
    ----------
    seed : int
        The campaign's seed (``>= 0``).
    *key : int
        The spawn key (see the module docstring).

    Returns
    -------
    numpy.random.Generator

    Examples
    --------
    >>> float(generator(1, 0, 2, 3).random()) == float(generator(1, 0, 2, 3).random())
    True
    """
    return np.random.default_rng(np.random.SeedSequence(int(seed), spawn_key=tuple(int(k) for k in key)))


def sample_start(
    targets: FloatArray,
    n_leaders: int,
    radius: float,
    sampling: str,
    seed: int,
    radius_index: int,
    index: int,
) -> FloatArray:
    """The followers' initial positions of one sample, ``x*_f + e_f(0)``.

    Parameters
    ----------
    targets : ndarray, shape (n, p)
        The targets ``x*`` (leaders first).
    n_leaders : int
        Number of leaders.
    radius : float
        ``r``: the sphere's radius, or the ball's.
    sampling : {'sphere', 'ball'}
        On the sphere ``||e_f(0)|| = r`` or in the ball ``||e_f(0)|| <= r``.
    seed : int
        The campaign's seed.
    radius_index : int
        The radius's index in the campaign (part of the spawn key).
    index : int
        The sample's index at that radius (part of the spawn key).

    Returns
    -------
    ndarray, shape (n_f, p)
    """
    if sampling not in ("sphere", "ball"):
        raise ArgumentError(f"sampling must be 'sphere' or 'ball', got {sampling!r}")
    xf = np.asarray(targets, dtype=float)[int(n_leaders):]
    rng = generator(seed, START_KEY, radius_index, index)
    d = xf.size
    u = rng.standard_normal(d)
    norm = float(np.linalg.norm(u))
    while norm == 0.0:  # pragma: no cover - probability zero
        u = rng.standard_normal(d)
        norm = float(np.linalg.norm(u))
    scale = float(radius)
    if sampling == "ball":
        scale *= float(rng.random()) ** (1.0 / d)
    return xf + (scale / norm) * u.reshape(xf.shape)


def _axis(values: Sequence[float]) -> list[float]:
    if len(values) == 1:
        return [float(values[0])]
    lo, hi = float(values[0]), float(values[1])
    k = int(values[2]) if len(values) == 3 else 1
    if k == 1:
        return [lo] if lo == hi else [(lo + hi) / 2]
    return [float(v) for v in np.linspace(lo, hi, k)]


def noise_seed(seed: int, radius_index: int, index: int) -> int:
    """The measurement-noise seed of one sample of a sampled-data level.

    Parameters
    ----------
    seed : int
        The campaign's seed.
    radius_index : int
        The radius's index in the campaign.
    index : int
        The sample's index at that radius.

    Returns
    -------
    int
        In ``[0, 2**63)``: the ``seed`` of the sample's
        :class:`~bearingcert.model.spec.ImplementationSpec`.

    Examples
    --------
    >>> noise_seed(0, 1, 2) == noise_seed(0, 1, 2) != noise_seed(0, 1, 3)
    True
    """
    rng = generator(seed, NOISE_KEY, radius_index, index)
    return int(rng.integers(0, 2**63 - 1, dtype=np.int64, endpoint=True))


def gain_points(gains: Mapping[str, Any] | None, seed: int,
                default: tuple[float, float]) -> list[tuple[float, float]]:
    """The campaign's ``(a, b)`` points: the spec's gains, a grid, or random points in a box.

    Parameters
    ----------
    gains : dict or None
        The ``gains`` option (``a``, ``b``, ``random``) as plain data; None
        for the spec's gains only.
    seed : int
        The campaign's seed (random points).
    default : tuple of float
        The spec's gains.

    Returns
    -------
    list of tuple of float
        Grid: ``a`` varies slowest. Random: uniform in ``[a_lo, a_hi] x [b_lo, b_hi]``.

    Examples
    --------
    >>> gain_points({"a": [10, 20, 2], "b": [1.0], "random": None}, 0, (5, 1))
    [(10.0, 1.0), (20.0, 1.0)]
    >>> len(gain_points({"a": [10, 20], "b": [1, 2], "random": 3}, 0, (5, 1)))
    3
    """
    if gains is None:
        return [(float(default[0]), float(default[1]))]
    a, b, random = gains["a"], gains["b"], gains.get("random")
    if random:
        rng = generator(seed, GAINS_KEY)
        lo = np.array([a[0], b[0]], dtype=float)
        hi = np.array([a[-1] if len(a) > 1 else a[0], b[-1] if len(b) > 1 else b[0]], dtype=float)
        u = rng.random((int(random), 2))
        pts = lo + u * (hi - lo)
        return [(float(x), float(y)) for x, y in pts]
    return [(x, y) for x, y in itertools.product(_axis(a), _axis(b))]


def parameter_points(ranges: Mapping[str, tuple[float, float]], nominal: Mapping[str, float],
                     sampling: str, points: int, seed: int) -> list[dict[str, float]]:
    """The campaign's points of the dynamics parameters.

    Parameters
    ----------
    ranges : dict of str to (float, float)
        Each declared parameter's range.
    nominal : dict of str to float
        Their nominal values.
    sampling : {'nominal', 'grid', 'random'}
        The nominal values only; a grid of ``points`` values per parameter
        (ends included, the first parameter varying slowest); or ``points``
        random points uniform in the box.
    points : int
        See ``sampling``.
    seed : int
        The campaign's seed (random points).

    Returns
    -------
    list of dict
        One dict per point (empty dicts when nothing is declared).

    Examples
    --------
    >>> parameter_points({"k": (0.0, 1.0)}, {"k": 0.5}, "grid", 3, 0)
    [{'k': 0.0}, {'k': 0.5}, {'k': 1.0}]
    >>> parameter_points({"k": (0.0, 1.0)}, {"k": 0.5}, "nominal", 3, 0)
    [{'k': 0.5}]
    """
    names = list(ranges)
    if sampling == "nominal" or not names:
        return [{k: float(nominal[k]) for k in names}]
    if sampling == "grid":
        axes = [[float(v) for v in np.linspace(ranges[k][0], ranges[k][1], int(points))]
                for k in names]
        return [dict(zip(names, combo)) for combo in itertools.product(*axes)]
    if sampling == "random":
        rng = generator(seed, PARAMETERS_KEY)
        lo = np.array([ranges[k][0] for k in names], dtype=float)
        hi = np.array([ranges[k][1] for k in names], dtype=float)
        u = rng.random((int(points), len(names)))
        return [{k: float(v) for k, v in zip(names, lo + row * (hi - lo))} for row in u]
    raise ArgumentError(f"parameter sampling must be nominal, grid or random, got {sampling!r}")


def default_radii(reference: float, levels: int, factor: float) -> list[float]:
    """Radii ``factor * reference * (1, 2, ..., levels) / levels``: evenly spaced up to the top.

    Parameters
    ----------
    reference : float
        The certified radius (or the geometric limit when nothing is certified).
    levels : int
        Number of radii.
    factor : float
        The largest radius is ``factor * reference``.

    Returns
    -------
    list of float

    Examples
    --------
    >>> default_radii(0.5, 4, 2.0)
    [0.25, 0.5, 0.75, 1.0]
    """
    if not (reference > 0 and np.isfinite(reference)):
        raise ArgumentError(f"no reference radius for the automatic radii (got {reference}); "
                            "give the radii")
    top = float(factor) * float(reference)
    return [top * (k + 1) / int(levels) for k in range(int(levels))]


def samples_per_radius(samples: int, n_radii: int) -> tuple[int, ...]:
    """Exactly ``samples`` spread over the radii as evenly as possible (the first get one more).

    Parameters
    ----------
    samples : int
        The samples per gain / speed / parameter point (and implementation level).
    n_radii : int
        The number of radii (at most ``samples``).

    Returns
    -------
    tuple of int
        Samples per radius; they add up to ``samples``.

    Examples
    --------
    >>> samples_per_radius(20, 8)
    (3, 3, 3, 3, 2, 2, 2, 2)
    >>> samples_per_radius(7, 1)
    (7,)
    """
    q, rem = divmod(int(samples), int(n_radii))
    return tuple(q + (1 if k < rem else 0) for k in range(int(n_radii)))
