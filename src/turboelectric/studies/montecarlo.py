"""Probabilistic operability (`turboelectric montecarlo`): a fleet of STARC-ABL aircraft, each
GTF its own engine (engine-to-engine scatter of every turbomachine's flow and efficiency,
its own wear between new and end of life), on its own day (ISA deviation) and field
(elevation), through the FAA takeoff on the designed controller.

The inputs are drawn from a study file's distributions (`studies.montecarlo_inputs`), the
cases flown in fixed blocks on one process or on Dask workers
(`studies.montecarlo_fleet`, `studies.montecarlo_dask`), and the answers are those an
operability engineer signs: the probability of each requirement failing with its 95 %
Wilson interval (`studies.montecarlo_stats`), the distribution of each figure, the worst
cases with their inputs, and which inputs drive the stall margins and the response time.

Requirements, per case: t95 of the total thrust within 5 s (14 CFR 33.73, the takeoff
study's rule, rated thrust of the all-new system on the case's own day and field); LPC
and HPC stall margins at or above the controller's 10 % floor after the step; no limit
exceeded (`control.closed_loop.limit_violations`). A case that does not converge fails
every requirement (the conservative count) and is counted on its own as well.

Sensitivities, which input drives the stall margins and t95, come two ways, set side by
side: the derivatives of the differentiable closed loop by each case's health scalars,
averaged over the first `gradient_cases` converged cases (`studies.montecarlo_gradients`:
the local slope), and a standardized linear regression over every case's samples (the
association over the sampled ranges). Both are in the same units (the figure's standard
deviations per standard deviation of the input), so their agreement can be read off.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from turboelectric.control.closed_loop import DT
from turboelectric.control.limits import SM_FLOOR_PCT
from turboelectric.errors import InputError
from turboelectric.studies.montecarlo_fleet import BLOCK, CASE_FIGURES, N_STEPS, WINDOW_S, fly_blocks, nominal_trims
from turboelectric.studies.montecarlo_inputs import FleetSamples, MonteCarloSpec, draw_samples
from turboelectric.studies.montecarlo_stats import p_fail, quantiles, regression_sensitivities
from turboelectric.studies.runner import study_setup

__all__ = ["CASES_MAX", "GRADIENT_CASES", "fleet_gradients", "T95_REQUIRED_S", "WORST", "case_table", "fleet_summary", "fly_fleet", "run_montecarlo"]

T95_REQUIRED_S = 5.0  # 14 CFR 33.73: idle to 95 % of rated takeoff thrust within 5 s
WORST = 20  # worst cases listed with their inputs
CASES_MAX = 1_000_000
# cases differentiated for the sensitivities: enough for a mean slope, few beside the fleet
GRADIENT_CASES = 32


def fly_fleet(system, ctrl, samples: FleetSamples, *, workers: int | None = None, scheduler: str | None = None,
              progress=None) -> dict:
    """Every case's figures, in case order (`studies.montecarlo_fleet`), on this process
    or on a Dask cluster (`studies.montecarlo_dask`); progress(cases done)."""
    nominal = nominal_trims(system, ctrl)
    if workers is None and scheduler is None:
        return fly_blocks(system, ctrl, nominal, samples, range(-(-samples.n // BLOCK)), progress=progress)
    from turboelectric.studies.montecarlo_dask import fly_on_cluster  # noqa: PLC0415 (dask only for a cluster run)

    return fly_on_cluster(system, ctrl, nominal, samples, workers=workers, scheduler=scheduler, progress=progress)


def _requirements(cols: dict) -> dict:
    """Per requirement, which cases fail it (module notes)."""
    bad = cols["failure"] != ""
    with np.errstate(invalid="ignore"):  # the NaN figures of cases that did not converge
        slow = ~(cols["t95_s"] <= T95_REQUIRED_S)
        sm = ~(np.minimum(cols["SM_LPC_min_pct"], cols["SM_HPC_min_pct"]) >= SM_FLOOR_PCT)
    return {"t95_over_5s": slow | bad, "SM_LPC_HPC_below_10pct": sm | bad,
            "limit_exceeded": (cols["limits_exceeded"] != "") | bad, "any": slow | sm | bad | (cols["limits_exceeded"] != ""),
            "not_converged": bad}


def _severity(cols: dict) -> np.ndarray:
    """How far a case is from passing, for ranking the worst (larger is worse): a failed
    run first, then the larger of the t95 overrun and the stall-margin shortfall, each as
    a fraction of its requirement."""
    with np.errstate(invalid="ignore"):
        t95 = np.where(np.isfinite(cols["t95_s"]), cols["t95_s"], 2.0 * WINDOW_S)
        sm = np.minimum(cols["SM_LPC_min_pct"], cols["SM_HPC_min_pct"])
        score = np.maximum(t95 / T95_REQUIRED_S - 1.0, 1.0 - sm / SM_FLOOR_PCT)
    return np.where(cols["failure"] != "", np.inf, np.nan_to_num(score, nan=np.inf))


def _agreement(gradient: dict, regression: dict) -> dict:
    """How the two sensitivities of one figure compare over the inputs both give (health's:
    wear and scatter): each one's largest driver, and the rank correlation of the
    coefficients' magnitudes (Spearman's: 1 when both order the inputs alike)."""
    from scipy.stats import spearmanr  # noqa: PLC0415

    g, r = gradient["coefficients"], regression["coefficients"]
    names = [k for k in g if k in r]
    a, b = np.abs([g[k] for k in names]), np.abs([r[k] for k in names])
    rho = float(spearmanr(a, b).statistic) if np.ptp(a) > 0 and np.ptp(b) > 0 else float("nan")
    return {"largest_by_gradient": max(names, key=lambda k: abs(g[k])),
            "largest_by_regression": max(names, key=lambda k: abs(r[k])), "rank_correlation": rho,
            "inputs_compared": len(names)}


def fleet_summary(cols: dict, samples: FleetSamples, gradients: dict | None = None) -> dict:
    """The JSON-ready answers (module notes) of a flown fleet; gradients: the mean
    sensitivities of the differentiated cases (`montecarlo_gradients.mean_sensitivities`),
    or None where none were taken."""
    ok = cols["failure"] == ""
    req = _requirements(cols)
    summary = {"cases": int(samples.n), "failed_cases": int((~ok).sum()),
               "p_fail": {k: p_fail(v) for k, v in req.items()},
               "requirements": {"t95_s_max": T95_REQUIRED_S, "SM_min_pct": SM_FLOOR_PCT,
                                "t95_window_s": WINDOW_S}}
    if ok.any():
        f = {k: cols[k][ok] for k in CASE_FIGURES}
        summary["t95_s"] = {k: v for k, v in quantiles(f["t95_s"], figure="t95_s").items()
                            if k in ("p50", "p95", "p99", "max")}
        for k in ("SM_LPC_min_pct", "SM_HPC_min_pct", "SM_fan_min_pct", "SM_tailfan_min_pct"):
            summary[k] = {q: v for q, v in quantiles(f[k], figure=k).items() if q in ("p1", "p5", "p50", "min")}
        for k in ("EGT_max_K", "N_H_max_rad_s", "Ps3_max_Pa"):
            summary[k] = {q: v for q, v in quantiles(f[k], figure=k).items() if q in ("p50", "p95", "p99", "max")}
        took = [k for k in cols if k.endswith("_took_control")]
        summary["regulators_took_control_fraction"] = {k.removesuffix("_took_control"): float(cols[k][ok].mean())
                                                       for k in took}
    inputs = samples.regression_inputs()
    sens = {}
    for figure in ("t95_s", "SM_LPC_min_pct", "SM_HPC_min_pct"):
        try:
            r = regression_sensitivities(inputs, cols[figure], figure=figure)
        except InputError as err:  # too few finite cases to regress on: said, not hidden
            sens[figure] = {"error": str(err)}
            continue
        ranked = sorted(r.coefficients.items(), key=lambda kv: -abs(kv[1]))
        # the cases left out: not converged, or (t95) never reaching 95 % in the window
        sens[figure] = {"regression": {"method": "standardized linear regression over the samples", "r2": r.r2,
                                       "cases": r.cases, "cases_left_out": int(samples.n - r.cases),
                                       "coefficients": dict(ranked)}}
    for figure, g in (gradients or {}).items():
        entry = sens.setdefault(figure, {})
        entry["gradient"] = g
        if "coefficients" in g and "coefficients" in entry.get("regression", {}):
            entry["agreement"] = _agreement(g, entry["regression"])
    summary["sensitivities"] = sens
    order = np.argsort(-_severity(cols), kind="stable")[:WORST]
    table = samples.columns()
    summary["worst_cases"] = [{"case": int(cols["case"][i]), "failure": str(cols["failure"][i]),
                               "limits_exceeded": str(cols["limits_exceeded"][i]),
                               **{k: float(cols[k][i]) for k in CASE_FIGURES},
                               "inputs": {k: float(v[i]) for k, v in table.items()}} for i in order]
    return summary


def case_table(cols: dict, samples: FleetSamples):
    """The per-case table (a pyarrow Table): the case number, its inputs, its figures and
    outcome, one row per case."""
    import pyarrow as pa  # noqa: PLC0415

    data = {"case": cols["case"], **samples.columns(), **{k: v for k, v in cols.items() if k != "case"}}
    return pa.table({k: pa.array(np.asarray(v).tolist() if np.asarray(v).dtype == object else np.asarray(v))
                     for k, v in data.items()})


def _figures(folder: Path, cols: dict) -> list[str]:
    import matplotlib.pyplot as plt  # noqa: PLC0415

    from turboelectric.report.figures import save  # noqa: PLC0415

    ok = cols["failure"] == ""
    panels = (("t95_s", "t95 of total thrust [s]", T95_REQUIRED_S), ("SM_LPC_min_pct", "min LPC SM [%]", SM_FLOOR_PCT),
              ("SM_HPC_min_pct", "min HPC SM [%]", SM_FLOOR_PCT), ("EGT_max_K", "peak EGT [K]", None))
    fig, axes = plt.subplots(2, 4, figsize=(15, 6.5))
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
    fig.suptitle(f"{int(ok.sum())} converged cases; dashed: the requirement")
    fig.tight_layout()
    save(fig, folder / "distributions.png")
    return ["distributions.png"]


def fleet_gradients(system, ctrl, samples: FleetSamples, cols: dict, gradient_cases: int) -> dict | None:
    """The mean sensitivities (`montecarlo_gradients.mean_sensitivities`) of the first
    `gradient_cases` converged cases of a flown fleet, on this process; None for none."""
    from turboelectric.studies.montecarlo_fleet import nominal_trims  # noqa: PLC0415
    from turboelectric.studies.montecarlo_gradients import case_gradients, mean_sensitivities  # noqa: PLC0415

    picked = np.flatnonzero(cols["failure"] == "")[:gradient_cases]
    if picked.size == 0:
        return None
    grads = case_gradients(system, ctrl, nominal_trims(system, ctrl), samples, cols["case"][picked],
                           cols["Fn_rated_N"][picked])
    return mean_sensitivities(grads, samples, cols)


def _sensitivity_rows(summary: dict, top: int = 5) -> list[dict]:
    """The page's table: per figure and method, its `top` inputs by magnitude."""
    rows = []
    for figure, entry in summary["sensitivities"].items():
        for method in ("gradient", "regression"):
            m = entry.get(method)
            if m is None:
                continue
            coeffs = m.get("coefficients")
            drivers = ", ".join(f"{k} {v:+.2f}" for k, v in list(coeffs.items())[:top]) if coeffs else m["error"]
            rows.append({"figure": figure, "method": method, "cases": m.get("cases", 0), "largest (standardized)": drivers,
                         "rank correlation": entry.get("agreement", {}).get("rank_correlation", float("nan"))})
    return rows


