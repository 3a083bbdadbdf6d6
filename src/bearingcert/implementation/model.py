"""The digital controller's model: bearing noise and bias, delay, saturation.

This is what the spec's ``implementation:`` section
(:class:`~bearingcert.model.spec.ImplementationSpec`) means, written once
in NumPy. The sampled-data loop (:mod:`bearingcert.implementation.sampled`)
runs the same formulas in its compiled kernels
(:mod:`bearingcert.implementation.kernels`), and a test holds the two
against each other.

Measurements
------------
Every follower measures the bearings to its neighbours itself: on edge
``(i, j)`` the tail ``i`` measures ``v = z_ij`` and the head ``j`` measures
``v = z_ji = -z_ij``, each with its own error. A measured unit vector is

* **2-D**: ``v`` rotated counter-clockwise by the angle
  ``bias + noise * g``, ``g ~ N(0, 1)``. The signed angle from ``v`` to the
  measurement has mean ``bias`` and standard deviation ``noise``.
* **3-D**: first the bias, a rotation by ``bias`` in the plane of ``v`` and
  the reference direction ``r`` (``r = e3``, or ``e1`` when ``|v_3| > 0.9``,
  i.e. for bearings within 25.8 degrees of the e3 axis, where ``e3`` is too
  close to ``v`` to define a direction): ``v_b = cos(bias) v + sin(bias) t``
  with ``t`` the unit vector of ``r - (r . v) v``; a positive bias tilts
  every bearing toward ``+e3`` (a pitch bias of the camera). No continuous
  choice exists on the whole sphere (hairy-ball theorem), hence the switch.
  Then the noise, a rotation of ``v_b`` by the angle ``noise * g``,
  ``g ~ N(0, 1)``, about an axis orthogonal to ``v_b`` drawn uniformly on
  the circle of such axes: ``w = cos(noise g) v_b + sin(noise g) d`` with
  ``d`` the unit vector of ``q - (q . v_b) v_b``, ``q ~ N(0, I_3)`` (an
  isotropic direction orthogonal to ``v_b``). The angle between ``v_b`` and
  ``w`` is ``|noise g|`` (for ``|noise g| <= pi``): half-normal, with mean
  ``noise sqrt(2/pi)`` and root mean square ``noise``; the direction of the
  error is uniform around ``v_b``.

The controller uses the measured vector in place of the true bearing:
``xi = w - z*`` for the tail and ``xi = -w - z*_ij`` (the head's
measurement expressed in the edge's orientation) for the head, and applies
the law's edge term as the continuous law does (the tail ``+term(xi)``, the
head ``-term(xi)``). Without noise and bias this is exactly the continuous
law's input at the sample instant.

Delay, hold, saturation
-----------------------
The input applied on ``[t_k, t_k+1)`` uses the measurements taken at sample
``k - delay``; for ``k < delay`` the first measurement (taken at ``t = 0``)
is used, as if the robots had rested at ``x(0)`` before ``t = 0``.
``psitilde`` in the law's b-term is evaluated at the actuation time ``t_k``.
The input is held constant until the next sample (zero-order hold) and
saturated radially: ``u_i <- u_i min(1, saturation / ||u_i||)``, rounded
so that the float norm never exceeds ``saturation``.

Examples
--------
>>> import numpy as np
>>> v = np.array([[1.0, 0.0]])
>>> w = perturb_bearings(v, noise=0.0, bias=np.pi / 2, angles=np.zeros(1))
>>> np.round(w, 12) + 0.0
array([[0., 1.]])
>>> u, hit = saturate(np.array([[3.0, 4.0], [0.3, 0.4]]), 1.0)
>>> np.linalg.norm(u, axis=1).round(12).tolist(), hit.tolist()
([1.0, 0.5], [True, False])
"""

from __future__ import annotations

from collections import deque
from typing import Any

import numpy as np
import pydantic

