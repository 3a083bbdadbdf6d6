"""The digital controller of the sampled-data loop: measurements, inputs, ``psi``.

:class:`SampledController` is law (3) as a robot computes it at a sample
instant: the bearings to its neighbours, their measurement (noise and bias,
:mod:`bearingcert.implementation.model`) and the input from them, on the
per-edge kernels of :mod:`bearingcert.implementation.kernels`.
:func:`flow_is_exact` and :func:`sampled_steps` say how the followers move
between two samples (:mod:`bearingcert.implementation.sampled`).
"""

from __future__ import annotations

import math

import numpy as np

from bearingcert.dynamics.laws import ControlLaw, get_law
from bearingcert.implementation.kernels import Kernels, get_kernels
from bearingcert.simulation.closedloop import target_bearings
from bearingcert.symbolic.expressions import ROBOT_ID, TIME, position_symbols
from bearingcert.model.formation import Formation, leader_displacement
from bearingcert.symbolic.backends import compile_expression
from bearingcert.types import FloatArray, KernelBackend

__all__ = [
    "SampledController",
    "flow_is_exact",
    "sampled_steps",
]


def _psi_is_zero(formation: Formation) -> bool:
    g = formation.dynamics_groups
    if g.default is not None and g.default_followers.size and any(e != 0 for e in g.default):
        return False
    return all(e == 0 for pos in g.override_followers.tolist() for e in formation.dynamics[pos])


def flow_is_exact(formation: Formation) -> bool:
    """True when the followers' flow between two samples is computed exactly.

    That is when every ``psi_i = 0`` and the leaders are fixed or move along a
    closed-form path (:func:`~bearingcert.model.formation.leader_displacement`);
    otherwise each sample period is integrated by ``substeps`` RK4 steps.

    Parameters
    ----------
    formation : Formation

    Returns
    -------
    bool
    """
    if not _psi_is_zero(formation):
        return False
    return not formation.moving_leaders or leader_displacement(formation) is not None


def sampled_steps(horizon: float, period: float, substeps: int, exact: bool) -> tuple[int, int]:
    """The samples over the horizon and the steps per sample of the sampled-data loop.

    Parameters
    ----------
    horizon, period : float
    substeps : int
        RK4 steps per sample period when the flow is not exact.
    exact : bool
        :func:`flow_is_exact`.

    Returns
    -------
    tuple of int
        ``(N, sub)``: ``N`` samples, ``sub`` steps each (1 for the exact flow);
        the loop takes ``N sub`` steps, held against ``max_steps``.

    Examples
    --------
    >>> sampled_steps(10.0, 0.01, 4, False), sampled_steps(10.0, 0.01, 4, True)
    ((1000, 4), (1000, 1))
    """
    return max(1, math.ceil(horizon / period - 1e-9)), (1 if exact else int(substeps))


class _PsiField:
    """``psi`` of every follower, vectorised over the followers on ``dynamics.default``."""

    def __init__(self, formation: Formation) -> None:
        p = formation.dimension
        g = formation.dynamics_groups
        args = (TIME, ROBOT_ID, *position_symbols(p))
        self.p, self.nf = p, formation.n_followers
        self.cols = g.default_followers
        self.all_default = bool(self.cols.size == self.nf and
                                np.array_equal(self.cols, np.arange(self.nf)))
        self.ids = g.default_ids
        self.default = ([compile_expression(e, args) for e in g.default]
                        if self.cols.size and g.default is not None else [])
        self.rest = [(pos, [compile_expression(e, args) for e in formation.dynamics[pos]])
                     for pos in g.override_followers.tolist()
                     if any(e != 0 for e in formation.dynamics[pos])]
        self.evaluations = 0

    def __call__(self, t: float, Xf: FloatArray) -> FloatArray:
        self.evaluations += 1
        out = np.zeros((self.nf, self.p))
        if self.default:
            if self.all_default:
                coords = [Xf[:, k] for k in range(self.p)]
                for k, fn in enumerate(self.default):
                    out[:, k] = fn(t, self.ids, *coords)
            else:
                coords = [Xf[self.cols, k] for k in range(self.p)]
                for k, fn in enumerate(self.default):
                    out[self.cols, k] = fn(t, self.ids, *coords)
        for pos, fns in self.rest:
            coords = [float(Xf[pos, k]) for k in range(self.p)]
            for k, fn in enumerate(fns):
                out[pos, k] = float(fn(t, 0.0, *coords))
        return out


