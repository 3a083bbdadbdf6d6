"""Simulation results: the :class:`Trajectory` and the solver's :class:`SolverStats`."""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from bearingcert.errors import SpecFileError
from bearingcert.jsonutil import to_jsonable
from bearingcert.types import FloatArray, IntArray

__all__ = ["SolverStats", "Trajectory"]

_FORMAT = "bearingcert-trajectory-1"


@dataclass(frozen=True)
class SolverStats:
    """What the integrator reported, and the settings it ran with.

    Attributes
    ----------
    integrator : str
        What ran: ``cvodes`` (CasADi's CVODES), ``cvode`` (scikit-sundae's CVODE
        on compiled kernels), ``idas`` (``-gmres`` appended for the Newton-Krylov
        variant), ``rk``, ``collocation`` or ``scipy-<METHOD>``.
    steps : int
        Accepted steps.
    rejected_steps : int or None
        Error-test failures (steps rejected and retried); None when the
        method does not report them.
    rhs_evaluations : int or None
        Right-hand-side evaluations.
    jacobian_evaluations : int or None
        Jacobian evaluations (for ``cvodes-gmres``/``idas-gmres``: Jacobian-vector
        products).
    min_step : float or None
        Smallest step size known (see ``min_step_source``).
    min_step_source : str
        How ``min_step`` was obtained.
    wall_time_s : float
        Wall time spent inside the integrator calls (not construction).
    build_time_s : float
        Wall time of building the right-hand side and the integrator.
    rtol, atol : float
        Tolerances (for fixed-step methods: not used, reported as given).
    regularization : float
        ``eps`` of the compensation term.
    law : str
        ``compensated`` or ``plain``.
    status : str
        ``success`` or the reason of the failure.
    horizon : float
        The simulated horizon requested.
    nonlinear_failures : int or None
        Nonlinear-solver convergence failures (CVODES/IDAS).
    max_steps : int
        The step limit.
    messages : str
        Text the solver printed (captured), if any.
    linear_solver : str
        The Newton linear solver of CVODES/IDAS/CVODE (empty for fixed-step methods).
    evaluation : str
        How the right-hand side and the Jacobian were evaluated (CasADi's SX
        virtual machine, compiled C from :mod:`bearingcert.simulation.jit`,
        numba kernels, NumPy). The same numbers either way; it depends on the
        machine (compiler, cache), so certificates leave it out.
    factorizations : int or None
        Factorisations of the Newton matrix (``cvode``: ILU(0) and SuperLU together;
        None when not reported).
    factorization_kinds : dict
        ``cvode``: how many of each kind (``ilu0``, ``superlu``).
    linear_iterations : int or None
        ``cvode``: GMRES iterations (Jacobian-vector products).
    error_estimate : float or None
        Fixed-step methods: the estimated error (step doubling, the largest
        coordinate difference at the output times); None for the variable-step
        methods, which control their local error to ``rtol``/``atol``.
    error_tolerance : float or None
        What ``error_estimate`` is held against: ``rtol max(1, max |x|) + atol``.
    error_estimate_method : str
        How ``error_estimate`` was obtained.
    """

    integrator: str
    steps: int
    rejected_steps: int | None
    rhs_evaluations: int | None
    jacobian_evaluations: int | None
    min_step: float | None
    min_step_source: str
    wall_time_s: float
    build_time_s: float
    rtol: float
    atol: float
    regularization: float
    law: str
    status: str
    horizon: float
    nonlinear_failures: int | None = None
    max_steps: int = 0
    messages: str = ""
    linear_solver: str = ""
    evaluation: str = ""
    factorizations: int | None = None
    factorization_kinds: dict[str, int] = dataclasses.field(default_factory=dict)
    linear_iterations: int | None = None
    error_estimate: float | None = None
    error_tolerance: float | None = None
    error_estimate_method: str = ""

    @property
    def accuracy_warning(self) -> str:
        """Empty, or why the run is not accurate (a fixed-step error estimate above tolerance).

        Returns
        -------
        str
        """
        if self.error_estimate is None or self.error_tolerance is None:
            return ""
        if self.error_estimate <= self.error_tolerance:
            return ""
        return (f"estimated error {self.error_estimate:.3g} exceeds the tolerance "
                f"{self.error_tolerance:.3g} ({self.error_estimate_method})")

    def to_dict(self) -> dict[str, Any]:
        """Return the statistics as JSON-ready data.

        Returns
        -------
        dict
        """
        return to_jsonable(dataclasses.asdict(self))