from bearingcert.errors import ArgumentError
from bearingcert.simulation.settings import split_overrides
from bearingcert.model.formation import Formation
from bearingcert.model.spec import ImplementationSpec
from bearingcert.types import FloatArray

__all__ = [
    "IMPLEMENTATION_FIELDS",
    "POLAR_SWITCH",
    "resolve_implementation",
    "draw_noise",
    "bias_direction",
    "perturb_bearings",
    "signed_angles",
    "angles_between",
    "saturate",
    "DelayLine",
]

#: Every field of the ``implementation:`` section.
IMPLEMENTATION_FIELDS: tuple[str, ...] = tuple(ImplementationSpec.model_fields)
#: 3-D bias: bearings with ``|v_3|`` above this are tilted toward ``e1`` instead of ``e3``.
POLAR_SWITCH = 0.9


def resolve_implementation(formation: Formation, implementation: Any = None,
                           overrides: dict[str, Any] | None = None) -> ImplementationSpec:
    """The implementation to run: the spec's section, or a given one, updated by overrides.

    Parameters
    ----------
    formation : Formation
        The formation; its ``implementation:`` section is the base.
    implementation : ImplementationSpec or dict, optional
        Replaces the spec's section as the base.
    overrides : dict, optional
        Fields of :class:`~bearingcert.model.spec.ImplementationSpec`
        (``period``, ``noise``, ``bias``, ``delay``, ``saturation``, ``seed``,
        ``substeps``); a None value keeps the base value.

    Returns
    -------
    ImplementationSpec

    Raises
    ------
    ArgumentError
        For an unknown field, a bad value (naming the field), or no
        ``period`` anywhere (the spec has no ``implementation:`` section).

    Examples
    --------
    >>> from bearingcert.model import load_formation
    >>> resolve_implementation(load_formation("square"), None, {"period": 0.02}).delay
    0
    >>> resolve_implementation(load_formation("square"), None, {"period": -1})
    Traceback (most recent call last):
    ...
    bearingcert.errors.ArgumentError: implementation setting 'period' = -1: Input should be ...
    """
    updates = split_overrides(dict(overrides or {}), IMPLEMENTATION_FIELDS,
                              "implementation setting")
    if isinstance(implementation, ImplementationSpec):
        base: dict[str, Any] = implementation.model_dump()
    elif isinstance(implementation, dict):
        base = dict(implementation)
    elif implementation is None:
        spec_impl = formation.spec.implementation
        base = {} if spec_impl is None else spec_impl.model_dump()
    else:
        raise ArgumentError("implementation must be an ImplementationSpec or a dict, not "
                            f"{type(implementation).__name__}")
    data = {**base, **updates}
    if "period" not in data:
        raise ArgumentError(f"formation {formation.name!r} has no 'implementation:' section: "
                            "give the sample period (period = h > 0)")
    try:
        return ImplementationSpec.model_validate(data)
    except pydantic.ValidationError as err:
        first = err.errors()[0]
        name = ".".join(str(p) for p in first.get("loc", ())) or "implementation"
        value = data.get(name, first.get("input"))
        msg = str(first.get("msg", "invalid")).removeprefix("Value error, ")
        if first.get("type") == "extra_forbidden":
            msg = f"unknown field (known: {', '.join(IMPLEMENTATION_FIELDS)})"
        raise ArgumentError(f"implementation setting {name!r} = {value!r}: {msg}") from None


