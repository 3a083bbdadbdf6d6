"""``bearingcert campaign``: Monte Carlo campaigns on Dask, and replays of their samples."""

from __future__ import annotations

import inspect
import sys
import time
from typing import Annotated, Any

import typer

from bearingcert.cli.common import SPEC_HELP, emit_json, handle_errors
from bearingcert.formatting import number

__all__ = ["register", "CampaignProgress"]


class CampaignProgress:
    """Progress on stderr: samples done, rate and estimated time left.

    Called as ``progress(done, total)`` by :func:`bearingcert.campaigns.campaign`
    (at the start and after every batch). On a terminal, a rich progress bar;
    otherwise (a log, a pipe, CI) plain lines, ``bearingcert: campaign: 10/40
    samples (25 %) ...``: the first call, then whenever another
    :attr:`LINE_FRACTION` of the samples is done or :attr:`LINE_EVERY` seconds
    have passed, and the last.

    Parameters
    ----------
    tty : bool, optional
        Draw the bar (default: when stderr is a terminal).
    """

    #: Seconds between plain lines at most (when a batch finishes).
    LINE_EVERY = 5.0
    #: A plain line at least every this fraction of the samples.
    LINE_FRACTION = 0.1

    def __init__(self, tty: bool | None = None) -> None:
        self.bar: Any = None
        self.task: Any = None
        self.start = time.perf_counter()
        self.first: int | None = None
        self.tty = sys.stderr.isatty() if tty is None else bool(tty)
        self.last_line: tuple[int, float] | None = None

    def _rate(self, done: int, total: int) -> tuple[float, float | None]:
        elapsed = time.perf_counter() - self.start
        new = done - (self.first or 0)
        rate = new / elapsed if elapsed > 0 and new > 0 else 0.0
        return rate, ((total - done) / rate if rate > 0 else None)

    def _line(self, done: int, total: int) -> None:
        now = time.perf_counter()
        if self.last_line is not None and done < total:
            last_done, last_time = self.last_line
            if (done - last_done < self.LINE_FRACTION * total
                    and now - last_time < self.LINE_EVERY):
                return
        if self.last_line is not None and done == self.last_line[0]:
            return
        self.last_line = (done, now)
        rate, eta = self._rate(done, total)
        text = f"campaign: {done}/{total} samples ({100 * done / max(total, 1):.0f} %)"
        if self.first:
            text += f", {self.first} from an earlier run"
        if rate:
            text += f", {rate:.3g} samples/s"
        if eta is not None and done < total:
            text += f", about {eta:.0f} s left"
        print(f"bearingcert: {text}", file=sys.stderr, flush=True)

    def __call__(self, done: int, total: int) -> None:
        if self.first is None:
            self.first = done
            self.start = time.perf_counter()
        if not self.tty:
            self._line(done, total)
            return
        if self.bar is None:
            from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn

            from bearingcert.cli.common import err_console

            self.bar = Progress(TextColumn("campaign"), BarColumn(), MofNCompleteColumn(),
                                TextColumn("samples  {task.fields[rate]}  {task.fields[eta]}"),
                                console=err_console(), transient=True)
            self.bar.start()
            self.task = self.bar.add_task("campaign", total=total, rate="", eta="")
        rate, eta = self._rate(done, total)
        self.bar.update(self.task, completed=done,
                        rate=f"{rate:.1f}/s" if rate else "",
                        eta="" if eta is None else f"{eta:.0f} s left")

    def close(self) -> None:
        """Remove the bar."""
        if self.bar is not None:
            self.bar.stop()


def _fmt(v: Any, digits: int = 4) -> str:
    return number(v, digits, floats_only=True)


def _radius(r: float | None) -> str:
    return _fmt(r, 6) if r else "none"