_ARRAYS = (
    "t", "x", "targets", "errors", "error_norm", "scale", "min_edge_length", "edge_lengths",
    "xi_norm", "control", "step_times", "step_scale", "step_min_edge_length", "edges",
)


@dataclass(frozen=True, eq=False)
class Trajectory:
    """A simulated closed-loop trajectory on an output grid.

    Attributes
    ----------
    t : ndarray, shape (T,)
        Output times.
    x : ndarray, shape (T, n, p)
        Positions (internal order: leaders first; see ``ids``).
    targets : ndarray, shape (T, n, p)
        Targets ``x*(t)`` (moving with the leaders when they move).
    errors : ndarray, shape (T, n)
        ``||e_i(t)|| = ||x_i(t) - x*_i(t)||`` per robot.
    error_norm : ndarray, shape (T,)
        Stacked 2-norm ``||e(t)|| = sqrt(sum_i ||e_i||^2)`` (``V = ||e||^2 / 2``).
    scale : ndarray, shape (T,)
        Formation scale ``S(t)``.
    min_edge_length : ndarray, shape (T,)
        Smallest ``||y_k(t)||`` over the edges.
    edge_lengths : ndarray, shape (T, m)
        ``||y_k(t)||``.
    xi_norm : ndarray, shape (T, m)
        Bearing errors ``||xi_k(t)|| = ||z_k(t) - z*_k||``.
    control : ndarray, shape (T, n)
        Control effort ``||u_i(t)||`` (zero for leaders).
    step_times : ndarray, shape (K,)
        Times at which ``S`` and the edge lengths were also checked: the
        integrator's own steps, or a dense-output grid (``step_source`` says which).
    step_scale : ndarray, shape (K,)
        ``S`` at ``step_times``.
    step_min_edge_length : ndarray, shape (K,)
        Smallest edge length at ``step_times``.
    step_source : str
        What ``step_times`` are.
    stats : SolverStats
        Solver statistics and settings.
    ids : tuple
        Spec ids in internal order.
    n_leaders : int
        Number of leaders (rows ``0 .. n_leaders-1``).
    edges : ndarray, shape (m, 2)
        Edges (internal indices, tail -> head).
    formation_name : str
        The formation's name.
    sha256 : str
        The spec's hash.
    moving_leaders : bool
        True when the leaders move.
    target_method : str
        How ``targets`` were obtained.
    """

    t: FloatArray
    x: FloatArray
    targets: FloatArray
    errors: FloatArray
    error_norm: FloatArray
    scale: FloatArray
    min_edge_length: FloatArray
    edge_lengths: FloatArray
    xi_norm: FloatArray
    control: FloatArray
    step_times: FloatArray
    step_scale: FloatArray
    step_min_edge_length: FloatArray
    step_source: str
    stats: SolverStats
    ids: tuple[Any, ...]
    n_leaders: int
    edges: IntArray
    formation_name: str
    sha256: str
    moving_leaders: bool
    target_method: str

    @property
    def n(self) -> int:
        """Number of robots."""
        return int(self.x.shape[1])

    @property
    def dimension(self) -> int:
        """The dimension p."""
        return int(self.x.shape[2])

    @property
    def final_error(self) -> float:
        """``||e(T)||`` at the last output time."""
        return float(self.error_norm[-1])

    def to_dict(self, arrays: bool = False) -> dict[str, Any]:
        """Return a JSON-ready summary (and optionally the arrays).

        Parameters
        ----------
        arrays : bool
            Include the time series.

        Returns
        -------
        dict
        """
        out: dict[str, Any] = {
            "formation": self.formation_name,
            "sha256": self.sha256,
            "ids": list(self.ids),
            "points": int(self.t.size),
            "horizon": float(self.t[-1]),
            "final_error": self.final_error,
            "min_edge_length": float(np.min(self.min_edge_length)),
            "max_scale": float(np.max(self.scale)),
            "step_source": self.step_source,
            "target_method": self.target_method,
            "stats": self.stats.to_dict(),
        }
        if arrays:
            out.update({name: getattr(self, name) for name in _ARRAYS})
        return to_jsonable(out)

    def save(self, path: str | Path) -> Path:
        """Save to a compressed ``.npz`` file (no pickled objects).

        Parameters
        ----------
        path : str or pathlib.Path
            The file; ``.npz`` is appended by NumPy if missing.

        Returns
        -------
        pathlib.Path
            The path written.
        """
        path = Path(path)
        if path.suffix != ".npz":
            path = path.with_name(path.name + ".npz")
        meta = {
            "format": _FORMAT,
            "stats": dataclasses.asdict(self.stats),
            "ids": list(self.ids),
            "n_leaders": self.n_leaders,
            "formation_name": self.formation_name,
            "sha256": self.sha256,
            "moving_leaders": self.moving_leaders,
            "target_method": self.target_method,
            "step_source": self.step_source,
        }
        arrays = {name: np.asarray(getattr(self, name)) for name in _ARRAYS}
        np.savez_compressed(path, meta=np.array(json.dumps(meta)), **arrays)
        return path

    @classmethod
    def load(cls, path: str | Path) -> Trajectory:
        """Load a trajectory saved by :meth:`save`.

        Parameters
        ----------
        path : str or pathlib.Path
            The ``.npz`` file.

        Returns
        -------
        Trajectory

        Raises
        ------
        SpecFileError
            If the file is missing or not a saved trajectory.
        """
        try:
            with np.load(Path(path), allow_pickle=False) as data:
                meta = json.loads(str(data["meta"]))
                arrays = {name: np.array(data[name]) for name in _ARRAYS}
        except (OSError, KeyError, ValueError) as exc:
            raise SpecFileError(f"not a bearingcert trajectory file ({exc})", file=str(path)) from None
        if meta.get("format") != _FORMAT:
            raise SpecFileError(f"unknown trajectory format {meta.get('format')!r}", file=str(path))
        return cls(
            stats=SolverStats(**meta["stats"]),
            ids=tuple(meta["ids"]),
            n_leaders=int(meta["n_leaders"]),
            formation_name=meta["formation_name"],
            sha256=meta["sha256"],
            moving_leaders=bool(meta["moving_leaders"]),
            target_method=meta["target_method"],
            step_source=meta["step_source"],
            **arrays,
        )

    def __repr__(self) -> str:
        """One line: formation, grid, sizes, error from start to end, solver status."""
        name = self.formation_name if len(self.formation_name) <= 80 else \
            self.formation_name[:77] + "..."
        status = self.stats.status if len(self.stats.status) <= 80 else \
            self.stats.status[:77] + "..."
        return (f"Trajectory({name!r}, {self.t.size} points over [{float(self.t[0]):g}, "
                f"{float(self.t[-1]):g}], n={self.n}, p={self.dimension}, "
                f"||e|| {float(self.error_norm[0]):.4g} -> {self.final_error:.4g}, "
                f"{self.stats.integrator} {status!r})")

    def _repr_html_(self) -> str:
        """A small table for notebooks: grid, error, smallest edge, largest input, solver."""
        import html

        u = np.asarray(self.control, dtype=float)[:, self.n_leaders:]
        rows = [("output grid", f"{self.t.size} points on [{float(self.t[0]):g}, "
                                f"{float(self.t[-1]):g}]"),
                ("robots", f"n = {self.n} ({self.n_leaders} leaders"
                           f"{', moving' if self.moving_leaders else ''}), p = {self.dimension}"),
                ("||e(t)||", f"{float(self.error_norm[0]):.4g} -> {self.final_error:.4g}"),
                ("smallest edge length", f"{float(np.min(self.min_edge_length)):.4g}"),
                ("largest input", f"{float(np.nanmax(u)):.4g}" if u.size else "n/a"),
                ("integrator", f"{self.stats.integrator}: {self.stats.status}, "
                               f"{self.stats.steps} steps, law {self.stats.law}")]
        body = "".join(f"<tr><th style='text-align:left'>{html.escape(k)}</th>"
                       f"<td style='text-align:left'>{html.escape(v)}</td></tr>" for k, v in rows)
        return (f"<div class='bearingcert-trajectory'><b>Trajectory of "
                f"{html.escape(self.formation_name)}</b><table>{body}</table></div>")

    def to_csv(self, path: str | Path) -> Path:
        """Write the run as CSV: time, positions, ``||e_i||``, ``||u_i||`` and ``||e||``.

        Columns ``t``; ``x1_<id>``, ``x2_<id>`` (``x3_<id>``) per robot (spec ids, leaders
        first); ``e_<id>`` = ``||e_i(t)||``; ``u_<id>`` = ``||u_i(t)||``;
        ``error_norm`` = ``||e(t)||``. Numbers are written with 17 significant digits,
        so :meth:`read_csv` (or any CSV reader) gets the same floats back.

        Parameters
        ----------
        path : str or pathlib.Path
            The file.

        Returns
        -------
        pathlib.Path

        Examples
        --------
        >>> import tempfile, os
        >>> from bearingcert.model import load_formation
        >>> from bearingcert.simulation import simulate
        >>> traj = simulate(load_formation("square"), horizon=1, points=11)
        >>> path = traj.to_csv(os.path.join(tempfile.mkdtemp(), "run.csv"))
        >>> back = Trajectory.read_csv(path)
        >>> bool(np.array_equal(back["x"], traj.x)), back["ids"]
        (True, ('1', '2', '3', '4'))
        """
        import csv

        path = Path(path)
        T, n, p = self.x.shape
        ids = [str(i) for i in self.ids]
        header = ["t"] + [f"x{d + 1}_{rid}" for rid in ids for d in range(p)]
        header += [f"e_{rid}" for rid in ids] + [f"u_{rid}" for rid in ids] + ["error_norm"]
        data = np.concatenate([np.asarray(self.t, float)[:, None],
                               np.asarray(self.x, float).reshape(T, n * p),
                               np.asarray(self.errors, float), np.asarray(self.control, float),
                               np.asarray(self.error_norm, float)[:, None]], axis=1)
        path.parent.mkdir(parents=True, exist_ok=True)
        with path.open("w", newline="", encoding="utf-8") as fh:
            writer = csv.writer(fh)
            writer.writerow(header)
            for row in data:
                writer.writerow([repr(float(v)) for v in row])
        return path

    @staticmethod
    def read_csv(path: str | Path) -> dict[str, Any]:
        """Read a file written by :meth:`to_csv`.

        Parameters
        ----------
        path : str or pathlib.Path
            The file.

        Returns
        -------
        dict
            ``t`` (T,), ``x`` (T, n, p), ``errors`` (T, n), ``control`` (T, n),
            ``error_norm`` (T,) and ``ids`` (the spec ids, as text).

        Raises
        ------
        SpecFileError
            If the file is missing or not in that layout.
        """
        import csv

        try:
            with Path(path).open(newline="", encoding="utf-8") as fh:
                rows = list(csv.reader(fh))
        except OSError as exc:
            raise SpecFileError(f"cannot read ({exc.strerror})", file=str(path)) from None
        if not rows or rows[0][:1] != ["t"] or rows[0][-1] != "error_norm":
            raise SpecFileError("not a bearingcert trajectory CSV (header 't, x1_<id>, ..., "
                                "error_norm')", file=str(path))
        header = rows[0]
        ids = tuple(h[2:] for h in header if h.startswith("e_"))
        n = len(ids)
        p = (len(header) - 2 - 2 * n) // max(n, 1)
        if n == 0 or p not in (2, 3) or len(header) != 2 + n * p + 2 * n:
            raise SpecFileError("not a bearingcert trajectory CSV (column count)", file=str(path))
        try:
            data = np.array([[float(v) for v in r] for r in rows[1:]], dtype=float)
        except ValueError as exc:
            raise SpecFileError(f"not a number ({exc})", file=str(path)) from None
        data = data.reshape(-1, len(header))
        T = data.shape[0]
        k = 1 + n * p
        return {"t": data[:, 0], "x": data[:, 1:k].reshape(T, n, p),
                "errors": data[:, k:k + n], "control": data[:, k + n:k + 2 * n],
                "error_norm": data[:, -1], "ids": ids}
