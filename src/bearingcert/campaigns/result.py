"""The typed results of a campaign: levels, worst cases, the campaign and a replay."""

from __future__ import annotations

import copy
import dataclasses
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from bearingcert.jsonutil import dumps, to_jsonable

__all__ = ["LevelSummary", "ImplementationSummary", "WorstCase", "CampaignResult",
           "ReplayResult", "CAMPAIGN_FORMAT", "IMPLEMENTATION_EVIDENCE", "REPR_LEVELS"]

#: Levels that :meth:`CampaignResult.__repr__` lists (the rest are counted).
REPR_LEVELS = 6

#: Format tag of ``campaign.json``.
CAMPAIGN_FORMAT = "bearingcert-campaign-2"

#: What a campaign's sampled-data runs are (stated wherever they are reported).
IMPLEMENTATION_EVIDENCE = (
    "The sampled-data runs are evidence about the implemented controller (sample period h, "
    "bearing noise and bias, delay, saturation); they are not part of the continuous law's "
    "certificate, which is about law (3) in continuous time and is neither confirmed nor "
    "contradicted by them.")


def _with_intervals(summary: Any, *names: str) -> dict[str, Any]:
    """A summary dataclass as JSON-ready data, its interval tuples as ``[low, high]``."""
    out = dataclasses.asdict(summary)
    for name in names:
        out[name] = list(getattr(summary, name))
    return to_jsonable(out)


@dataclass(frozen=True)
class LevelSummary:
    """The statistics of one level: one radius (and implementation level) at one gain point,
    speed factor, parameter point.

    Attributes
    ----------
    index, model : int
        The level and its model in the plan.
    point : ModelPoint
        The level's model point (:class:`~bearingcert.campaigns.plan.ModelPoint`): its
        model axes' fields read as the summary's attributes too (``a``, ``b``, ``speed``,
        ``parameters`` ...), and are its keys in :meth:`to_dict`.
    n : int
        Samples.
    converged : int
        Samples that converged.
    success : int
        Successes: converged (fixed leaders); converged or bounded (moving leaders).
    p : float
        ``success / n``.
    ci : tuple of float
        Clopper–Pearson 95 % interval of ``p``.
    outcomes : dict of str to int
        Samples per outcome.
    certified : int
        Samples whose start the proof covers.
    violations, unsettled, unverified : int
        Certified samples whose run contradicts the proof; has not converged
        within the horizon though the proof allows it; could not be compared.
    inside_paper, inside_sharpened : int
        Samples inside the paper-style radii (conditional on no sliding).
    bound_exceeded : int
        Samples along which ``||psi_i|| > psitilde`` somewhere on the grid.
    final_error, settling_time, peak_control : dict
        Percentiles (:func:`bearingcert.campaigns.stats.percentiles`).
    min_pair_distance : float or None
        The smallest distance between any two robots over the level.
    ball_limit : float or None
        The certified radius of the compensation-free ball at this level (proof).
    radius_paper, radius_sharpened : float
        The paper-style radii at this level (conditional on no sliding).
    level : Level
        The plan's level (:class:`~bearingcert.campaigns.plan.Level`): its level axes'
        fields read as the summary's attributes too (``radius_index``, ``radius``: ``||e(0)||``
        (sphere) or its bound (ball), ``implementation``: the implementation level, None the
        continuous law ...), and are its keys in :meth:`to_dict`.
    ultimate_error : dict
        Percentiles of the ultimate error (``max ||e||`` over the horizon's last part).
    """

    index: int
    model: int
    point: Any
    n: int
    converged: int
    success: int
    p: float
    ci: tuple[float, float]
    outcomes: dict[str, int]
    certified: int
    violations: int
    unsettled: int
    unverified: int
    inside_paper: int
    inside_sharpened: int
    bound_exceeded: int
    final_error: dict[str, Any]
    settling_time: dict[str, Any]
    peak_control: dict[str, Any]
    min_pair_distance: float | None
    ball_limit: float | None
    radius_paper: float
    radius_sharpened: float
    level: Any
    ultimate_error: dict[str, Any] = field(default_factory=dict)

    def __getattr__(self, name: str) -> Any:
        # A level axis's field from the level, else a model axis's from the point (the
        # summary's own fields are found first).
        if name.startswith("_") or name in ("point", "level"):
            raise AttributeError(f"{type(self).__name__!r} object has no attribute {name!r}")
        try:
            return getattr(self.level, name)
        except AttributeError:
            return getattr(self.point, name)

    def to_dict(self) -> dict[str, Any]:
        """Return the level as JSON-ready data (``ci`` as ``[low, high]``; the point's
        fields in its place, :meth:`~bearingcert.campaigns.plan.ModelPoint.fields_data`; the
        level's ``start`` axes' fields after ``model``, its other axes' in its place,
        :meth:`~bearingcert.campaigns.plan.Level.fields_data`: the layout of the first
        campaigns).

        Returns
        -------
        dict
        """
        out: dict[str, Any] = {}
        for f in dataclasses.fields(self):
            if f.name == "point":
                out.update(self.point.fields_data())
            elif f.name == "level":
                out.update(copy.deepcopy(self.level.fields_data("end")))
            else:
                out[f.name] = copy.deepcopy(getattr(self, f.name))
            if f.name == "model":
                out.update(copy.deepcopy(self.level.fields_data("start")))
        out["ci"] = list(self.ci)
        return to_jsonable(out)


