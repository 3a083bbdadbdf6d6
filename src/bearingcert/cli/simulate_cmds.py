"""``bearingcert simulate``: integrate the closed loop and check the assumptions along it."""

from __future__ import annotations

import sys
import time
import warnings
from typing import Annotated, Any

import typer

from bearingcert.cli.common import SPEC_HELP, emit_json, handle_errors
from bearingcert.errors import IntegrationError, NumericalApproximationWarning
from bearingcert.fileio import read_positions
from bearingcert.formatting import number

__all__ = ["register", "simulation_summary", "summary_exit_code"]


def simulation_summary(traj: Any, report: Any) -> dict[str, Any]:
    """The JSON document of ``bearingcert simulate --json``.

    Parameters
    ----------
    traj : Trajectory
        The trajectory.
    report : TrajectoryReport
        Its analysis.

    Returns
    -------
    dict
    """
    st = traj.stats
    return {
        "formation": traj.formation_name,
        "initial_error": float(traj.error_norm[0]),
        "final_error": report.final_error,
        "max_error_after_transient": report.max_error_after_transient,
        "empirical_rate": report.empirical_rate,
        "settling_time": report.settling_time,
        "converged": report.converged,
        "bounded": report.bounded,
        "moving_leaders": report.moving_leaders,
        "max_sq_error_last_half": report.max_sq_error_last_half,
        "assumption1_holds": report.assumption1_holds,
        "assumption1_method": report.assumption1_method,
        "assumption2_holds": report.assumption2_holds,
        "assumption2_first_violation": report.assumption2_first_violation,
        "assumption4_holds": report.assumption4_holds,
        "min_edge_length": report.min_edge_length,
        "max_scale": report.max_scale,
        "S0": report.S0,
        "sigma": report.sigma,
        "sigma_source": report.sigma_source,
        "integrator": st.integrator,
        "steps": st.steps,
        "rejected_steps": st.rejected_steps,
        "rhs_evaluations": st.rhs_evaluations,
        "jacobian_evaluations": st.jacobian_evaluations,
        "min_step": st.min_step,
        "wall_time_s": st.wall_time_s,
        "evaluation": st.evaluation,
        "rtol": st.rtol,
        "atol": st.atol,
        "horizon": st.horizon,
        "law": st.law,
        "regularization": st.regularization,
        "status": st.status,
        "error_estimate": st.error_estimate,
        "error_tolerance": st.error_tolerance,
        "accuracy_warning": st.accuracy_warning or None,
        "step_source": traj.step_source,
        "per_robot_final_error": {str(i): float(e) for i, e in zip(traj.ids, traj.errors[-1])},
    }


def summary_exit_code(report: Any, stats: Any = None) -> int:
    """Exit code of ``simulate``: 0 holds, 1 fails, 3 inconclusive.

    Parameters
    ----------
    report : TrajectoryReport
        The analysis.
    stats : SolverStats, optional
        The run's statistics: a fixed-step run whose estimated error exceeds its
        tolerance (``stats.accuracy_warning``) is inconclusive (3) whatever it shows.

    Returns
    -------
    int
        3 when the run is not accurate (``stats``); 1 when an assumption fails
        or the run neither converged (fixed leaders) nor stayed bounded (moving
        leaders); 3 when Assumption 1 is inconclusive and nothing failed; else 0.
    """
    if stats is not None and getattr(stats, "accuracy_warning", ""):
        return 3
    ok = report.bounded if report.moving_leaders else report.converged
    if not ok or not report.assumption2_holds or not report.assumption4_holds:
        return 1
    if report.assumption1_holds is False:
        return 1
    if report.assumption1_holds is None:
        return 3
    return 0


