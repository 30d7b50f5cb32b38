"""Probabilistic operability (`turboelectric montecarlo`): a fleet of STARC-ABL aircraft, each
GTF its own engine (engine-to-engine scatter of every turbomachine's flow and efficiency,
its own wear between new and end of life), on its own day (ISA deviation) and field
(elevation), through the FAA takeoff on the designed controller, and at cruise through a
10 % lever step (`studies.montecarlo_cruise`).

The inputs are drawn from a study file's distributions (`studies.montecarlo_inputs`), the
cases flown in fixed blocks on one process or on Dask workers
(`studies.montecarlo_fleet`, `studies.montecarlo_dask`), and the answers are those an
operability engineer signs: the probability of each requirement failing with its 95 %
Wilson interval (`studies.montecarlo_stats`), the distribution of each figure, the worst
cases with their inputs, and which inputs drive the stall margins and the response time.

Requirements, per case: t95 of the total thrust within 5 s (14 CFR 33.73, the takeoff
study's rule, rated thrust of the all-new system on the case's own day and field); LPC
and HPC stall margins at or above the paper's 10 % floor (SM_FLOOR_PCT) after the step; no limit
exceeded (`control.closed_loop.limit_violations`). The cruise step's, each named with
`cruise_`: its thrust's rise time within 5 s, the same margins and limits. A case that
does not converge fails every requirement of that flight (the conservative count) and is
counted on its own as well; `any` is failing any requirement of either flight.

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
import pyarrow as pa
import pyarrow.parquet as pq
from scipy.stats import spearmanr

from turboelectric.control.closed_loop import DT
from turboelectric.control.limits import SM_FLOOR_PCT
from turboelectric.errors import InputError
from turboelectric.report.writer import atomic_folder, write_json
from turboelectric.studies.montecarlo_cruise import CRUISE_ALT_M, CRUISE_MACH, CRUISE_PLA_DEG, CRUISE_STEP_PLA_DEG
from turboelectric.studies.montecarlo_dask import fly_on_cluster
from turboelectric.studies.montecarlo_fleet import BLOCK, CASE_FIGURES, N_STEPS, WINDOW_S, fly_blocks, nominal_trims
from turboelectric.studies.montecarlo_gradients import case_gradients, mean_sensitivities
from turboelectric.studies.montecarlo_inputs import FleetSamples, MonteCarloSpec, draw_samples
from turboelectric.studies.montecarlo_stats import p_fail, quantiles, regression_sensitivities
from turboelectric.studies.runner import study_setup
from turboelectric.systems.parameters import HealthSets

__all__ = ["CASES_MAX", "GRADIENT_CASES", "GRADIENT_CASES_MAX", "T95_REQUIRED_S", "WORST", "case_table",
           "fleet_gradients", "fleet_summary", "fly_fleet", "run_montecarlo"]

T95_REQUIRED_S = 5.0  # 14 CFR 33.73: idle to 95 % of rated takeoff thrust within 5 s
# the cruise step's rise time held to the envelope study's bound (*assumed* a requirement:
# the paper reports every PWLM point's rise within 5 s, Fig. 10)
CRUISE_RISE_REQUIRED_S = 5.0
WORST = 20  # worst cases listed with their inputs
CASES_MAX = 1_000_000
# cases differentiated for the sensitivities: enough for a mean slope, few beside the fleet;
# the most a run takes (they are differentiated on this process, a few at a time)
GRADIENT_CASES = 32
GRADIENT_CASES_MAX = 1024


def fly_fleet(system, ctrl, samples: FleetSamples, *, workers: int | None = None, scheduler: str | None = None,
              cruise: bool = True, progress=None) -> dict:
    """Every case's figures, in case order (`studies.montecarlo_fleet`), through the
    takeoff and, with cruise, the cruise step (`studies.montecarlo_cruise`), on this
    process or on a Dask cluster (`studies.montecarlo_dask`); progress(cases done)."""
    nominal = nominal_trims(system, ctrl, cruise=cruise)
    if workers is None and scheduler is None:
        return fly_blocks(system, ctrl, nominal, samples, range(-(-samples.n // BLOCK)), progress=progress)

    return fly_on_cluster(system, ctrl, nominal, samples, workers=workers, scheduler=scheduler, progress=progress)


def _requirements(cols: dict) -> dict:
    """Per requirement, which cases fail it (module notes); the cruise step's where it was
    flown, and `any` over all of them."""
    out = {}
    for prefix, time_name, time_limit, time_key in (("", "t95_s", T95_REQUIRED_S, "t95_over_5s"),
                                                    ("cruise_", "cruise_rise_s", CRUISE_RISE_REQUIRED_S,
                                                     "cruise_rise_over_5s")):
        if f"{prefix}failure" not in cols:
            continue
        bad = cols[f"{prefix}failure"] != ""
        with np.errstate(invalid="ignore"):  # the NaN figures of cases that did not converge
            slow = ~(cols[time_name] <= time_limit)
            sm = ~(np.minimum(cols[f"{prefix}SM_LPC_min_pct"], cols[f"{prefix}SM_HPC_min_pct"]) >= SM_FLOOR_PCT)
        limit = cols[f"{prefix}limits_exceeded"] != ""
        out |= {time_key: slow | bad, f"{prefix}SM_LPC_HPC_below_10pct": sm | bad,
                f"{prefix}limit_exceeded": limit | bad, f"{prefix}not_converged": bad}
    out["any"] = np.any([v for k, v in out.items()], axis=0)
    order = ("t95_over_5s", "SM_LPC_HPC_below_10pct", "limit_exceeded", "any", "not_converged")
    return {k: out[k] for k in order} | {k: v for k, v in out.items() if k not in order}


def _severity(cols: dict) -> np.ndarray:
    """How far a case is from passing, for ranking the worst (larger is worse): a failed
    run first (takeoff or cruise step), then the largest of the t95 overrun, the cruise
    rise time's overrun and the stall margins' shortfall, each a fraction of its
    requirement."""
    with np.errstate(invalid="ignore"):
        t95 = np.where(np.isfinite(cols["t95_s"]), cols["t95_s"], 2.0 * WINDOW_S)
        sm = np.minimum(cols["SM_LPC_min_pct"], cols["SM_HPC_min_pct"])
        score = np.maximum(t95 / T95_REQUIRED_S - 1.0, 1.0 - sm / SM_FLOOR_PCT)
        failed = cols["failure"] != ""
        if "cruise_failure" in cols:
            rise = np.where(np.isfinite(cols["cruise_rise_s"]), cols["cruise_rise_s"], 2.0 * WINDOW_S)
            sm = np.minimum(cols["cruise_SM_LPC_min_pct"], cols["cruise_SM_HPC_min_pct"])
            score = np.fmax(score, np.maximum(rise / CRUISE_RISE_REQUIRED_S - 1.0, 1.0 - sm / SM_FLOOR_PCT))
            failed = failed | (cols["cruise_failure"] != "")
    return np.where(failed, np.inf, np.nan_to_num(score, nan=np.inf))


def _cruise_summary(cols: dict) -> dict:
    """The cruise step's distributions over its converged cases (module notes)."""
    ok = cols["cruise_failure"] == ""
    out = {"condition": {"alt_m": CRUISE_ALT_M, "mach": CRUISE_MACH, "pla_from_deg": CRUISE_PLA_DEG,
                         "pla_to_deg": CRUISE_STEP_PLA_DEG, "rise_s_max": CRUISE_RISE_REQUIRED_S},
           "failed_cases": int((~ok).sum())}
    if ok.any():
        out["rise_s"] = {k: v for k, v in quantiles(cols["cruise_rise_s"][ok], figure="cruise_rise_s").items()
                         if k in ("p50", "p95", "p99", "max")}
        for k in ("SM_LPC_min_pct", "SM_HPC_min_pct", "SM_fan_min_pct", "SM_tailfan_min_pct"):
            out[k] = {q: v for q, v in quantiles(cols[f"cruise_{k}"][ok], figure=f"cruise_{k}").items()
                      if q in ("p1", "p5", "p50", "min")}
        for k in ("EGT_max_K", "N_H_max_rad_s", "Ps3_max_Pa"):
            out[k] = {q: v for q, v in quantiles(cols[f"cruise_{k}"][ok], figure=f"cruise_{k}").items()
                      if q in ("p50", "p95", "p99", "max")}
        took = [k for k in cols if k.startswith("cruise_") and k.endswith("_took_control")]
        out["regulators_took_control_fraction"] = {k.removeprefix("cruise_").removesuffix("_took_control"):
                                                   float(cols[k][ok].mean()) for k in took}
    return out