def run_montecarlo(out: Path, cases: int, *, spec: MonteCarloSpec | None = None, workers: int | None = None,
                   scheduler: str | None = None, gradient_cases: int = GRADIENT_CASES, system=None, ctrl=None,
                   progress=None, force: bool = False) -> dict:
    """Draw `cases` aircraft from `spec`, fly them, differentiate the first
    `gradient_cases` converged ones (0: none), write summary.json, cases.parquet, the
    figures and a page into `out` (atomically). Returns the summary."""
    from turboelectric.report.html import write_report  # noqa: PLC0415
    from turboelectric.report.writer import atomic_folder, write_json  # noqa: PLC0415

    if isinstance(cases, bool) or not isinstance(cases, (int, np.integer)) or not 1 <= cases <= CASES_MAX:
        raise InputError(f"--cases {cases!r} is not a whole number of cases in 1..{CASES_MAX:,}")
    if isinstance(gradient_cases, bool) or not isinstance(gradient_cases, (int, np.integer)) or gradient_cases < 0:
        raise InputError(f"--gradient-cases {gradient_cases!r} is not a whole number of cases (0 or more)")
    spec = MonteCarloSpec() if spec is None else spec
    run = study_setup(out, system=system, ctrl=ctrl, progress=progress, force=force)
    out, system, ctrl, say = run.out, run.system, run.ctrl, run.say
    samples = draw_samples(spec, int(cases))
    say(f"flying {cases:,} takeoffs in blocks of {BLOCK}"
        + (f" on {workers} Dask workers" if workers else f" on the cluster at {scheduler}" if scheduler else ""))
    t0 = time.perf_counter()
    tenth = max(1, int(cases) // 10)
    told = [0]

    def flown(done):
        if done >= told[0] + tenth or done == cases:  # a line per tenth of the fleet, not per block
            told[0] = done
            say(f"flown {done:,} of {cases:,} takeoffs")

    cols = fly_fleet(system, ctrl, samples, workers=workers, scheduler=scheduler, progress=flown)
    wall = time.perf_counter() - t0
    gradients, grad_wall = None, 0.0
    if gradient_cases:
        say(f"differentiating {min(gradient_cases, int((cols['failure'] == '').sum()))} converged cases by their "
            "health scalars (forward mode through the loop; its first compilation takes minutes)")
        t1 = time.perf_counter()
        gradients = fleet_gradients(system, ctrl, samples, cols, int(gradient_cases))
        grad_wall = time.perf_counter() - t1
    summary = fleet_summary(cols, samples, gradients)
    simulated = float(cases) * N_STEPS * DT
    summary["timing"] = {"fleet_wall_s": wall, "cases_per_s": cases / wall, "real_time_factor": simulated / wall,
                         "gradients_wall_s": grad_wall}
    summary["sampling"] = {"method": spec.sampling, "seed": spec.seed}
    summary["workers"] = workers if workers else (scheduler or "this process")
    import pyarrow.parquet as pq  # noqa: PLC0415

    with atomic_folder(out, force=force) as tmp:
        pq.write_table(case_table(cols, samples), tmp / "cases.parquet")
        figs = _figures(tmp, cols)
        rows = [{"requirement": k, "failed cases": v["cases"], "P(fail)": v["p"], "95 % low": v["ci95"][0],
                 "95 % high": v["ci95"][1]} for k, v in summary["p_fail"].items()]
        worst = [{"case": w["case"], "failure": w["failure"] or "-", "t95 [s]": w["t95_s"],
                  "min LPC SM [%]": w["SM_LPC_min_pct"], "min HPC SM [%]": w["SM_HPC_min_pct"],
                  "wear GTF1": w["inputs"]["wear_GTF1"], "wear GTF2": w["inputs"]["wear_GTF2"],
                  "dT ISA [K]": w["inputs"]["dT_isa_K"], "field [ft]": w["inputs"]["elevation_ft"]}
                 for w in summary["worst_cases"]]
        write_report(tmp, f"Probabilistic operability: {cases:,} aircraft through the FAA takeoff", [
            {"title": "What each figure can and cannot show",
             "text": ["Each case is one aircraft: two GTFs drawn independently (their own wear and their own scatter "
                      "of every turbomachine's flow and efficiency) on one day and field, flown through the FAA "
                      "takeoff (idle to maximum lever at t = 1 s) on the designed controller. The scatter, its "
                      "correlations and the ranges are the study file's: assumed values, not a fleet's "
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
            {"title": "Which inputs drive the margins and t95", "tables": [_sensitivity_rows(summary)]},
            {"title": "Distributions", "figures": figs},
            {"title": f"The {WORST} worst cases", "tables": [worst]}])
        write_json(tmp / "summary.json", summary)
    return summary
