"""The one safe expression parser of bearingcert.

User text from a spec never reaches ``eval``, ``sympify`` or ``parse_expr``.
It is parsed by :func:`ast.parse` and the syntax tree is walked against a
whitelist — numbers, ``+ - * / **``, unary signs, calls of a fixed set of
functions, the constants ``pi`` and ``e`` and the symbols allowed in the
field — and turned into :mod:`sympy` objects directly. Decimal literals are
kept exact (``0.1`` becomes ``1/10``).
"""

from __future__ import annotations

import ast
import keyword
import math
import re
from collections.abc import Iterable, Mapping
from fractions import Fraction

import sympy as sp

from bearingcert.errors import ExpressionError
from bearingcert.symbolic.intervals.arithmetic import interval_of

__all__ = [
    "FUNCTIONS",
    "CONSTANTS",
    "MAX_LENGTH",
    "parse_expression",
    "parse_number",
    "position_symbols",
    "TIME",
    "ROBOT_ID",
    "PARAMETER_NAME_PATTERN",
    "check_parameter_name",
    "parameter_symbols",
]

#: Functions an expression may call, with the sympy callable and the allowed argument counts.
FUNCTIONS: Mapping[str, tuple[object, tuple[int, ...]]] = {
    "sin": (sp.sin, (1,)),
    "cos": (sp.cos, (1,)),
    "tan": (sp.tan, (1,)),
    "asin": (sp.asin, (1,)),
    "acos": (sp.acos, (1,)),
    "atan": (sp.atan, (1,)),
    "atan2": (sp.atan2, (2,)),
    "sinh": (sp.sinh, (1,)),
    "cosh": (sp.cosh, (1,)),
    "tanh": (sp.tanh, (1,)),
    "exp": (sp.exp, (1,)),
    "log": (sp.log, (1,)),
    "sqrt": (sp.sqrt, (1,)),
    "abs": (sp.Abs, (1,)),
    "sign": (sp.sign, (1,)),
    "min": (sp.Min, (2, 3, 4, 5, 6, 7, 8)),
    "max": (sp.Max, (2, 3, 4, 5, 6, 7, 8)),
}

#: Named constants.
CONSTANTS: Mapping[str, sp.Expr] = {"pi": sp.pi, "e": sp.E}

#: Longest expression accepted, in characters.
MAX_LENGTH = 2000
_MAX_DEPTH = 60
#: A power of an exact rational is evaluated only up to this many bits (beyond: kept as a
#: power, enclosed later by interval arithmetic).
_MAX_EXACT_BITS = 1 << 16

_MAX_EXPONENT = 1000

#: The time symbol of dynamics, bounds and leader velocities.
TIME = sp.Symbol("t", real=True)
#: The robot-id symbol of dynamics. It carries only what the schema guarantees: an
#: id is an integer (0 and negative ids are allowed; a named robot's ``i`` is its
#: 1-based position), so sympy may use integrality (``sin(pi*i) -> 0``) but never a
#: sign (``sign(i)`` and ``abs(i) - i`` stay as written).
ROBOT_ID = sp.Symbol("i", integer=True)


#: What a dynamics parameter's name looks like: a letter, then letters, digits or ``_``.
PARAMETER_NAME_PATTERN = r"^[A-Za-z][A-Za-z0-9_]{0,39}$"
_POSITION_NAME = re.compile(r"^x[0-9]+$")