class _Progress:
    """Progress of a long simulation on stderr: simulated time reached, steps, rate.

    On a terminal, a rich progress bar that appears after one second; otherwise
    (a log, a pipe) a plain line every :attr:`LINE_EVERY` seconds, the first
    after that long, so short runs print nothing. ``live`` is the simulator's
    :attr:`~bearingcert.simulation.Simulator.live` (the steps taken so far).
    """

    #: Seconds between plain lines (and before the first).
    LINE_EVERY = 5.0

    def __init__(self, live: dict[str, float] | None = None) -> None:
        self.start = time.perf_counter()
        self.live = live if live is not None else {}
        self.bar: Any = None
        self.task: Any = None
        self.last_line = self.start
        self.tty = sys.stderr.isatty()

    def text(self, t: float, horizon: float) -> str:
        """``t = 3.2 / 10, 12,345 steps, 4,100 steps/s, 0.8 s simulated per s``."""
        wall = max(time.perf_counter() - self.start, 1e-9)
        steps = int(self.live.get("steps", 0))
        return (f"t = {t:.4g} / {horizon:.4g}, {steps:,} steps, {steps / wall:,.0f} steps/s, "
                f"{t / wall:.3g} s simulated per s")

    def __call__(self, t: float, horizon: float) -> None:
        now = time.perf_counter()
        if not self.tty:
            if now - self.last_line >= self.LINE_EVERY:
                self.last_line = now
                print(f"bearingcert: simulating: {self.text(t, horizon)}", file=sys.stderr,
                      flush=True)
            return
        if self.bar is None:
            if now - self.start < 1.0:
                return
            from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

            from bearingcert.cli.common import err_console

            self.bar = Progress(TextColumn("simulating"), BarColumn(),
                                TextColumn("{task.fields[info]}"), TimeElapsedColumn(),
                                console=err_console(), transient=True)
            self.bar.start()
            self.task = self.bar.add_task("sim", total=horizon, info="")
        self.bar.update(self.task, completed=t, info=self.text(t, horizon))

    def close(self) -> None:
        if self.bar is not None:
            self.bar.stop()


def register(app: typer.Typer) -> None:
    """Add ``simulate`` to ``app``.

    Parameters
    ----------
    app : typer.Typer
        The application.
    """

    @app.command()
    @handle_errors
    def simulate(
        spec: Annotated[str, typer.Argument(help=SPEC_HELP)] = "paper-case1",
        horizon: Annotated[float | None, typer.Option(help="Final time.")] = None,
        integrator: Annotated[str | None, typer.Option(
            help="cvodes (default: CasADi's CVODES for small formations, scikit-sundae's "
            "CVODE for large ones), casadi-cvodes, cvode, idas, rk or collocation.")] = None,
        law: Annotated[str | None, typer.Option(help="compensated (default) or plain (b = 0).")]
        = None,
        points: Annotated[int | None, typer.Option(help="Output grid points.")] = None,
        rtol: Annotated[float | None, typer.Option(help="Relative tolerance.")] = None,
        atol: Annotated[float | None, typer.Option(help="Absolute tolerance.")] = None,
        regularization: Annotated[float | None, typer.Option(
            help="eps of xi/(||xi||^2+eps); 0 is the paper's exact law.")] = None,
        max_steps: Annotated[int | None, typer.Option(help="Step limit.")] = None,
        newton: Annotated[str | None, typer.Option(
            help="CVODES/IDAS linear algebra: direct or gmres.")] = None,
        jit: Annotated[str | None, typer.Option(
            help="Compile the right-hand side to C (same numbers, cached on disk): auto "
            "(default: when cached, or once this process has spent 0.5 s on the closed loop), "
            "always or never.")] = None,
        x0: Annotated[str | None, typer.Option(
            "--x0", help="Initial positions replacing the spec's: a .json, .csv or .npy file "
            "with n or n_f rows of p coordinates.")] = None,
        out: Annotated[str | None, typer.Option(help="Save the trajectory (.npz).")] = None,
        json_: Annotated[bool, typer.Option("--json", help="Print a JSON summary.")] = False,
        implementation: Annotated[str | None, typer.Option(
            help="continuous (law (3), default) or sampled (the spec's implementation: "
            "section: sample period, bearing noise and bias, delay, saturation).")] = None,
        impl: Annotated[list[str] | None, typer.Option(
            help="Override an implementation: field, KEY=VALUE (repeatable), e.g. "
            "--impl period=0.02 --impl noise=0.0175.")] = None,
    ) -> None:
        """Simulate the closed loop; exit 0 converged with assumptions holding, 1 not,
        2 bad input, 3 integration failure or inconclusive check."""
        from bearingcert.checks.trajectory import analyze_trajectory
        from bearingcert.simulation import Simulator
        from bearingcert.model import load_formation

        f = load_formation(spec)
        start = None if x0 is None else read_positions(x0)
        if implementation is not None or impl:  # the logic is in bearingcert.implementation
            from bearingcert.implementation.command import sampled_command

            res = sampled_command(f, implementation, impl, x0=start, out=out, simulation=dict(
                horizon=horizon, integrator=integrator, law=law, points=points, rtol=rtol,
                atol=atol, regularization=regularization, max_steps=max_steps, newton=newton,
                jit=jit))
            if res is not None:
                summary = {**simulation_summary(res.trajectory, res.report),
                           "implementation": res.figures}
                if json_:
                    emit_json(summary)
                else:
                    _print_summary(summary)
                    sys.stdout.write(res.text)
                raise typer.Exit(summary_exit_code(res.report))
        sim = Simulator(f, horizon=horizon, integrator=integrator, law=law, points=points,
                        rtol=rtol, atol=atol, regularization=regularization,
                        max_steps=max_steps, newton=newton, jit=jit)
        progress = _Progress(sim.live)
        try:
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always", NumericalApproximationWarning)
                traj = sim.run(start, chunks=20, progress=progress)
            _print_warnings(caught)
        except IntegrationError as err:
            progress.close()
            partial = getattr(err, "partial", None)
            if out and partial is not None:
                partial.save(out)
            if json_:
                emit_json({"formation": f.name, "status": err.reason, "failure_time": err.time,
                           "integrator": integrator or f.simulation.integrator,
                           "regularization": f.simulation.regularization
                           if regularization is None else regularization})
            raise
        progress.close()
        report = analyze_trajectory(traj, f)
        if out:
            traj.save(out)
        summary = simulation_summary(traj, report)
        code = summary_exit_code(report, traj.stats)
        if json_:
            emit_json(summary)
        else:
            _print_summary(summary)
        raise typer.Exit(code)


