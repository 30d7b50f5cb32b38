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

import dataclasses
import functools
import time
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from turboelectric.control.closed_loop import DT
from turboelectric.errors import InputError
from turboelectric.report.writer import atomic_folder, release_memory, write_json
from turboelectric.studies.montecarlo_dask import fly_on_cluster
from turboelectric.studies.montecarlo_fleet import (
    BLOCK,
    N_STEPS,
    flight_order,
    fly_blocks,
    in_case_order,
    nominal_trims,
)
from turboelectric.studies.montecarlo_gradients import case_gradients, mean_sensitivities
from turboelectric.studies.montecarlo_inputs import FleetSamples, MonteCarloSpec, draw_samples
from turboelectric.studies.montecarlo_page import write_page
from turboelectric.studies.montecarlo_summary import (
    T95_REQUIRED_S,
    WORST,
    FleetSummary,
    Sampling,
    SensitivityFigures,
    Timing,
    fleet_summary,
)
from turboelectric.studies.runner import study_setup
from turboelectric.systems.parameters import HealthSets

__all__ = ["CASES_MAX", "GRADIENT_CASES", "GRADIENT_CASES_MAX", "T95_REQUIRED_S", "WORST", "case_table",
           "fleet_gradients", "fleet_summary", "fly_fleet", "run_montecarlo"]

CASES_MAX = 1_000_000
# cases differentiated for the sensitivities: enough for a mean slope, few beside the fleet;
# the most a run takes (they are differentiated on this process, a few at a time)
GRADIENT_CASES = 32
GRADIENT_CASES_MAX = 1024


def fly_fleet(system, ctrl, samples: FleetSamples, *, workers: int | None = None, scheduler: str | None = None,
              cruise: bool = True, progress=None) -> dict:
    """Every case's figures, in case order, flown in the fleet's flight order
    (`studies.montecarlo_fleet`) through the takeoff and, with cruise, the cruise step
    (`studies.montecarlo_cruise`), on this process or on a Dask cluster
    (`studies.montecarlo_dask`); progress(cases done)."""
    nominal = functools.partial(nominal_trims, system, ctrl, cruise=cruise)
    order = flight_order(samples)
    flown = samples.take(order)
    if workers is None and scheduler is None:
        cols = fly_blocks(system, ctrl, nominal(), flown, range(-(-samples.n // BLOCK)), progress=progress)
    else:
        # solved here while the workers compile
        cols = fly_on_cluster(system, ctrl, nominal, flown, workers=workers, scheduler=scheduler, progress=progress)
    return in_case_order(cols, order)


def case_table(cols: dict, samples: FleetSamples, sets: HealthSets = HealthSets()):
    """The per-case table (a pyarrow Table): the case number, its inputs (the multipliers
    between the healths `sets`), its figures and outcome, one row per case."""
    data = {"case": cols["case"], **samples.columns(sets), **{k: v for k, v in cols.items() if k != "case"}}
    return pa.table({k: pa.array(np.asarray(v).tolist() if np.asarray(v).dtype == object else np.asarray(v))
                     for k, v in data.items()})


def fleet_gradients(system, ctrl, samples: FleetSamples, cols: dict, gradient_cases: int) -> SensitivityFigures | None:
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
                   system=None, ctrl=None, progress=None, force: bool = False) -> FleetSummary:
    """Draw `cases` aircraft from `spec`, fly them through the takeoff and (cruise_step)
    the cruise lever step, differentiate the first `gradient_cases` converged ones (0:
    none), write summary.json, cases.parquet, the figures and a page into `out`
    (atomically). Returns the summary."""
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
    release_memory()  # the design's programs: the fleet needs none of them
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
        release_memory()  # what the fleet traced: the gradients' program is the largest (kept programs stay)
        try:
            gradients = fleet_gradients(system, ctrl, samples, cols, n_grad)
        except Exception as err:  # noqa: BLE001  (a flown fleet is kept: the summary says what failed)
            grad_error = f"{type(err).__name__}: {err}"
            say(f"the gradients failed ({grad_error}); the fleet's results are written without them")
        grad_wall = time.perf_counter() - t1
    simulated = float(cases) * N_STEPS * DT * (2 if cruise_step else 1)
    summary = dataclasses.replace(
        fleet_summary(cols, samples, gradients, system.health, gradient_error=grad_error),
        timing=Timing(fleet_wall_s=wall, cases_per_s=cases / wall, real_time_factor=simulated / wall,
                      gradients_wall_s=grad_wall),
        sampling=Sampling(method=spec.sampling, seed=spec.seed),
        workers=workers if workers else (scheduler or "this process"))
    with atomic_folder(out, force=force) as tmp:
        pq.write_table(case_table(cols, samples, system.health), tmp / "cases.parquet")
        write_page(tmp, summary, cols)
        write_json(tmp / "summary.json", summary)
    return summary