def check_parameter_name(name: str) -> None:
    """Refuse a dynamics parameter's name that is not an identifier or is already taken.

    A parameter becomes a symbol of the ``dynamics`` expressions only when the
    spec declares it (``parameters:``); it may not shadow the time ``t``, the
    robot id ``i``, a position symbol ``x1, x2, ...``, a constant or a function.

    Parameters
    ----------
    name : str
        The declared name.

    Raises
    ------
    ExpressionError
        When the name is reserved or not of the form :data:`PARAMETER_NAME_PATTERN`.

    Examples
    --------
    >>> check_parameter_name("k")
    >>> check_parameter_name("x2")
    Traceback (most recent call last):
    ...
    bearingcert.errors.ExpressionError: parameter name 'x2' is reserved (a position symbol)
    """
    if not isinstance(name, str) or not re.match(PARAMETER_NAME_PATTERN, name):
        raise ExpressionError(f"parameter name {name!r} must start with a letter and contain only "
                              "letters, digits and '_' (at most 40 characters)")
    if keyword.iskeyword(name):
        raise ExpressionError(f"parameter name {name!r} is a Python keyword")
    if name in (TIME.name, ROBOT_ID.name):
        raise ExpressionError(f"parameter name {name!r} is reserved (the symbol of "
                              f"{'time' if name == TIME.name else 'the robot id'})")
    if _POSITION_NAME.match(name):
        raise ExpressionError(f"parameter name {name!r} is reserved (a position symbol)")
    if name in CONSTANTS or name in FUNCTIONS:
        raise ExpressionError(f"parameter name {name!r} is reserved (a "
                              f"{'constant' if name in CONSTANTS else 'function'})")


def parameter_symbols(names: Iterable[str]) -> tuple[sp.Symbol, ...]:
    """Return the (real) symbols of declared dynamics parameters, each name checked.

    Parameters
    ----------
    names : iterable of str
        The declared names.

    Returns
    -------
    tuple of sympy.Symbol

    Raises
    ------
    ExpressionError
        For a reserved or malformed name (:func:`check_parameter_name`).

    Examples
    --------
    >>> k, = parameter_symbols(["k"])
    >>> parse_expression("k*sin(x1)", [k, *position_symbols(1)])
    k*sin(x1)
    """
    out = []
    for name in names:
        check_parameter_name(name)
        out.append(sp.Symbol(name, real=True))
    return tuple(out)


def position_symbols(p: int) -> tuple[sp.Symbol, ...]:
    """Return the symbols ``x1 .. xp`` of a robot's own position.

    Parameters
    ----------
    p : int
        The dimension.

    Returns
    -------
    tuple of sympy.Symbol

    Examples
    --------
    >>> position_symbols(3)
    (x1, x2, x3)
    """
    return tuple(sp.Symbol(f"x{k + 1}", real=True) for k in range(p))


_BINOPS = {
    ast.Add: lambda a, b: a + b,
    ast.Sub: lambda a, b: a - b,
    ast.Mult: lambda a, b: a * b,
    ast.Div: lambda a, b: a / b,
}


#: What the parser calls a rejected syntax node, in the order the node types are tried.
_DESCRIPTIONS: tuple[tuple[type | tuple[type, ...], str], ...] = (
    (ast.Attribute, "attribute access"),
    (ast.Lambda, "lambda"),
    ((ast.Subscript, ast.Slice), "subscript"),
    ((ast.List, ast.Tuple, ast.Set, ast.Dict), "container literal"),
    ((ast.Compare, ast.BoolOp), "comparison or boolean operator"),
    (ast.IfExp, "conditional expression"),
    ((ast.ListComp, ast.GeneratorExp, ast.SetComp, ast.DictComp), "comprehension"),
    (ast.NamedExpr, "assignment"),
    (ast.Starred, "starred argument"),
    ((ast.JoinedStr, ast.FormattedValue), "string"),
)


def _describe(node: ast.AST) -> str:
    for types, description in _DESCRIPTIONS:
        if isinstance(node, types):
            return description
    return type(node).__name__