class SampledController:
    """The digital controller: measurement rows, the measurement and the input.

    Built once per formation and law. Measurement ``r`` is one follower's
    measurement of one edge: the tails' measurements (edges with a follower
    tail, in edge order) then the heads'.

    Parameters
    ----------
    formation : Formation
        The formation.
    law : str or ControlLaw
        The control law.
    regularization : float
        ``eps`` of the law's b-term.
    kernels : {'numba', 'numpy'}, optional
        The kernels' back end (default numba when installed).

    Attributes
    ----------
    edge, sign, robot : ndarray, shape (K,)
        Measurement ``r``'s edge, its sign (+1 tail, -1 head) and the robot measuring.
    kernels : Kernels
        The kernels used.

    Examples
    --------
    >>> from bearingcert.model import load_formation
    >>> f = load_formation("square")
    >>> c = SampledController(f, "compensated", 1e-6, kernels="numpy")
    >>> xi = c.measure(f.initial)
    >>> xi.shape, c.inputs(xi, 0.0).shape
    ((6, 2), (4, 2))
    """

    def __init__(self, formation: Formation, law: str | ControlLaw, regularization: float,
                 kernels: KernelBackend | None = None) -> None:
        self.formation = formation
        self.law = get_law(law)
        self.a, self.b = self.law.effective_gains(*formation.gains)
        self.eps = float(regularization)
        nl = formation.n_leaders
        e = formation.edges
        self.tails = np.ascontiguousarray(e[:, 0], dtype=np.int64)
        self.heads = np.ascontiguousarray(e[:, 1], dtype=np.int64)
        tail_rows = np.flatnonzero(self.tails >= nl)
        head_rows = np.flatnonzero(self.heads >= nl)
        self.edge = np.concatenate([tail_rows, head_rows]).astype(np.int64)
        self.sign = np.concatenate([np.ones(tail_rows.size), -np.ones(head_rows.size)])
        self.robot = np.concatenate([self.tails[tail_rows], self.heads[head_rows]]).astype(np.int64)
        self.zstar = np.ascontiguousarray(target_bearings(formation)) if formation.m else \
            np.zeros((0, formation.dimension))
        self.kernels: Kernels = get_kernels(kernels)
        self._bound = compile_expression(formation.bound, (TIME,))

    @property
    def count(self) -> int:
        """Number of measurements per sample, K."""
        return int(self.edge.size)

    def psitilde(self, t: float) -> float:
        """``psitilde(t)``.

        Parameters
        ----------
        t : float
            Time.

        Returns
        -------
        float
        """
        return float(self._bound(t))

    def bearings(self, X: FloatArray) -> tuple[FloatArray, FloatArray]:
        """True unit bearings and lengths of every edge.

        Parameters
        ----------
        X : ndarray, shape (n, p)
            Positions.

        Returns
        -------
        Z : ndarray, shape (m, p)
        L : ndarray, shape (m,)
        """
        return self.kernels.bearings(np.ascontiguousarray(X, dtype=float), self.tails, self.heads)

    def measure(self, X: FloatArray, *, noise: float = 0.0, bias: float = 0.0,
                angles: FloatArray | None = None, directions: FloatArray | None = None,
                bearings: FloatArray | None = None) -> FloatArray:
        """The bearing errors the followers measure (:mod:`~bearingcert.implementation.model`).

        Parameters
        ----------
        X : ndarray, shape (n, p)
            Positions at the sample instant.
        noise, bias : float
            The angular noise (std) and bias, radians.
        angles, directions : ndarray, optional
            The standard normals of the noise
            (:func:`~bearingcert.implementation.model.draw_noise`).
        bearings : ndarray, shape (m, p), optional
            The true bearings, when already computed.

        Returns
        -------
        ndarray, shape (K, p)
            ``xi`` of each measurement, in its edge's orientation.
        """
        Z = self.bearings(X)[0] if bearings is None else bearings
        return self.kernels.measure(Z, self.edge, self.sign, self.zstar, float(noise), float(bias),
                                    angles, directions)

    def inputs(self, xi: FloatArray, t: float) -> FloatArray:
        """The law's input of every robot from measured bearing errors (before saturation).

        Parameters
        ----------
        xi : ndarray, shape (K, p)
            Measured bearing errors (:meth:`measure`).
        t : float
            The actuation time (``psitilde(t)`` of the b-term).

        Returns
        -------
        ndarray, shape (n, p)
            Zero for the leaders.
        """
        term = self.law.numpy_term(xi, a=self.a, b=self.b, psitilde=self.psitilde(t), eps=self.eps)
        return self.kernels.scatter(np.asarray(term, dtype=float), self.robot, self.sign,
                                    self.formation.n)