def _print_summary(result: Any) -> None:
    from bearingcert.campaigns.axes import MODEL_AXES

    plan = result.plan
    cr = result.certified_radius
    lines = [f"{plan.name}: {result.n_samples} samples, {len(plan.radii)} radii, "
             f"{len(plan.models)} gain/speed/parameter point(s), law {plan.law}, horizon "
             f"{_fmt(plan.settings.horizon)}",
             f"  {result.headline}",
             f"  certified radius: ball (proof) {_radius(cr['ball']['radius'])}; corrected paper "
             f"{_radius(cr['paper']['radius'])}, sharpened {_radius(cr['sharpened']['radius'])} "
             "(conditional on no sliding)"]
    if not cr["ball"]["holds"]:
        lines.append(f"  ({cr['ball']['reason']})")
    lines.append("  level  ||e(0)||   point             n   p      95% CI            certified")
    for lv in result.levels:
        # the level table's parts of every model axis, comma separated
        point = ",".join(p.replace(" ", ",") for axis in MODEL_AXES
                         for p in axis.point_parts(plan, lv, False))
        if lv.implementation is not None:
            point = f"I{lv.implementation}:" + point
        lines.append(f"  L{lv.index:<5d}{lv.radius:<11.4g}{point:<18.18s}{lv.n:<4d}{lv.p:<7.3f}"
                     f"[{lv.ci[0]:.3f}, {lv.ci[1]:.3f}]    {lv.certified}"
                     + (f"  VIOLATIONS {lv.violations}" if lv.violations else ""))
    if result.implementation:
        from bearingcert.campaigns.result import IMPLEMENTATION_EVIDENCE

        lines.append("  implementation levels (sampled-data, pooled over the radii):")
        lines.append("  level  controller                          n   P(conv)  P(bounded)  "
                     "ultimate ||e|| p50 [p5, p95]   sat. duty")
        for im in result.implementation:
            u = im.ultimate_error
            tag = f"I{im.implementation}" + (f"/m{im.model}" if len(plan.models) > 1 else "")
            floor = f"{_fmt(u['p50'], 3)} [{_fmt(u['p5'], 3)}, {_fmt(u['p95'], 3)}]"
            lines.append(f"  {tag:<7s}{im.label:<36.36s}{im.n:<4d}{im.p_converged:<9.3f}"
                         f"{im.p_bounded:<12.3f}{floor:<32s}{_fmt(im.saturation_duty_cycle, 3)}")
        lines.append(f"  ({IMPLEMENTATION_EVIDENCE})")
    for w in result.worst[:8]:
        lines.append(f"  worst {w.id}: {w.why}")
        for c in w.commands:
            lines.append(f"    {c}")
    if result.files:
        lines.append("  files: " + ", ".join(str(p) for p in result.files.values()))
    sys.stdout.write("\n".join(lines) + "\n")


def _with_axis_options(command: Any) -> Any:
    """``command`` with every registered axis's options
    (:attr:`~bearingcert.campaigns.axes.base.Axis.cli_options`) in its signature, after
    ``samples`` (typer reads the signature; the command takes them as ``**axis_values``)."""
    from bearingcert.campaigns.axes import AXES
    from bearingcert.errors import ArgumentError

    params = [p for p in inspect.signature(command).parameters.values()
              if p.kind is not inspect.Parameter.VAR_KEYWORD]
    taken = {p.name for p in params}
    added = []
    for axis in AXES:
        for opt in axis.cli_options:
            if opt.name in taken:
                raise ArgumentError(f"campaign axis {axis.name!r}: its option {opt.name!r} is "
                                    "taken")
            taken.add(opt.name)
            added.append(inspect.Parameter(
                opt.name, inspect.Parameter.POSITIONAL_OR_KEYWORD, default=None,
                annotation=Annotated[opt.annotation, typer.Option(help=opt.help)]))
    at = [p.name for p in params].index("samples") + 1
    command.__signature__ = inspect.Signature(params[:at] + added + params[at:])
    return command