def _print_warnings(caught: list) -> None:
    """Print the simulation's numerical warnings as one line each; re-issue any other."""
    for w in caught:
        if issubclass(w.category, NumericalApproximationWarning):
            print(f"bearingcert: warning: {w.message}", file=sys.stderr)
        else:  # pragma: no cover - passed on unchanged
            warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)


def _fmt(v: Any) -> str:
    return number(v, floats_only=True)


def _print_summary(s: dict[str, Any]) -> None:
    lines = [
        f"{s['formation']}: {s['integrator']} over [0, {_fmt(s['horizon'])}], law {s['law']}, "
        f"eps = {_fmt(s['regularization'])}: {s['status']}",
        f"  steps {s['steps']}, rhs {s['rhs_evaluations']}, jacobian "
        f"{s['jacobian_evaluations']}, integrator time {s['wall_time_s']:.3g} s",
        *([f"  NOT ACCURATE: {s['accuracy_warning']}; the trajectory and the checks below "
           "are not evidence"] if s.get("accuracy_warning") else []),
        f"  ||e||: final {_fmt(s['final_error'])}, max after transient "
        f"{_fmt(s['max_error_after_transient'])}, rate {_fmt(s['empirical_rate'])}, settling "
        f"{_fmt(s['settling_time'])}; "
        + (f"bounded: {s['bounded']}" if s["moving_leaders"] else f"converged: {s['converged']}"),
        f"  Assumption 1: {_fmt(s['assumption1_holds'])} ({s['assumption1_method']})",
        f"  Assumption 2: {s['assumption2_holds']} (max S = {_fmt(s['max_scale'])}, "
        f"S0 = {_fmt(s['S0'])})",
        f"  Assumption 4: {s['assumption4_holds']} (min edge length "
        f"{_fmt(s['min_edge_length'])}, sigma = {_fmt(s['sigma'])}, {s['sigma_source']})",
    ]
    sys.stdout.write("\n".join(lines) + "\n")
