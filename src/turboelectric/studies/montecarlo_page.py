"""The fleet study's page (`studies.montecarlo`): what each figure can and cannot show, the
probability of failing each requirement, the drivers of the margins and t95, the cruise
step, the distributions and the worst cases, from a run's summary and columns."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from turboelectric.control.limits import SM_FLOOR_PCT
from turboelectric.report.figures import save, subplots
from turboelectric.report.html import write_report
from turboelectric.studies.montecarlo_summary import (
    T95_REQUIRED_S,
    WORST,
    CruiseStepSummary,
    FleetSummary,
    GradientSensitivity,
    RegressionSensitivity,
)
from turboelectric.studies.takeoff import STEP_TIME_S

__all__ = ["write_page"]


def _figures(folder: Path, cols: dict) -> list[str]:
    ok = cols["failure"] == ""
    panels = (("t95_s", "t95 of total thrust [s]", T95_REQUIRED_S), ("SM_LPC_min_pct", "min LPC SM [%]", SM_FLOOR_PCT),
              ("SM_HPC_min_pct", "min HPC SM [%]", SM_FLOOR_PCT), ("EGT_max_K", "peak EGT [K]", None))
    fig, axes = subplots(2, 4, figsize=(15, 6.5))
    for j, (k, label, req) in enumerate(panels):
        v = cols[k][ok]
        finite = v[np.isfinite(v)]
        axes[0, j].hist(finite, bins=40, color="tab:blue")
        axes[0, j].set_xlabel(label)
        axes[0, j].set_ylabel("cases")
        s = np.sort(v)
        axes[1, j].step(s, np.arange(1, s.size + 1) / max(s.size, 1), where="post")
        axes[1, j].set_xlabel(label)
        axes[1, j].set_ylabel("empirical CDF")
        for ax in (axes[0, j], axes[1, j]):
            if req is not None:
                ax.axvline(req, color="tab:red", ls="--", lw=1)
            ax.grid(alpha=0.3)
    fig.suptitle(f"Takeoff: {int(ok.sum())} converged cases; dashed: the requirement")
    fig.tight_layout()
    save(fig, folder / "distributions.png")
    return ["distributions.png"]


_QUANTILES = ("p1", "p5", "p50", "p95", "p99", "min", "max")


def _cruise_rows(cruise: CruiseStepSummary) -> list[dict]:
    """The page's table of the cruise step's distributions (a quantile a figure does not
    report is NaN: the margins' lower tail, the others' upper)."""
    rows = []
    for k, label in (("rise_s", "rise time [s]"), ("SM_LPC_min_pct", "min LPC SM [%]"),
                     ("SM_HPC_min_pct", "min HPC SM [%]"), ("EGT_max_K", "peak EGT [K]")):
        tail = getattr(cruise, k)
        if tail is not None:
            rows.append({"figure": label, **{q: getattr(tail, q, float("nan")) for q in _QUANTILES}})
    return rows or [{"figure": "no converged case", "cases failed": cruise.failed_cases}]


def _sensitivity_rows(summary: FleetSummary, top: int = 5) -> list[dict]:
    """The page's table: per figure and method, its `top` inputs by magnitude."""
    rows = []
    for figure, entry in summary.sensitivities.items():
        for method, m in (("gradient", entry.gradient), ("regression", entry.regression)):
            if m is None:
                continue
            taken = isinstance(m, (GradientSensitivity, RegressionSensitivity))
            drivers = (", ".join(f"{k} {v:+.2f}" for k, v in list(m.coefficients.items())[:top])
                       if taken and m.coefficients else m.error if not taken else "")
            rows.append({"figure": figure, "method": method, "cases": m.cases if taken else 0,
                         "largest (standardized)": drivers,
                         "rank correlation": entry.agreement.rank_correlation if entry.agreement else float("nan")})
    return rows