def register(app: typer.Typer) -> None:
    """Add ``campaign`` to ``app``.

    Parameters
    ----------
    app : typer.Typer
        The application.
    """

    @app.command()
    @handle_errors
    @_with_axis_options
    def campaign(
        spec: Annotated[str, typer.Argument(help=SPEC_HELP)] = "paper-case1",
        samples: Annotated[int | None, typer.Option(
            help="Exactly N starts per gain/speed/parameter point (and implementation level), "
            "spread over the radii as evenly as possible.")] = None,
        sampling: Annotated[str | None, typer.Option(
            help="sphere (||e(0)|| = r, default) or ball (||e(0)|| <= r).")] = None,
        horizon: Annotated[float | None, typer.Option(help="Simulated time per sample.")] = None,
        seed: Annotated[int | None, typer.Option(help="Seed of every random draw.")] = None,
        batch_size: Annotated[int | None, typer.Option(help="Samples per task and file.")] = None,
        scheduler: Annotated[str, typer.Option(
            help="local (a LocalCluster sized to the machine), none (in-process), or a Dask "
            "scheduler's address.")] = "local",
        workers: Annotated[int | None, typer.Option(help="Workers of the local cluster.")] = None,
        out: Annotated[str, typer.Option(help="Campaigns directory (OUT/<name>/).")]
        = "campaigns",
        fresh: Annotated[bool, typer.Option(
            "--fresh", help="Discard an earlier, different campaign in OUT/<name>/.")] = False,
        no_report: Annotated[bool, typer.Option(
            "--no-report", help="Write campaign.json and the samples only.")] = False,
        replay: Annotated[str | None, typer.Option(
            help="Run sample ID of the campaign in OUT again and compare it with its record.")]
        = None,
        json_: Annotated[bool, typer.Option("--json", help="Print the JSON summary.")] = False,
        **axis_values: Any,
    ) -> None:
        """Run a Monte Carlo campaign: convergence probability per radius (exact 95 % intervals)
        beside the certified radius; exit 0 every certified start behaved as proven, 1 one
        contradicted the proof, 2 bad input, 3 some certified starts could not be confirmed.
        Every axis's options come from the axis
        (:attr:`~bearingcert.campaigns.axes.base.Axis.cli_options`, read by its ``from_cli``)."""
        from bearingcert.campaigns import campaign as run_campaign
        from bearingcert.campaigns import replay as run_replay
        from bearingcert.campaigns.axes import AXES
        from bearingcert.model.spec import CampaignSpec
        from bearingcert.model import load_formation

        f = load_formation(spec)
        if replay is not None:
            rep = run_replay(replay, out, f)
            if json_:
                emit_json(rep.to_dict())
            else:
                r = rep.record
                sys.stdout.write(
                    f"{rep.id}: {r['outcome']} ({r['reason']}); ||e(0)|| = {r['e0']:.6g}, "
                    f"final {_fmt(r['final_error'])}, peak {_fmt(r['peak_error'])}, steps "
                    f"{r['steps']}\n  "
                    + ("reproduced the stored record exactly" if rep.reproduced else
                       "no stored record to compare with" if rep.stored is None else
                       "DIFFERS from the stored record in: " + ", ".join(rep.differences))
                    + "".join(f"\n  {k}: {v}" for k, v in rep.files.items()) + "\n")
            raise typer.Exit(0 if rep.reproduced else 1)
        overrides: dict[str, Any] = {
            "samples": samples, "sampling": sampling, "horizon": horizon, "seed": seed,
            "batch_size": batch_size}
        options = f.spec.campaign or CampaignSpec()
        for axis in AXES:
            options, extra = axis.from_cli({o.name: axis_values.get(o.name)
                                            for o in axis.cli_options}, options)
            overrides.update(extra)
        progress = CampaignProgress()
        try:
            result = run_campaign(f, options, out=out, scheduler=scheduler, workers=workers,
                                  fresh=fresh, report=not no_report, progress=progress,
                                  **overrides)
        finally:
            progress.close()
        if result.violations:
            print(f"bearingcert: {result.headline}", file=sys.stderr)
        if json_:
            emit_json(result.to_dict())
        else:
            _print_summary(result)
        raise typer.Exit(result.exit_code)