def _agreement(gradient: dict, regression: dict) -> dict:
    """How the two sensitivities of one figure compare over the inputs both give (health's:
    wear and scatter): each one's largest driver, and the rank correlation of the
    coefficients' magnitudes (Spearman's: 1 when both order the inputs alike)."""
    g, r = gradient["coefficients"], regression["coefficients"]
    names = [k for k in g if k in r]
    a, b = np.abs([g[k] for k in names]), np.abs([r[k] for k in names])
    rho = float(spearmanr(a, b).statistic) if np.ptp(a) > 0 and np.ptp(b) > 0 else float("nan")
    return {"largest_by_gradient": max(names, key=lambda k: abs(g[k])),
            "largest_by_regression": max(names, key=lambda k: abs(r[k])), "rank_correlation": rho,
            "inputs_compared": len(names)}


def fleet_summary(cols: dict, samples: FleetSamples, gradients: dict | None = None,
                  sets: HealthSets = HealthSets()) -> dict:
    """The JSON-ready answers (module notes) of a flown fleet; gradients: the mean
    sensitivities of the differentiated cases (`montecarlo_gradients.mean_sensitivities`),
    or None where none were taken; sets: the system's healths (the worst cases' inputs)."""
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
        took = [k for k in cols if k.endswith("_took_control") and not k.startswith("cruise_")]
        summary["regulators_took_control_fraction"] = {k.removesuffix("_took_control"): float(cols[k][ok].mean())
                                                       for k in took}
    if "cruise_failure" in cols:
        summary["cruise_step"] = _cruise_summary(cols)
    inputs = samples.regression_inputs()
    sens = {}
    for figure in ("t95_s", "SM_LPC_min_pct", "SM_HPC_min_pct"):
        try:
            r = regression_sensitivities(inputs, cols[figure], figure=figure)
        except InputError as err:  # too few finite cases to regress on: said, not hidden
            sens[figure] = {"regression": {"error": str(err)}}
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
    table = samples.columns(sets)
    cruise = ("cruise_failure", "cruise_limits_exceeded") if "cruise_failure" in cols else ()
    cruise_figures = [k for k in cols if k.startswith("cruise_") and k not in cruise
                      and not k.endswith("_took_control")]
    summary["worst_cases"] = [{"case": int(cols["case"][i]), "failure": str(cols["failure"][i]),
                               "limits_exceeded": str(cols["limits_exceeded"][i]),
                               **{k: float(cols[k][i]) for k in CASE_FIGURES},
                               **{k: str(cols[k][i]) for k in cruise}, **{k: float(cols[k][i]) for k in cruise_figures},
                               "inputs": {k: float(v[i]) for k, v in table.items()}} for i in order]
    return summary