@dataclass(frozen=True)
class ImplementationSummary:
    """The statistics of one implementation level at one gain / speed / parameter point.

    Pooled over the radii: the error floor a sampled-data run sits on hardly
    depends on where it started, and its convergence probability per radius
    is in the :class:`LevelSummary` rows.

    Attributes
    ----------
    implementation : int
        The implementation level's index in the plan.
    model : int
        The gain / speed / parameter point.
    period, noise, bias : float
        The level's sample period (s), angular noise and bias (rad).
    delay : int
        Its measurement delay (samples).
    saturation : float or None
        Its input bound.
    label : str
        The level in words.
    n : int
        Samples.
    converged : int
        Converged samples (:func:`bearingcert.checks.convergence.convergence`).
    bounded : int
        Samples that converged or stayed bounded (neither diverged, collided nor inconclusive).
    p_converged, p_bounded : float
        ``converged / n`` and ``bounded / n``.
    ci_converged, ci_bounded : tuple of float
        Their Clopper–Pearson 95 % intervals.
    outcomes : dict of str to int
        Samples per outcome.
    certified : int
        Samples whose start is inside the continuous law's certified ball.
    ultimate_error, final_error : dict
        Percentiles (:func:`bearingcert.campaigns.stats.percentiles`).
    saturation_duty_cycle : float or None
        Mean over the samples of the fraction of follower-samples saturated.
    rk4_unstable : int
        Samples whose RK4 substeps were too long for ``psi`` (``rk4_stable`` false).
    """

    implementation: int
    model: int
    period: float
    noise: float
    bias: float
    delay: int
    saturation: float | None
    label: str
    n: int
    converged: int
    bounded: int
    p_converged: float
    p_bounded: float
    ci_converged: tuple[float, float]
    ci_bounded: tuple[float, float]
    outcomes: dict[str, int]
    certified: int
    ultimate_error: dict[str, Any]
    final_error: dict[str, Any]
    saturation_duty_cycle: float | None
    rk4_unstable: int

    def to_dict(self) -> dict[str, Any]:
        """Return the summary as JSON-ready data (intervals as ``[low, high]``).

        Returns
        -------
        dict
        """
        return _with_intervals(self, "ci_converged", "ci_bounded")