def _worst_rows(summary: FleetSummary) -> list[dict]:
    rows = []
    for w in summary.worst_cases:
        failure = "; ".join(f for f in (w["failure"], w.get("cruise_failure", "") and f"cruise: {w['cruise_failure']}")
                            if f)
        row = {"case": w["case"], "failure": failure or "-", "t95 [s]": w["t95_s"],
               "min LPC SM [%]": w["SM_LPC_min_pct"], "min HPC SM [%]": w["SM_HPC_min_pct"]}
        if "cruise_rise_s" in w:
            row |= {"cruise rise [s]": w["cruise_rise_s"], "cruise min LPC SM [%]": w["cruise_SM_LPC_min_pct"],
                    "cruise min HPC SM [%]": w["cruise_SM_HPC_min_pct"]}
        rows.append(row | {"wear GTF1": w["inputs"]["wear_GTF1"], "wear GTF2": w["inputs"]["wear_GTF2"],
                           "dT ISA [K]": w["inputs"]["dT_isa_K"], "field [ft]": w["inputs"]["elevation_ft"]})
    return rows


def write_page(folder: Path, summary: FleetSummary, cols: dict) -> None:
    """The figures and the page (report.html) into `folder` (the run's atomic folder)."""
    figs = _figures(folder, cols)
    rows = [{"requirement": k, "failed cases": v.cases, "P(fail)": v.p, "95 % low": v.ci95[0],
             "95 % high": v.ci95[1]} for k, v in summary.p_fail.items()]
    cruise = summary.cruise_step
    flights = "the FAA takeoff" + (" and a cruise lever step" if cruise else "")
    sections = [
        {"title": "What each figure can and cannot show",
         "text": ["Each case is one aircraft: two GTFs drawn independently (their own wear and their own scatter "
                  "of every turbomachine's flow and efficiency) on one day and field, flown through the FAA "
                  f"takeoff (idle to maximum lever at t = {STEP_TIME_S:g} s)"
                  + (" and at cruise through a lever step" if cruise else "") + " on the designed controller. The "
                  "scatter, its correlations and the ranges are the study file's: assumed values, not a fleet's "
                  "measurements, so the probabilities below are those of the assumed fleet.",
                  "A probability's interval is the 95 % Wilson interval of its count: it says how sure the "
                  "count is, not how sure the model is. t95 is measured within the run's window; a case that "
                  "does not reach 95 % of rated thrust in it has t95 = inf.",
                  "Sensitivities come two ways, in the same standardized units (the figure's change in its "
                  "standard deviations per standard deviation of the input): the mean derivative of the "
                  "differentiable loop over the differentiated cases (a local slope: it cannot see a limiter "
                  "that takes control only on other cases), and a linear regression over all the samples (an "
                  "association over the sampled ranges: it sees the nonlinearity and the noise of a finite "
                  "fleet). Neither is handed the other's answer; where both name the same drivers, the ranking "
                  "is not an artefact of either. The day and the field are regressed on, not differentiated."]},
        {"title": "Probability of failing each requirement", "tables": [rows]},
        {"title": "Which inputs drive the takeoff's margins and t95", "tables": [_sensitivity_rows(summary)]}]
    if cruise:
        c = cruise.condition
        sections.append({"title": "The cruise step", "text": [
            f"Each aircraft at {c.alt_m:.0f} m, Mach {c.mach:g}, its lever stepped from {c.pla_from_deg:g}° "
            f"to {c.pla_to_deg:g}° at t = {STEP_TIME_S:g} s, its day's ISA deviation applied aloft (assumed; no "
            "colder than the gas properties hold there, the case's cruise_dT_isa_K). The rise time is the total "
            "thrust's, 10 % to 90 % of its change towards the steady thrust the stepped lever commands (a trim of "
            f"the same case), required within {c.rise_s_max:g} s (assumed, the envelope study's bound); inf where "
            "a limiter holds it below 90 % within the window."],
            "tables": [_cruise_rows(cruise)]})
    sections += [{"title": "Distributions", "figures": figs},
                 {"title": f"The {WORST} worst cases", "tables": [_worst_rows(summary)]}]
    write_report(folder, f"Probabilistic operability: {summary.cases:,} aircraft through {flights}", sections)