class _Converter:
    def __init__(self, symbols: Mapping[str, sp.Symbol]) -> None:
        self.symbols = symbols

    def convert(self, node: ast.AST, depth: int = 0) -> sp.Expr:
        if depth > _MAX_DEPTH:
            raise ExpressionError("expression is nested too deeply")
        if isinstance(node, ast.Expression):
            return self.convert(node.body, depth + 1)
        if isinstance(node, ast.Constant):
            return _constant(node.value)
        if isinstance(node, ast.Name):
            return self._name(node.id)
        if isinstance(node, ast.UnaryOp):
            operand = self.convert(node.operand, depth + 1)
            if isinstance(node.op, ast.USub):
                return -operand
            if isinstance(node.op, ast.UAdd):
                return operand
            raise ExpressionError(f"operator '{type(node.op).__name__}' is not allowed")
        if isinstance(node, ast.BinOp):
            left = self.convert(node.left, depth + 1)
            right = self.convert(node.right, depth + 1)
            if isinstance(node.op, ast.Pow):
                if right.is_Number and abs(right) > _MAX_EXPONENT:
                    raise ExpressionError(f"exponent {right} is too large (limit {_MAX_EXPONENT})")
                if right.is_Integer and _exact_bits(left) * abs(int(right)) > _MAX_EXACT_BITS:
                    # (1e-3**1000)**1000 would build a rational of a million digits: kept as
                    # the power (its value is enclosed later, never expanded here)
                    return sp.Pow(left, right, evaluate=False)
                return left**right
            op = _BINOPS.get(type(node.op))
            if op is None:
                raise ExpressionError(f"operator '{type(node.op).__name__}' is not allowed")
            return op(left, right)
        if isinstance(node, ast.Call):
            return self._call(node, depth)
        raise ExpressionError(f"{_describe(node)} is not allowed in an expression")

    def _name(self, name: str) -> sp.Expr:
        if name in self.symbols:
            return self.symbols[name]
        if name in CONSTANTS:
            return CONSTANTS[name]
        if name in FUNCTIONS:
            raise ExpressionError(f"function '{name}' used without a call")
        allowed = sorted(self.symbols) + sorted(CONSTANTS)
        raise ExpressionError(f"unknown name '{name}' (allowed here: {', '.join(allowed)})")

    def _call(self, node: ast.Call, depth: int) -> sp.Expr:
        if not isinstance(node.func, ast.Name):
            raise ExpressionError(f"calling a {_describe(node.func)} is not allowed")
        name = node.func.id
        if name not in FUNCTIONS:
            raise ExpressionError(
                f"unknown function '{name}' (allowed: {', '.join(sorted(FUNCTIONS))})"
            )
        if node.keywords:
            raise ExpressionError(f"keyword arguments are not allowed in '{name}(...)'")
        func, arities = FUNCTIONS[name]
        if len(node.args) not in arities:
            want = " or ".join(str(a) for a in arities[:2]) + ("+" if len(arities) > 2 else "")
            raise ExpressionError(f"'{name}' takes {want} argument(s), got {len(node.args)}")
        args = [self.convert(a, depth + 1) for a in node.args]
        return func(*args)  # type: ignore[operator]


def _exact_bits(value: sp.Expr) -> int:
    """Bits of an exact rational, or of a power of one kept unevaluated (0 for anything else:
    a symbolic base is never expanded by a power)."""
    if value.is_Rational:
        return int(value.p).bit_length() + int(value.q).bit_length()
    if isinstance(value, sp.Pow) and value.exp.is_Integer:
        return _exact_bits(value.base) * abs(int(value.exp))
    return 0


def _constant(value: object) -> sp.Expr:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ExpressionError(f"literal {value!r} is not a number")
    if isinstance(value, float):
        if not math.isfinite(value):
            raise ExpressionError("number is not finite")
        return sp.Rational(repr(value))
    return sp.Integer(value)


