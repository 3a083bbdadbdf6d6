"""The library's entry points: :func:`campaign` and :func:`replay`.

A campaign's directory ``OUT/<name>/`` holds:

* ``campaign-plan.json``: the plan (what a resume and a replay read back);
* ``samples/batch-NNNNNN.parquet``: the raw records, one atomic file per
  batch, written as each batch finishes; ``samples.parquet``: all of them;
* ``campaign.json``, ``campaign.html``, ``campaign.pdf``: the summary and the report;
* ``timing.json``: how it ran (scheduler, workers, batches computed and reused, the wall
  times, each sample's wall time and its worker's CPU time, all of it and in
  ``Simulator.run``): the one file that differs between two runs of the
  same campaign; every other file depends only on the spec, the options and the seed;
* ``worst/<id>.x0.json`` and ``worst/<id>.spec.json``: each worst case's
  followers' start (``n_f`` rows) and the spec of its gain / speed /
  parameter point with the campaign's simulation settings, so that
  ``bearingcert simulate worst/<id>.spec.json --x0 worst/<id>.x0.json``
  integrates it again (``simulate`` splits the run into 20 pieces for its
  progress bar, so it agrees to the integrator's tolerance);
  ``bearingcert campaign SPEC --out OUT --replay <id>`` reproduces the record exactly;
* ``replay/<id>.npz``: a replayed trajectory.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import shlex
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from bearingcert.campaigns.axes import GAINS
from bearingcert.campaigns.certified import ball_gain_threshold, paper_kappa
from bearingcert.campaigns.result import CampaignResult, ReplayResult, WorstCase
from bearingcert.campaigns.execution import ExecutionReport, execute
from bearingcert.campaigns.plan import PLAN_FILE, CampaignPlan, level_formation, plan_campaign
from bearingcert.campaigns.store import batch_path, read_batch, write_batch
from bearingcert.campaigns.worker import model_runtime, simulate_sample
from bearingcert.campaigns.spec import resolve_campaign
from bearingcert.campaigns.stats import select_worst, summarize_implementation, summarize_levels
from bearingcert.errors import ArgumentError
from bearingcert.fileio import atomic_write
from bearingcert.jsonutil import dumps
from bearingcert.model.formation import Formation
from bearingcert.model.loader import DEFAULT_FORMATION, FormationLike, as_formation
from bearingcert.model.spec import CampaignSpec

__all__ = ["campaign", "replay", "campaign_dir", "CAMPAIGN_FILES", "TIMING_FILE",
           "TIMING_FORMAT"]

#: The summary and report files of a campaign, by format.
CAMPAIGN_FILES: dict[str, str] = {"json": "campaign.json", "html": "campaign.html",
                                  "pdf": "campaign.pdf"}
#: The execution record of a campaign's directory: everything that differs run to run.
TIMING_FILE = "timing.json"
#: Format tag of ``timing.json``.
TIMING_FORMAT = "bearingcert-campaign-timing-1"


def campaign_dir(out: str | os.PathLike[str], name: str) -> Path:
    """The directory of a formation's campaign: ``out/<name>`` (a safe file name).

    Parameters
    ----------
    out : str or path-like
        The campaigns directory.
    name : str
        The formation's name.

    Returns
    -------
    pathlib.Path

    Examples
    --------
    >>> campaign_dir("campaigns", "paper-case1").as_posix()
    'campaigns/paper-case1'
    """
    import re

    slug = re.sub(r"[^A-Za-z0-9._-]+", "-", name).strip("-.")[:100] or "formation"
    return Path(out) / slug


def campaign(
    formation: FormationLike | None = None,
    options: CampaignSpec | None = None,
    *,
    out: str | os.PathLike[str] | None = None,
    scheduler: str = "local",
    workers: int | None = None,
    fresh: bool = False,
    report: bool = True,
    progress: Callable[[int, int], None] | None = None,
    lambda_lower: float | None = None,
    **overrides: Any,
) -> CampaignResult:
    """Run a Monte Carlo campaign: the empirical basin of attraction beside the certified one.

    Parameters
    ----------
    formation : Formation or str or path-like, optional
        A formation, a spec file or a shipped formation's name (default the
        shipped default formation).
    options : CampaignSpec, optional
        Replaces the spec's ``campaign`` section.
    out : str or path-like, optional
        The campaigns directory: the samples stream to ``out/<name>/`` as
        batches finish, a rerun with the same options resumes there, and the
        report is written there. None keeps everything in memory.
    scheduler : str
        ``"local"`` (a Dask ``LocalCluster`` of single-threaded processes),
        ``"none"`` (in-process) or a Dask scheduler's address.
    workers : int, optional
        Size of the local cluster; default the CPUs available.
    fresh : bool
        Discard an earlier, different campaign in ``out/<name>/`` instead of refusing.
    report : bool
        Write ``campaign.html`` and ``campaign.pdf`` (with ``out``).
    progress : callable, optional
        ``progress(samples_done, samples_total)`` after every batch; an
        exception it raises stops the campaign (the finished batches are kept).
    lambda_lower : float, optional
        A proven lower bound of ``lambda_min(B_ff)``; default from the rigidity analysis.
    **overrides
        Any campaign option (``samples``, ``radii``, ``gains``, ``speed_factors``,
        ``sampling``, ``seed``, ``batch_size``, ``horizon`` ...); keywords win
        over ``options``.

    Returns
    -------
    CampaignResult

    Raises
    ------
    ArgumentError
        For a bad option, or an ``out`` directory that holds another campaign.
    SpecError
        For a bad spec.

    Examples
    --------
    >>> r = campaign("square", scheduler="none", samples=4, radii=[0.3], horizon=2)
    >>> r.levels[0].n, r.levels[0].converged, r.exit_code
    (4, 4, 0)
    >>> r.certified_radius["ball"]["holds"], sum(x["certified"] for x in r.records)
    (True, 4)
    """
    f = as_formation(formation, default=DEFAULT_FORMATION)
    opts = resolve_campaign(f, options, **overrides)
    plan = plan_campaign(f, opts, lambda_lower)
    cdir = None if out is None else campaign_dir(out, f.name)
    ex = execute(plan, campaign_dir=cdir, scheduler=scheduler, workers=workers,
                 progress=progress, fresh=fresh)
    records = ex.records
    levels = summarize_levels(plan, records)
    implemented = summarize_implementation(plan, records)
    worst = _worst_cases(plan, records, cdir, out)
    boundaries = _gain_boundaries(f, plan)
    execution = {"batches_computed": ex.computed, "batches_reused": ex.reused,
                 "scheduler": ex.scheduler, "workers": ex.workers,
                 "wall_time_s": ex.wall_time_s,
                 "sample_time_s": float(sum(ex.sample_times.values())),
                 "sample_cpu_s": float(sum(ex.sample_cpu_s.values())),
                 "simulation_cpu_s": float(sum(ex.simulation_cpu_s.values())),
                 "write_cpu_s": ex.write_cpu_s,
                 "samples_per_s": (len(ex.sample_times) / ex.wall_time_s
                                   if ex.wall_time_s > 0 and ex.computed else None)}
    result = CampaignResult(plan=plan, levels=levels, worst=tuple(worst), records=records,
                            gain_boundaries=tuple(boundaries), execution=execution,
                            campaign_dir=cdir, implementation=implemented)
    if cdir is not None:
        files = _write_outputs(result, cdir, report, ex)
        result = dataclasses.replace(result, files=files)
    return result


def _timing(result: CampaignResult, cdir: Path, ex: ExecutionReport) -> dict[str, Any]:
    """``timing.json``: this run's execution, and every sample's wall time and worker CPU
    time, all of it and in the run (those of the batches an earlier run of the same plan
    computed kept from its ``timing.json``)."""
    maps = {"sample_wall_time_s": ex.sample_times, "sample_cpu_s": ex.sample_cpu_s,
            "sample_simulation_cpu_s": ex.simulation_cpu_s}
    times: dict[str, dict[str, float]] = {key: {} for key in maps}
    try:
        old = json.loads((cdir / TIMING_FILE).read_text(encoding="utf-8"))
        if old.get("config_hash") == result.plan.config_hash:
            for key in maps:
                times[key].update(old.get(key) or {})
    except (OSError, ValueError, AttributeError):
        pass
    ids = [r["id"] for r in result.records]
    out = {"format": TIMING_FORMAT, "config_hash": result.plan.config_hash,
           "execution": dict(result.execution)}
    for key, now in maps.items():
        times[key].update(now)
        out[key] = {i: times[key][i] for i in ids if i in times[key]}
    return out


def _write_outputs(result: CampaignResult, cdir: Path, report: bool,
                   ex: ExecutionReport) -> dict[str, Path]:
    plan = result.plan
    files: dict[str, Path] = {}
    files["samples"] = write_batch(cdir / "samples.parquet", result.records,
                                   plan.parameter_names, plan.config_hash, -1)
    # the summary without the wall-clock figures: those go to timing.json
    files["json"] = atomic_write(cdir / CAMPAIGN_FILES["json"],
                                 dumps(result.to_dict(timings=False)) + "\n")
    files["timing"] = atomic_write(cdir / TIMING_FILE,
                                   dumps(_timing(result, cdir, ex)) + "\n")
    if report:
        from bearingcert.campaigns.report import render_campaign_html, render_campaign_pdf

        files["html"] = atomic_write(cdir / CAMPAIGN_FILES["html"], render_campaign_html(result))
        files["pdf"] = atomic_write(cdir / CAMPAIGN_FILES["pdf"], render_campaign_pdf(result))
    return files


def _worst_cases(plan: CampaignPlan, records: Any, cdir: Path | None,
                 out: str | os.PathLike[str] | None) -> list[WorstCase]:
    out_list = []
    f_cache: dict[int, dict[str, Any]] = {}
    for rec, why in select_worst(records, plan.moving_leaders):
        summary = {k: v for k, v in rec.items() if k != "x0"}
        if cdir is None:
            out_list.append(WorstCase(rec["id"], why, summary))
            continue
        m = int(rec["model"])
        if m not in f_cache:
            fm = level_formation(plan.spec, plan.models[m].to_dict(), plan.settings.model_dump(),
                                 plan.source)
            f_cache[m] = fm.spec.model_dump(mode="json", exclude_none=True)
        nf = len(rec["x0"]) // int(plan.spec["dimension"])
        x0 = np.asarray(rec["x0"], dtype=float).reshape(nf, int(plan.spec["dimension"]))
        x0_file = atomic_write(cdir / "worst" / f"{rec['id']}.x0.json",
                               json.dumps(x0.tolist()) + "\n")
        spec_file = atomic_write(cdir / "worst" / f"{rec['id']}.spec.json",
                                 json.dumps(f_cache[m], indent=2) + "\n")
        commands = (
            f"bearingcert simulate {shlex.quote(str(spec_file))} --x0 {shlex.quote(str(x0_file))}"
            f"{_sampled_flags(plan, rec)}",
            f"bearingcert campaign {shlex.quote(plan.source)} --out {shlex.quote(str(out))} "
            f"--replay {rec['id']}",
        )
        out_list.append(WorstCase(rec["id"], why, summary, str(x0_file), str(spec_file), commands))
    return out_list


def _sampled_flags(plan: CampaignPlan, rec: dict[str, Any]) -> str:
    """``simulate``'s flags that run a sampled-data sample's controller (empty for the
    continuous law's samples)."""
    if rec.get("implementation") is None:
        return ""
    level = plan.implementations[int(rec["implementation"])]
    values = {**level.to_dict(), "seed": rec["noise_seed"]}
    values.pop("index")
    return " --implementation sampled" + "".join(
        f" --impl {k}={'null' if v is None else repr(v)}" for k, v in values.items())


def _gain_boundaries(formation: Formation, plan: CampaignPlan) -> list[dict[str, Any]]:
    if not GAINS.varies(plan):
        return []
    from bearingcert.gains.apriori import ball_edge_data

    data = ball_edge_data(formation.targets, formation.edges, formation.n_leaders,
                          targets_exact=formation.targets_exact)
    theorem = 2 if formation.moving_leaders else 1
    radii = list(plan.radii)
    if len(radii) > 4:
        radii = [radii[int(round(k * (len(radii) - 1) / 3))] for k in range(4)]
    out = []
    for r in radii:
        kp = paper_kappa(data, r, plan.lambda_lower, "paper", theorem)
        ks = paper_kappa(data, r, plan.lambda_lower, "sharpened", theorem)
        ab = ball_gain_threshold(plan.nominal, r) if plan.model_proofs[0].holds else math.inf
        out.append({"radius": r, "kappa_paper": kp if math.isfinite(kp) else None,
                    "kappa_sharpened": ks if math.isfinite(ks) else None,
                    "a_ball": ab if math.isfinite(ab) else None})
    return out


def _parse_id(sample_id: str) -> tuple[int, int]:
    text = str(sample_id).strip()
    try:
        level, index = text.removeprefix("L").split("-", 1)
        return int(level), int(index)
    except ValueError:
        raise ArgumentError(f"sample id {sample_id!r} is not of the form L<level>-<index> "
                            "(e.g. L3-17)") from None


def replay(
    sample_id: str,
    out: str | os.PathLike[str],
    formation: FormationLike | None = None,
    *,
    save: bool = True,
) -> ReplayResult:
    """Run one sample of a campaign again, from the campaign's stored plan.

    Parameters
    ----------
    sample_id : str
        The sample's id, ``L<level>-<index>``.
    out : str or path-like
        The campaigns directory the campaign was run with (or its own directory).
    formation : Formation or str or path-like, optional
        The spec it was run on (names the directory ``out/<name>``).
    save : bool
        Save the trajectory as ``replay/<id>.npz`` in the campaign's directory.

    Returns
    -------
    ReplayResult
        ``reproduced`` when every field equals the stored record.

    Raises
    ------
    ArgumentError
        When there is no campaign there or no such sample.
    """
    root = Path(out)
    if formation is not None and not (root / PLAN_FILE).is_file():
        root = campaign_dir(out, as_formation(formation).name)
    plan_file = root / PLAN_FILE
    if not plan_file.is_file():
        raise ArgumentError(f"no campaign in {root} (no {PLAN_FILE}): run the campaign first")
    plan = CampaignPlan.from_dict(json.loads(plan_file.read_text(encoding="utf-8")))
    level, index = _parse_id(sample_id)
    batch = next((b for b in plan.batches if b.level == level and b.start <= index < b.stop), None)
    if batch is None:
        raise ArgumentError(f"the campaign in {root} has no sample {sample_id!r}")
    stored_batch = read_batch(batch_path(root, batch.index), plan.config_hash)
    stored = None if stored_batch is None else stored_batch[index - batch.start]
    job = plan.job(batch)
    record, traj = simulate_sample(model_runtime(plan.spec, job), job, index)
    diffs: tuple[str, ...] = ()
    if stored is not None:
        diffs = tuple(k for k in record if record[k] != stored.get(k))
    files: dict[str, Path] = {}
    if save and traj is not None:
        target = root / "replay" / f"{record['id']}.npz"
        target.parent.mkdir(parents=True, exist_ok=True)
        traj.save(target)
        files["trajectory"] = target
    return ReplayResult(id=record["id"], record=record, stored=stored, differences=diffs,
                        trajectory=traj, files=files)