def draw_noise(rng: np.random.Generator, count: int, dimension: int,
               angles: FloatArray | None = None,
               directions: FloatArray | None = None) -> tuple[FloatArray, FloatArray | None]:
    """Draw the standard normals of one sample's measurements, in the loop's order.

    Parameters
    ----------
    rng : numpy.random.Generator
        The noise stream (seeded once per run).
    count : int
        Number of measurements.
    dimension : int
        2 or 3.
    angles, directions : ndarray, optional
        Buffers to fill (shapes ``(count,)`` and ``(count, 3)``).

    Returns
    -------
    angles : ndarray, shape (count,)
        ``g`` of each measurement (the angle is ``noise * g``).
    directions : ndarray, shape (count, 3) or None
        3-D: ``q`` of each measurement (the axis); None in 2-D.

    Examples
    --------
    >>> a, d = draw_noise(np.random.default_rng(0), 4, 3)
    >>> a.shape, d.shape
    ((4,), (4, 3))
    """
    angles = rng.standard_normal(count, out=angles) if angles is not None \
        else rng.standard_normal(count)
    if dimension == 2:
        return angles, None
    if directions is not None:
        rng.standard_normal(out=directions)
    else:
        directions = rng.standard_normal((count, 3))
    return angles, directions


def bias_direction(v: FloatArray) -> FloatArray:
    """3-D: the unit direction toward which the bias tilts each bearing.

    The unit vector of ``r - (r . v) v`` with ``r = e3``, or ``r = e1`` when
    ``|v_3| > POLAR_SWITCH``.

    Parameters
    ----------
    v : ndarray, shape (K, 3)
        Unit bearings.

    Returns
    -------
    ndarray, shape (K, 3)
        Unit vectors orthogonal to ``v``.

    Examples
    --------
    >>> bias_direction(np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]))
    array([[0., 0., 1.],
           [1., 0., 0.]])
    """
    v = np.asarray(v, dtype=float)
    polar = np.abs(v[:, 2]) > POLAR_SWITCH
    r = np.zeros_like(v)
    r[~polar, 2] = 1.0
    r[polar, 0] = 1.0
    t = r - (r * v).sum(axis=1, keepdims=True) * v
    return t / np.linalg.norm(t, axis=1, keepdims=True)


def perturb_bearings(v: FloatArray, *, noise: float, bias: float, angles: FloatArray,
                     directions: FloatArray | None = None) -> FloatArray:
    """Apply the angular bias and noise to measured unit vectors (the module's model).

    Parameters
    ----------
    v : ndarray, shape (K, p)
        The true unit vectors, each as its robot sees it.
    noise : float
        Standard deviation of the angular error (radians).
    bias : float
        The constant angular bias (radians).
    angles : ndarray, shape (K,)
        Standard normals ``g`` (:func:`draw_noise`).
    directions : ndarray, shape (K, 3), optional
        3-D: standard normal vectors ``q`` choosing the axes.

    Returns
    -------
    ndarray, shape (K, p)
        The measured unit vectors.

    Examples
    --------
    >>> v = np.array([[0.0, 1.0, 0.0]])
    >>> w = perturb_bearings(v, noise=0.0, bias=0.1, angles=np.zeros(1),
    ...                      directions=np.zeros((1, 3)))
    >>> float(np.arccos(w[0] @ v[0])), bool(w[0, 2] > 0)
    (0.1, True)
    """
    v = np.asarray(v, dtype=float)
    p = v.shape[1]
    theta = noise * np.asarray(angles, dtype=float)
    if p == 2:
        total = bias + theta
        c, s = np.cos(total), np.sin(total)
        return np.stack([c * v[:, 0] - s * v[:, 1], s * v[:, 0] + c * v[:, 1]], axis=1)
    if bias != 0.0:
        v = np.cos(bias) * v + np.sin(bias) * bias_direction(v)
    if noise == 0.0:
        return v
    if directions is None:
        raise ArgumentError("3-D noise needs the axis directions (draw_noise)")
    q = np.asarray(directions, dtype=float)
    d = q - (q * v).sum(axis=1, keepdims=True) * v
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    return np.cos(theta)[:, None] * v + np.sin(theta)[:, None] * d