def parse_expression(
    text: str | int | float,
    symbols: Iterable[sp.Symbol] = (),
) -> sp.Expr:
    """Parse a spec expression into a sympy expression, safely.

    Parameters
    ----------
    text : str or int or float
        The expression, such as ``"0.5*sin(i*x1)/(t+1)"``; numbers pass through.
    symbols : iterable of sympy.Symbol
        The symbols allowed in this field (matched by name).

    Returns
    -------
    sympy.Expr
        The expression; decimal literals are exact rationals.

    Raises
    ------
    ExpressionError
        If the text is not a valid expression or uses a name, operator or
        construct outside the whitelist.

    Examples
    --------
    >>> parse_expression("6 + 3*cos(2*pi/5)")
    3*sqrt(5)/4 + 21/4
    >>> parse_expression("0.1*t", [TIME])
    t/10
    >>> parse_expression("__import__('os')")
    Traceback (most recent call last):
    ...
    bearingcert.errors.ExpressionError: unknown function '__import__' (allowed: ...)
    """
    table = {s.name: s for s in symbols}
    if isinstance(text, bool):
        raise ExpressionError("a boolean is not a number or an expression")
    if isinstance(text, (int, float)):
        return _constant(text)
    if not isinstance(text, str):
        raise ExpressionError(f"expected a number or an expression string, got {type(text).__name__}")
    source = text.strip()
    if not source:
        raise ExpressionError("empty expression")
    if len(source) > MAX_LENGTH:
        raise ExpressionError(f"expression longer than {MAX_LENGTH} characters")
    if "**" not in source and "^" in source:
        raise ExpressionError("'^' is not a power: use '**'")
    try:
        tree = ast.parse(source, mode="eval")
    except SyntaxError as exc:
        detail = exc.msg or "invalid syntax"
        if "never closed" in detail or "unmatched" in detail or "does not match" in detail:
            detail = f"unbalanced parentheses ({detail})"
        raise ExpressionError(f"cannot parse '{source}': {detail}") from None
    except (ValueError, RecursionError, MemoryError) as exc:
        raise ExpressionError(f"cannot parse '{source}': {exc}") from None
    try:
        expr = _Converter(table).convert(tree)
    except ExpressionError:
        raise
    except (TypeError, ValueError, ZeroDivisionError, RecursionError, OverflowError) as exc:
        raise ExpressionError(f"cannot evaluate '{source}': {exc}") from None
    if expr.has(sp.zoo, sp.nan, sp.oo, -sp.oo):
        raise ExpressionError(f"'{source}' is not finite")
    return sp.sympify(expr)  # already a sympy object: sympify only normalises ints


def parse_number(text: str | int | float) -> tuple[sp.Expr, float]:
    """Parse a constant coordinate: the exact value and its float.

    Parameters
    ----------
    text : str or int or float
        A number or a constant expression (no symbols).

    Returns
    -------
    exact : sympy.Expr
        The exact value.
    value : float
        Its nearest double.

    Raises
    ------
    ExpressionError
        If the text is not a finite real constant.

    Examples
    --------
    >>> parse_number("sqrt(2)/2")
    (sqrt(2)/2, 0.7071067811865476)
    """
    expr = parse_expression(text, ())
    if expr.free_symbols:
        raise ExpressionError("must be a constant")
    if expr.is_Rational:
        try:
            return expr, float(Fraction(int(expr.p), int(expr.q)))  # correctly rounded
        except OverflowError:
            raise ExpressionError(f"'{text}' is not a finite real number") from None
    value = complex(sp.N(expr, 30))
    if value.imag != 0.0 or not math.isfinite(value.real):
        raise ExpressionError(f"'{text}' is not a finite real number")
    enclosed = _enclosed_float(expr)
    return expr, float(value.real) if enclosed is None else enclosed


#: Working precisions (bits) of the enclosure a constant's float is taken from.
_FLOAT_PRECISIONS = (200, 1200)


def _enclosed_float(expr: sp.Expr) -> float | None:
    """The double of a real constant, taken from a rigorous enclosure, or None.

    ``sympy.N`` is not a proof: ``N(10**50*log(1 + 1/10**50))`` is 0 although
    the value is ``1 - 5e-51``. The constant is enclosed instead by
    outward-rounded interval arithmetic
    (:func:`bearingcert.symbolic.intervals.interval_of`), the precision raised
    until both ends round to one double (which is then the correctly rounded
    value); when they never do (a value on a rounding boundary, or one the
    enclosure cannot resolve), the double nearest the midpoint, which lies in
    the enclosure up to one rounding. None when the expression cannot be
    enclosed (the caller's float stands; no proof uses it).
    """
    lo = hi = None
    for prec in _FLOAT_PRECISIONS:
        try:
            lo, hi = interval_of(expr, prec)
            if float(lo) == float(hi):
                return float(lo)
        except (ValueError, TypeError, ArithmeticError, RecursionError):
            return None
    try:
        return float((lo + hi) / 2)
    except OverflowError:
        return None