def case_table(cols: dict, samples: FleetSamples, sets: HealthSets = HealthSets()):
    """The per-case table (a pyarrow Table): the case number, its inputs (the multipliers
    between the healths `sets`), its figures and outcome, one row per case."""
    data = {"case": cols["case"], **samples.columns(sets), **{k: v for k, v in cols.items() if k != "case"}}
    return pa.table({k: pa.array(np.asarray(v).tolist() if np.asarray(v).dtype == object else np.asarray(v))
                     for k, v in data.items()})


def fleet_gradients(system, ctrl, samples: FleetSamples, cols: dict, gradient_cases: int) -> dict | None:
    """The mean sensitivities (`montecarlo_gradients.mean_sensitivities`) of the first
    `gradient_cases` converged cases of a flown fleet, on this process; None for none."""
    picked = np.flatnonzero(cols["failure"] == "")[:gradient_cases]
    if picked.size == 0:
        return None
    grads = case_gradients(system, ctrl, nominal_trims(system, ctrl), samples, cols["case"][picked],
                           cols["Fn_rated_N"][picked])
    return mean_sensitivities(grads, samples, cols, system.health)


def run_montecarlo(out: Path, cases: int, *, spec: MonteCarloSpec | None = None, workers: int | None = None,
                   scheduler: str | None = None, gradient_cases: int = GRADIENT_CASES, cruise_step: bool = True,
                   system=None, ctrl=None, progress=None, force: bool = False) -> dict:
    """Draw `cases` aircraft from `spec`, fly them through the takeoff and (cruise_step)
    the cruise lever step, differentiate the first `gradient_cases` converged ones (0:
    none), write summary.json, cases.parquet, the figures and a page into `out`
    (atomically). Returns the summary."""
    from turboelectric.studies.montecarlo_page import write_page  # noqa: PLC0415 (a cycle: it imports us)

    if isinstance(cases, bool) or not isinstance(cases, (int, np.integer)) or not 1 <= cases <= CASES_MAX:
        raise InputError(f"--cases {cases!r} is not a whole number of cases in 1..{CASES_MAX:,}")
    if isinstance(gradient_cases, bool) or not isinstance(gradient_cases, (int, np.integer)) \
            or not 0 <= gradient_cases <= GRADIENT_CASES_MAX:
        raise InputError(f"--gradient-cases {gradient_cases!r} is not a whole number of cases in "
                         f"0..{GRADIENT_CASES_MAX:,}")
    spec = MonteCarloSpec() if spec is None else spec
    run = study_setup(out, system=system, ctrl=ctrl, progress=progress, force=force)
    out, system, ctrl, say = run.out, run.system, run.ctrl, run.say
    samples = draw_samples(spec, int(cases))
    say(f"flying {cases:,} takeoffs" + (" and cruise steps" if cruise_step else "") + f" in blocks of {BLOCK}"
        + (f" on {workers} Dask workers" if workers else f" on the cluster at {scheduler}" if scheduler else ""))
    t0 = time.perf_counter()
    tenth = max(1, int(cases) // 10)
    told = [0]

    def flown(done):
        if done >= told[0] + tenth or done == cases:  # a line per tenth of the fleet, not per block
            told[0] = done
            say(f"flown {done:,} of {cases:,} aircraft")

    cols = fly_fleet(system, ctrl, samples, workers=workers, scheduler=scheduler, cruise=bool(cruise_step),
                     progress=flown)
    wall = time.perf_counter() - t0
    gradients, grad_wall, grad_error = None, 0.0, None
    n_grad = min(int(gradient_cases), int((cols["failure"] == "").sum()))
    if n_grad:
        say(f"differentiating {n_grad} converged cases by their health scalars on this process (forward mode "
            "through the loop; its first compilation takes minutes)")
        t1 = time.perf_counter()
        try:
            gradients = fleet_gradients(system, ctrl, samples, cols, n_grad)
        except Exception as err:  # noqa: BLE001  (a flown fleet is kept: the summary says what failed)
            grad_error = f"{type(err).__name__}: {err}"
            say(f"the gradients failed ({grad_error}); the fleet's results are written without them")
        grad_wall = time.perf_counter() - t1
    summary = fleet_summary(cols, samples, gradients, system.health)
    if grad_error is not None:
        for entry in summary["sensitivities"].values():
            entry["gradient"] = {"error": grad_error}
    simulated = float(cases) * N_STEPS * DT * (2 if cruise_step else 1)
    summary["timing"] = {"fleet_wall_s": wall, "cases_per_s": cases / wall, "real_time_factor": simulated / wall,
                         "gradients_wall_s": grad_wall}
    summary["sampling"] = {"method": spec.sampling, "seed": spec.seed}
    summary["workers"] = workers if workers else (scheduler or "this process")
    with atomic_folder(out, force=force) as tmp:
        pq.write_table(case_table(cols, samples, system.health), tmp / "cases.parquet")
        write_page(tmp, summary, cols)
        write_json(tmp / "summary.json", summary)
    return summary
