"""Exceptions and warnings raised by bearingcert.

One class per failure, all deriving from :class:`BearingCertError` and from
the builtin exception they refine, so callers can catch either.
Every error carries a one-line message suitable for a command line; the
CLI prints ``str(err)`` and maps the class to an exit code
(:data:`EXIT_CODES`).
"""

from __future__ import annotations

__all__ = [
    "BearingCertError",
    "SpecError",
    "ExpressionError",
    "SpecFileError",
    "ArgumentError",
    "IntegrationError",
    "SolverError",
    "CasFailure",
    "NumericalApproximationWarning",
    "exit_code_for",
]


class BearingCertError(Exception):
    """Base class of every error bearingcert raises on purpose."""


class SpecError(BearingCertError, ValueError):
    """A formation spec is invalid.

    Parameters
    ----------
    message : str
        What is wrong, in a few words.
    field : str, optional
        The field path inside the spec, such as ``robots[2].target[1]``.
    file : str, optional
        The spec file (or ``<string>`` for specs built in memory).

    Examples
    --------
    >>> str(SpecError("must be positive", field="gains.a", file="f.yaml"))
    'f.yaml: gains.a: must be positive'
    """

    def __init__(self, message: str, field: str | None = None, file: str | None = None) -> None:
        self.message = " ".join(str(message).split())
        self.field = field
        self.file = file
        super().__init__(self.__str__())

    def with_context(self, field: str | None = None, file: str | None = None) -> SpecError:
        """Return a copy of this error with the field path prefixed and the file set.

        Parameters
        ----------
        field : str, optional
            Path of the enclosing field; prefixed to the error's own field.
        file : str, optional
            File name, used when the error does not name one yet.

        Returns
        -------
        SpecError
            An error of the same class.
        """
        if field and self.field:
            sep = "" if self.field.startswith("[") else "."
            new_field = f"{field}{sep}{self.field}"
        else:
            new_field = field or self.field
        err = type(self).__new__(type(self))
        SpecError.__init__(err, self.message, new_field, self.file or file)
        return err

    def __str__(self) -> str:
        parts = [p for p in (self.file, self.field) if p]
        return ": ".join(parts + [self.message])


class ExpressionError(SpecError):
    """An expression in a spec cannot be parsed or uses something not allowed."""


class SpecFileError(SpecError):
    """A spec file cannot be read or is not YAML, TOML or JSON."""


class ArgumentError(BearingCertError, ValueError):
    """A function was called with a bad argument (not a spec field).

    Unknown keyword overrides, arrays of the wrong shape, out-of-range
    settings passed to the library: the message names the argument.

    Examples
    --------
    >>> str(ArgumentError("unknown setting 'horizn' (did you mean 'horizon'?)"))
    "unknown setting 'horizn' (did you mean 'horizon'?)"
    """


class IntegrationError(BearingCertError, RuntimeError):
    """The closed-loop integration failed.

    Parameters
    ----------
    reason : str
        What the integrator reported (too much work, NaN, collision...).
    time : float, optional
        The simulated time at which it happened.
    partial : Trajectory, optional
        The trajectory up to the failure, when it could be recovered.

    Attributes
    ----------
    partial : Trajectory or None
        The trajectory up to the failure, or None.
    """

    def __init__(self, reason: str, time: float | None = None, partial: object = None) -> None:
        self.reason = reason
        self.time = time
        self.partial = partial
        super().__init__(self.__str__())

    def __str__(self) -> str:
        at = "" if self.time is None else f" at t = {self.time:.6g}"
        return f"integration failed{at}: {self.reason}"


class SolverError(BearingCertError, RuntimeError):
    """A convex solver did not return an optimal solution.

    Parameters
    ----------
    status : str
        The status string reported by the solver.
    solver : str
        The solver's name.
    """

    def __init__(self, status: str, solver: str = "CLARABEL") -> None:
        self.status = status
        self.solver = solver
        super().__init__(f"{solver} returned status '{status}': result inconclusive")


class CasFailure(BearingCertError, ArithmeticError):
    """A computer-algebra step (a sympy call) timed out or raised: the step is not proven.

    Raised by :func:`bearingcert.symbolic.cas.cas_call`. A proof that meets one says
    "not proven: <reason>" (an inconclusive verdict, CLI exit 3); it is never bad input.

    Parameters
    ----------
    reason : str
        What failed, e.g. ``"sympy.integrate timed out after 10 s"`` or
        ``"sympy.limit raised AttributeError: ..."``.

    Examples
    --------
    >>> str(CasFailure("sympy.limit timed out after 10 s"))
    'sympy.limit timed out after 10 s'
    """

    def __init__(self, reason: str) -> None:
        self.reason = reason
        super().__init__(reason)

    def __reduce__(self) -> tuple:
        return (type(self), (self.reason,))


class NumericalApproximationWarning(UserWarning):
    """A result is a floating-point approximation, not a rigorous bound."""


def exit_code_for(err: BaseException) -> int:
    """Map an exception to the CLI exit code.

    Parameters
    ----------
    err : BaseException
        The error raised by a command.

    Returns
    -------
    int
        2 for bad input, 3 for numerical failures, 1 otherwise.

    Examples
    --------
    >>> exit_code_for(SpecError("bad"))
    2
    >>> exit_code_for(IntegrationError("too much work", 1.0))
    3
    """
    if isinstance(err, (SpecError, ArgumentError)):
        return 2
    if isinstance(err, (IntegrationError, SolverError, CasFailure)):
        return 3
    return 1
