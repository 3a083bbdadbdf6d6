"""The moving leaders' displacement ``d(t) = integral_0^t v``: a closed form only when checked."""

from __future__ import annotations

import sympy as sp

from bearingcert.errors import ExpressionError
from bearingcert.symbolic.expressions import TIME
from bearingcert.model.formation.resolved import Formation

__all__ = ["checked_integrals", "leader_displacement"]


def leader_displacement(formation: Formation) -> tuple[sp.Expr, ...] | None:
    """Return ``d(t) = integral_0^t v(s) ds`` of the moving leaders, symbolically.

    The targets move with the leaders: ``x*(t) = x*(0) + d(t)``. A closed
    form is used only when it is checked: ``sympy.integrate`` runs under the
    computer-algebra budget (:func:`bearingcert.symbolic.cas.cas_call`), and
    its answer must be real (no ``I``, no ``Integral``, ``Piecewise``,
    ``floor`` or ``ceiling``), with ``D(0) = 0`` and ``dD/dt - v = 0`` both
    exactly, by a budgeted ``sympy.simplify``. Anything else (a timeout, an
    exception, a complex or unchecked answer) gives no closed form: None.
    Where a proof needs ``d``,
    :func:`bearingcert.proofs.quadrature.leader_displacement_enclosure` encloses
    it by validated quadrature instead. Results are cached per velocity and
    budget (the integral is asked for by the proof, the simulation and the
    reports).

    Parameters
    ----------
    formation : Formation
        The formation.

    Returns
    -------
    tuple of sympy.Expr or None
        One expression in ``t`` per coordinate; ``()`` for fixed leaders;
        None when no checked closed form was found (the caller then uses the
        integrated leader positions instead).

    Examples
    --------
    >>> from bearingcert.model import load_formation
    >>> leader_displacement(load_formation("paper-case2"))[0]
    t/10
    """
    if formation.leader_velocity is None:
        return ()
    out = checked_integrals(formation.leader_velocity)
    return None if any(d is None for d in out) else tuple(out)


_INTEGRAL_CACHE: dict[tuple, sp.Expr | None] = {}
_INTEGRAL_CACHE_SIZE = 64


def checked_integrals(velocity) -> list[sp.Expr | None]:
    """The checked closed form of ``integral_0^t v_k`` of every coordinate, cached.

    Each is :func:`leader_displacement`'s check applied to one coordinate (None where
    there is no checked closed form); cached per velocity and computer-algebra budget.

    Parameters
    ----------
    velocity : sequence of sympy.Expr
        ``v(t)`` per coordinate.

    Returns
    -------
    list of (sympy.Expr or None)
    """
    from bearingcert.symbolic.cas import current_budget

    budget = current_budget()
    out = []
    for v in velocity:
        v = sp.sympify(v)
        key = (v, budget)
        if key not in _INTEGRAL_CACHE:
            if len(_INTEGRAL_CACHE) >= _INTEGRAL_CACHE_SIZE:
                _INTEGRAL_CACHE.pop(next(iter(_INTEGRAL_CACHE)))
            _INTEGRAL_CACHE[key] = _checked_integral(v)
        out.append(_INTEGRAL_CACHE[key])
    return out


def _checked_integral(v: sp.Expr) -> sp.Expr | None:
    """``integral_0^t v``, real and checked exactly (``D(0) = 0``, ``D' = v``), or None."""
    from bearingcert.errors import CasFailure
    from bearingcert.symbolic.cas import cas_call

    if TIME not in v.free_symbols:
        return v * TIME  # exact, no computer algebra needed
    s = sp.Symbol("s_", real=True)
    try:
        d = cas_call(sp.integrate, v.subs(TIME, s), (s, 0, TIME), what="sympy.integrate")
        d = sp.sympify(d)
        if d.has(sp.Integral, sp.Piecewise, sp.I, sp.floor, sp.ceiling, sp.zoo, sp.nan,
                 sp.oo, -sp.oo) or d.free_symbols - {TIME}:
            return None
        at0 = cas_call(sp.simplify, d.subs(TIME, 0), what="sympy.simplify (D(0) = 0)")
        if at0 != 0:
            return None
        residual = cas_call(sp.simplify, sp.diff(d, TIME) - v,
                            what="sympy.simplify (dD/dt - v = 0)")
        if residual != 0:
            return None
    except CasFailure:
        return None
    return d if _every_backend_compiles(d) else None


def _every_backend_compiles(d: sp.Expr) -> bool:
    """True when NumPy, CasADi and interval code can all be made from ``d`` (e.g. no ``erf``)."""
    from bearingcert.symbolic.backends import CASADI_OPS, NUMPY_OPS, compile_expression
    from bearingcert.symbolic.intervals import IntervalUnsupported, compile_interval

    try:
        for ops in (NUMPY_OPS, CASADI_OPS):
            compile_expression(d, (TIME,), ops)
        compile_interval(d, (TIME,))
    except (ExpressionError, IntervalUnsupported):
        return False
    return True