def signed_angles(v: FloatArray, w: FloatArray) -> FloatArray:
    """2-D: the signed angle from ``v`` to ``w`` (counter-clockwise positive).

    Parameters
    ----------
    v, w : ndarray, shape (K, 2)
        Unit vectors.

    Returns
    -------
    ndarray, shape (K,)
        In ``(-pi, pi]``.

    Examples
    --------
    >>> float(signed_angles(np.array([[1.0, 0.0]]), np.array([[0.0, 1.0]]))[0]) == np.pi / 2
    True
    """
    cross = v[:, 0] * w[:, 1] - v[:, 1] * w[:, 0]
    dot = (v * w).sum(axis=1)
    return np.arctan2(cross, dot)


def angles_between(v: FloatArray, w: FloatArray) -> FloatArray:
    """The unsigned angle between unit vectors (accurate for small angles).

    Parameters
    ----------
    v, w : ndarray, shape (K, p)
        Unit vectors.

    Returns
    -------
    ndarray, shape (K,)
        In ``[0, pi]``.

    Examples
    --------
    >>> float(angles_between(np.array([[1.0, 0, 0]]), np.array([[0.0, 1, 0]]))[0]) == np.pi / 2
    True
    """
    return 2.0 * np.arctan2(np.linalg.norm(v - w, axis=1), np.linalg.norm(v + w, axis=1))


def saturate(u: FloatArray, limit: float | None) -> tuple[FloatArray, Any]:
    """Scale each row to norm at most ``limit`` (radial saturation), never above it.

    Parameters
    ----------
    u : ndarray, shape (n, p)
        The inputs (modified in place and returned).
    limit : float or None
        The bound; None leaves ``u`` unchanged.

    Returns
    -------
    u : ndarray, shape (n, p)
        The saturated inputs; ``np.linalg.norm(u, axis=1) <= limit`` in floats.
    active : ndarray of bool, shape (n,)
        The rows that were scaled.

    Examples
    --------
    >>> u, hit = saturate(np.array([[1e300, 1e300]]), 2.0)
    >>> bool(np.linalg.norm(u) <= 2.0), hit.tolist()
    (True, [True])
    """
    if limit is None:
        return u, np.zeros(u.shape[0], dtype=bool)
    norms = np.sqrt(np.einsum("ij,ij->i", u, u))
    big = ~np.isfinite(norms)
    if big.any():  # overflow of the squares: the norm of the rows scaled by their largest entry
        top = np.abs(u[big]).max(axis=1)
        norms[big] = top * np.sqrt(((u[big] / top[:, None]) ** 2).sum(axis=1))
    active = norms > limit
    if active.any():
        rows = np.flatnonzero(active)
        u[rows] *= (limit / norms[rows])[:, None]
        for _ in range(8):  # round down until the float norm is within the limit
            over = rows[np.linalg.norm(u[rows], axis=1) > limit]
            if not over.size:
                break
            u[over] *= np.nextafter(1.0, 0.0) ** 4
    return u, active


class DelayLine:
    """A measurement delay of ``d`` samples (a ring of ``d + 1`` measurements).

    ``push(m)`` stores the newest measurement and returns the one taken
    ``d`` pushes earlier; before ``d`` pushes it returns the first one.

    Parameters
    ----------
    delay : int
        ``d >= 0``.

    Examples
    --------
    >>> line = DelayLine(2)
    >>> [line.push(k) for k in range(5)]
    [0, 0, 0, 1, 2]
    """

    def __init__(self, delay: int) -> None:
        if delay < 0:
            raise ArgumentError(f"delay must be >= 0, got {delay}")
        self.delay = int(delay)
        self._ring: deque[Any] = deque(maxlen=self.delay + 1)

    def push(self, measurement: Any) -> Any:
        """Store ``measurement`` and return the one to act on now.

        Parameters
        ----------
        measurement : Any
            The newest measurement.

        Returns
        -------
        Any
        """
        if not self._ring:
            for _ in range(self.delay):
                self._ring.append(measurement)
        self._ring.append(measurement)
        return self._ring[0]