@dataclass(frozen=True)
class WorstCase:
    """A sample worth replaying, with the files and commands that replay it.

    Attributes
    ----------
    id : str
        The sample's id (``L<level>-<index>``).
    why : str
        Why it is listed.
    record : dict
        Its record (without ``x0``).
    x0_file : str or None
        The followers' initial positions (JSON, ``n_f`` rows).
    spec_file : str or None
        The spec of its gain / speed / parameter point and the campaign's settings.
    commands : tuple of str
        ``bearingcert simulate SPEC --x0 FILE`` and ``bearingcert campaign ... --replay ID``.
    """

    id: str
    why: str
    record: dict[str, Any]
    x0_file: str | None = None
    spec_file: str | None = None
    commands: tuple[str, ...] = ()

    def to_dict(self) -> dict[str, Any]:
        """Return the worst case as JSON-ready data.

        Returns
        -------
        dict
        """
        return to_jsonable({"id": self.id, "why": self.why, "record": self.record,
                            "x0_file": self.x0_file, "spec_file": self.spec_file,
                            "replay": list(self.commands)})


@dataclass(frozen=True, repr=False)
class CampaignResult:
    """Everything a campaign found (``bearingcert.campaign``, ``bearingcert campaign``).

    Attributes
    ----------
    plan : CampaignPlan
        What was run (options, settings, models, levels, certificates).
    levels : tuple of LevelSummary
        The statistics per level.
    worst : tuple of WorstCase
        The worst cases.
    records : tuple of dict
        Every sample's record, in (level, index) order.
    gain_boundaries : tuple of dict
        For the gain-plane figure: per radius, ``kappa_paper`` and
        ``kappa_sharpened`` (the paper-style region is ``a b > kappa``) and
        ``a_ball`` (the compensation-free region is ``a > a_ball``).
    execution : dict
        Batches computed and reused, the scheduler, the workers, wall time (what differs
        run to run: written to ``timing.json``, not to ``campaign.json``).
    campaign_dir : pathlib.Path or None
        Where the campaign's files are.
    files : dict of str to pathlib.Path
        The files written (``json``, ``html``, ``pdf``, ``samples``).
    implementation : tuple of ImplementationSummary
        The sampled-data levels' statistics (empty without an implementation axis).
    """

    plan: Any
    levels: tuple[LevelSummary, ...]
    worst: tuple[WorstCase, ...]
    records: tuple[dict[str, Any], ...]
    gain_boundaries: tuple[dict[str, Any], ...] = ()
    execution: dict[str, Any] = field(default_factory=dict)
    campaign_dir: Path | None = None
    files: dict[str, Path] = field(default_factory=dict)
    implementation: tuple[ImplementationSummary, ...] = ()

    def __repr__(self) -> str:
        """A few lines: the name, samples and levels, the headline, the certified radii and
        P(success) per level (the first :data:`REPR_LEVELS`); ``records`` holds the rest."""
        def num(v: Any) -> str:
            return "none" if v is None else f"{v:.4g}"

        cr = self.certified_radius
        several = len({dumps(m.fields_data(), indent=None) for m in self.plan.models}) > 1
        parts = []
        for lv in self.levels[:REPR_LEVELS]:
            where = f"r={lv.radius:.4g}" + (f" a={lv.a:.4g} b={lv.b:.4g}" if several else "")
            where += "" if lv.implementation is None else f" impl {lv.implementation}"
            parts.append(f"{where}: {lv.success}/{lv.n} [{lv.ci[0]:.2f}, {lv.ci[1]:.2f}]")
        more = len(self.levels) - REPR_LEVELS
        where = "in memory" if self.campaign_dir is None else f"in {self.campaign_dir}"
        return "\n".join([
            f"<CampaignResult {self.name!r}: {self.n_samples} samples, {len(self.levels)} "
            f"levels, exit code {self.exit_code}, {where}>",
            f"  {self.headline}",
            f"  certified radius (proofs): ball {num(cr['ball']['radius'])}, pattern "
            f"{num(cr['pattern']['radius'])}; conditional on no sliding: paper "
            f"{num(cr['paper']['radius'])}, sharpened {num(cr['sharpened']['radius'])}",
            "  P(success) with 95 % interval: " + "; ".join(parts)
            + (f"; ... {more} more levels" if more > 0 else ""),
            "  (.levels, .worst, .records, .to_pandas(), .to_dict())",
        ])

    def to_pandas(self) -> Any:
        """The sample records as a pandas DataFrame, one row per sample.

        The columns are the Arrow schema of the stored records
        (:class:`bearingcert.campaigns.store.SampleRecord`, one ``param_<name>``
        column per dynamics parameter): the same table as ``samples.parquet``.

        Returns
        -------
        pandas.DataFrame
        """
        from bearingcert.campaigns.store import records_table

        return records_table(self.records, self.plan.parameter_names).to_pandas()

    @property
    def name(self) -> str:
        """The formation's name."""
        return self.plan.name

    @property
    def n_samples(self) -> int:
        """Number of samples."""
        return len(self.records)

    @property
    def violations(self) -> tuple[dict[str, Any], ...]:
        """Certified samples whose run contradicts the proof (a flaw in the proof or the code)."""
        return tuple(r for r in self.records if r["proof_check"] == "violation")

    @property
    def unsettled(self) -> tuple[dict[str, Any], ...]:
        """Certified samples not converged within the horizon (the proof allows it)."""
        return tuple(r for r in self.records if r["proof_check"] == "unsettled")

    @property
    def unverified(self) -> tuple[dict[str, Any], ...]:
        """Certified samples that could not be held against the proof (integration failed)."""
        return tuple(r for r in self.records if r["proof_check"] == "unverified")

    @property
    def outcomes(self) -> dict[str, int]:
        """Samples per outcome."""
        from bearingcert.types import CAMPAIGN_OUTCOMES

        return {k: sum(1 for r in self.records if r["outcome"] == k) for k in CAMPAIGN_OUTCOMES}

    @property
    def exit_code(self) -> int:
        """1 when a certified start's run contradicts the proof; 3 when some could not be
        confirmed (unsettled or unverified); else 0."""
        if self.violations:
            return 1
        if self.unsettled or self.unverified:
            return 3
        return 0

    @property
    def certified_radius(self) -> dict[str, Any]:
        """The certified radii at the spec's gains: the two proofs, and the two conditional ones."""
        c = self.plan.nominal
        return {
            "ball": {"radius": c.ball_limit if c.ball_limit > 0 else None,
                     "holds": c.ball_limit > 0,
                     "geometric_limit": c.radius, "r_min": c.r_min,
                     "kind": "proof: the compensation-free invariant ball, for all t >= 0 "
                             "(what certify decides)", "reason": c.reason},
            "pattern": {"radius": c.pattern_limit if c.pattern_limit > 0 else None,
                        "holds": c.pattern_limit > 0, "rate": c.pattern_rate,
                        "practical_radius": c.pattern_practical,
                        "kind": "proof: the sliding-pattern certificate, for all t >= 0 "
                                "(what certify decides; ||e(t)|| <= max(R, ||e(0)|| "
                                "exp(-rate t/2)))", "reason": c.reason},
            "paper": {"radius": c.radius_paper,
                      "kind": "conditional on no sliding: the corrected paper condition"},
            "sharpened": {"radius": c.radius_sharpened,
                          "kind": "conditional on no sliding: the sharpened condition"},
        }

    @property
    def headline(self) -> str:
        """One sentence: the loud failure first, else the summary."""
        n = self.n_samples
        v, u, w = len(self.violations), len(self.unsettled), len(self.unverified)
        certified = sum(1 for r in self.records if r["certified"])
        if v:
            return (f"PROOF CONTRADICTED: {v} of {certified} samples that start inside the "
                    f"certified ball did not behave as proven (a flaw in the proof or the code): "
                    f"see the worst cases")
        sampled = sum(1 for r in self.records if r.get("implementation") is not None)
        if sampled:
            bounded = sum(s.bounded for s in self.implementation)
            conv = sum(s.converged for s in self.implementation)
            text = (f"{sampled} sampled-data runs over {len(self.plan.implementations)} "
                    f"implementation level(s): {conv} converged, {bounded} converged or stayed "
                    "bounded (evidence about the implemented controller, not part of the "
                    "continuous law's certificate)")
            if sampled == n:
                return text + "."
            n -= sampled
            certified = sum(1 for r in self.records
                            if r["certified"] and r.get("implementation") is None)
            text += "; continuous law: "
        else:
            text = ""
        ok = sum(lv.success for lv in self.levels if lv.implementation is None)
        text += (f"{ok} of {n} samples {'converged or stayed bounded' if self.plan.moving_leaders else 'converged'}; "
                 f"{certified} started inside the certified ball")
        if certified and not (u or w):
            text += " and every one of them behaved as proven"
        if u:
            text += f"; {u} certified samples had not converged by the horizon (the proof allows it)"
        if w:
            text += f"; {w} certified samples could not be checked (integration failed)"
        return text + "."

    def to_dict(self, timings: bool = True) -> dict[str, Any]:
        """Return the summary as JSON-ready data (``campaign.json``).

        Parameters
        ----------
        timings : bool
            Include how it ran (``execution``: wall times, batches reused ...); without
            it the document depends only on the spec, the options and the seed
            (``campaign.json`` is written without it, ``timing.json`` holds it).

        Returns
        -------
        dict
            ``levels``, ``certified_radius``, ``worst``, ``samples`` and more.
        """
        p = self.plan
        out = {
            "format": CAMPAIGN_FORMAT,
            "name": p.name, "source": p.source, "sha256": p.sha256,
            "config_hash": p.config_hash,
            "headline": self.headline, "exit_code": self.exit_code,
            "law": p.law, "moving_leaders": p.moving_leaders,
            "success": ("converged or bounded" if p.moving_leaders else "converged")
            + " (see outcomes)",
            "n_samples": self.n_samples, "outcomes": self.outcomes,
            "violations": [r["id"] for r in self.violations],
            "unsettled": [r["id"] for r in self.unsettled],
            "unverified": [r["id"] for r in self.unverified],
            "certified_radius": self.certified_radius,
            "lambda_lower": p.lambda_lower, "lambda_method": p.lambda_method,
            "radii": list(p.radii), "reference_radius": p.reference_radius,
            "reference_kind": p.reference_kind,
            "options": p.options.model_dump(), "settings": p.settings.model_dump(),
            "models": [m.to_dict() for m in p.models],
            "proofs": [pr.to_dict() for pr in p.model_proofs],
            "levels": [lv.to_dict() for lv in self.levels],
            "gain_boundaries": list(self.gain_boundaries),
            "implementation_levels": [lv.to_dict() for lv in p.implementations],
            "implementation": ({"evidence": IMPLEMENTATION_EVIDENCE,
                                "levels": [s.to_dict() for s in self.implementation]}
                               if p.implementations else None),
            "worst": [w.to_dict() for w in self.worst],
            "samples": "samples.parquet" if self.campaign_dir is not None else None,
            "samples_batches": "samples/batch-*.parquet" if self.campaign_dir is not None else None,
        }
        if timings:
            out["execution"] = dict(self.execution)
        return to_jsonable(out)


@dataclass(frozen=True)
class ReplayResult:
    """A sample run again from its campaign's plan.

    Attributes
    ----------
    id : str
        The sample.
    record : dict
        The record of the replay.
    stored : dict or None
        The record the campaign stored (None when its batch is not on disk).
    differences : tuple of str
        Fields that differ; empty when reproduced.
    trajectory : Trajectory or None
        The replayed trajectory (None when the integration failed without one).
    files : dict of str to pathlib.Path
        The files written (``trajectory``).
    """

    id: str
    record: dict[str, Any]
    stored: dict[str, Any] | None
    differences: tuple[str, ...]
    trajectory: Any = None
    files: dict[str, Path] = field(default_factory=dict)

    @property
    def reproduced(self) -> bool:
        """True when the replay's record equals the stored one."""
        return self.stored is not None and not self.differences

    def to_dict(self) -> dict[str, Any]:
        """Return the replay as JSON-ready data.

        Returns
        -------
        dict
        """
        rec = {k: v for k, v in self.record.items() if k != "x0"}
        return to_jsonable({"id": self.id, "reproduced": self.reproduced,
                            "differences": list(self.differences), "record": rec,
                            "files": {k: str(v) for k, v in self.files.items()}})

