"""The Monte Carlo study's answers as typed summaries (`turboelectric montecarlo`'s JSON,
issue 21's keys): the requirements each case is held to and which cases fail them, the
distributions of the figures, the worst cases, the sensitivities the two ways side by side
(studies.montecarlo's module notes), and `fleet_summary`, which computes them from the
flown fleet's per-case columns.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.stats import spearmanr

from turboelectric.control.limits import SM_FLOOR_PCT
from turboelectric.errors import InputError
from turboelectric.report.summary import Record, optional
from turboelectric.studies.montecarlo_cruise import CRUISE_ALT_M, CRUISE_MACH, CRUISE_PLA_DEG, CRUISE_STEP_PLA_DEG
from turboelectric.studies.montecarlo_fleet import CASE_FIGURES, WINDOW_S
from turboelectric.studies.montecarlo_inputs import FleetSamples
from turboelectric.studies.montecarlo_stats import FailureProbability, p_fail, quantiles, regression_sensitivities
from turboelectric.systems.parameters import HealthSets

__all__ = ["CRUISE_RISE_REQUIRED_S", "T95_REQUIRED_S", "WORST", "Agreement", "CruiseStepSummary", "FailureRates",
           "FigureSensitivity", "FleetSummary", "GradientSensitivity", "LowerTail", "RegressionSensitivity",
           "SensitivityFigures", "Unavailable", "UpperTail", "fleet_summary"]

T95_REQUIRED_S = 5.0  # 14 CFR 33.73: idle to 95 % of rated takeoff thrust within 5 s
# the cruise step's rise time held to the envelope study's bound (*assumed* a requirement:
# the paper reports every PWLM point's rise within 5 s, Fig. 10)
CRUISE_RISE_REQUIRED_S = 5.0
WORST = 20  # worst cases listed with their inputs


@dataclass(frozen=True)
class FailureRates(Record):
    """The share of cases failing each requirement (studies.montecarlo's module notes), the
    cruise step's where it was flown; `any`: failing any requirement of either flight."""

    t95_over_5s: FailureProbability
    SM_LPC_HPC_below_10pct: FailureProbability
    limit_exceeded: FailureProbability
    any: FailureProbability
    not_converged: FailureProbability
    cruise_rise_over_5s: FailureProbability | None = optional()
    cruise_SM_LPC_HPC_below_10pct: FailureProbability | None = optional()
    cruise_limit_exceeded: FailureProbability | None = optional()
    cruise_not_converged: FailureProbability | None = optional()


@dataclass(frozen=True)
class Requirements(Record):
    t95_s_max: float
    SM_min_pct: float
    t95_window_s: float


@dataclass(frozen=True)
class UpperTail(Record):
    """A figure held below a limit: its median, upper percentiles and largest value."""

    p50: float
    p95: float
    p99: float
    max: float


@dataclass(frozen=True)
class LowerTail(Record):
    """A figure held above a floor: its lower percentiles, median and least value."""

    p1: float
    p5: float
    p50: float
    min: float


@dataclass(frozen=True)
class CruiseCondition(Record):
    alt_m: float
    mach: float
    pla_from_deg: float
    pla_to_deg: float
    rise_s_max: float


@dataclass(frozen=True)
class CruiseStepSummary(Record):
    """The cruise step over its converged cases; the distributions where any converged.
    `regulators_took_control_fraction`: by regulator, the share of cases it took control in."""

    condition: CruiseCondition
    failed_cases: int
    rise_s: UpperTail | None = optional()
    SM_LPC_min_pct: LowerTail | None = optional()
    SM_HPC_min_pct: LowerTail | None = optional()
    SM_fan_min_pct: LowerTail | None = optional()
    SM_tailfan_min_pct: LowerTail | None = optional()
    EGT_max_K: UpperTail | None = optional()
    N_H_max_rad_s: UpperTail | None = optional()
    Ps3_max_Pa: UpperTail | None = optional()
    regulators_took_control_fraction: dict[str, float] | None = optional()


@dataclass(frozen=True)
class Unavailable(Record):
    """A sensitivity that could not be taken, and why."""

    error: str


@dataclass(frozen=True)
class RegressionSensitivity(Record):
    """Standardized linear-regression coefficients over the samples, by input, largest first."""

    method: str
    r2: float
    cases: int
    cases_left_out: int
    coefficients: dict[str, float]


@dataclass(frozen=True)
class GradientSensitivity(Record):
    """The mean derivative of the differentiable loop by each input, and standardized
    (`coefficients`, largest first; studies.montecarlo_gradients)."""

    method: str
    cases: int
    cases_left_out: int
    mean_derivative: dict[str, float]
    coefficients: dict[str, float]


@dataclass(frozen=True)
class Agreement(Record):
    """Where the two ways agree: each one's largest driver and the rank correlation of the
    coefficients' magnitudes (Spearman's) over the inputs both give."""

    largest_by_gradient: str
    largest_by_regression: str
    rank_correlation: float
    inputs_compared: int


@dataclass(frozen=True)
class FigureSensitivity(Record):
    regression: RegressionSensitivity | Unavailable | None = optional()
    gradient: GradientSensitivity | Unavailable | None = optional()
    agreement: Agreement | None = optional()


@dataclass(frozen=True)
class SensitivityFigures(Record):
    """One entry per figure the sensitivities are taken of (those given)."""

    t95_s: FigureSensitivity | GradientSensitivity | Unavailable | None = optional()
    SM_LPC_min_pct: FigureSensitivity | GradientSensitivity | Unavailable | None = optional()
    SM_HPC_min_pct: FigureSensitivity | GradientSensitivity | Unavailable | None = optional()


@dataclass(frozen=True)
class Timing(Record):
    fleet_wall_s: float
    cases_per_s: float
    real_time_factor: float
    gradients_wall_s: float


@dataclass(frozen=True)
class Sampling(Record):
    method: str
    seed: int


@dataclass(frozen=True)
class FleetSummary(Record):
    """The fleet's answers (studies.montecarlo's module notes). The distributions only where
    some takeoff converged; `worst_cases`: the WORST cases' rows (figures and inputs), a
    table; timing, sampling and workers as the run sets them."""

    cases: int
    failed_cases: int
    p_fail: FailureRates
    requirements: Requirements
    t95_s: UpperTail | None = optional()
    SM_LPC_min_pct: LowerTail | None = optional()
    SM_HPC_min_pct: LowerTail | None = optional()
    SM_fan_min_pct: LowerTail | None = optional()
    SM_tailfan_min_pct: LowerTail | None = optional()
    EGT_max_K: UpperTail | None = optional()
    N_H_max_rad_s: UpperTail | None = optional()
    Ps3_max_Pa: UpperTail | None = optional()
    regulators_took_control_fraction: dict[str, float] | None = optional()
    cruise_step: CruiseStepSummary | None = optional()
    sensitivities: SensitivityFigures = SensitivityFigures()
    worst_cases: list[dict] = field(default_factory=list)
    timing: Timing | None = optional()
    sampling: Sampling | None = optional()
    workers: int | str | None = optional()


def _requirements(cols: dict) -> dict[str, np.ndarray]:
    """Per requirement (FailureRates' fields), which cases fail it (module notes); the
    cruise step's where it was flown, and `any` over all of them."""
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


def _upper(values, figure) -> UpperTail:
    return UpperTail(**{k: v for k, v in quantiles(values, figure=figure).items() if k in ("p50", "p95", "p99", "max")})


def _lower(values, figure) -> LowerTail:
    return LowerTail(**{k: v for k, v in quantiles(values, figure=figure).items() if k in ("p1", "p5", "p50", "min")})


def _distributions(cols: dict, ok, prefix: str = "") -> dict:
    """The figures' tails over the cases `ok` (FleetSummary's and CruiseStepSummary's fields)."""
    out = {}
    if prefix:
        out["rise_s"] = _upper(cols["cruise_rise_s"][ok], "cruise_rise_s")
    else:
        out["t95_s"] = _upper(cols["t95_s"][ok], "t95_s")
    for k in ("SM_LPC_min_pct", "SM_HPC_min_pct", "SM_fan_min_pct", "SM_tailfan_min_pct"):
        out[k] = _lower(cols[f"{prefix}{k}"][ok], f"{prefix}{k}")
    for k in ("EGT_max_K", "N_H_max_rad_s", "Ps3_max_Pa"):
        out[k] = _upper(cols[f"{prefix}{k}"][ok], f"{prefix}{k}")
    took = [k for k in cols if k.endswith("_took_control") and k.startswith(prefix)
            and (prefix or not k.startswith("cruise_"))]
    out["regulators_took_control_fraction"] = {k.removeprefix(prefix).removesuffix("_took_control"):
                                               float(cols[k][ok].mean()) for k in took}
    return out


def _cruise_summary(cols: dict) -> CruiseStepSummary:
    """The cruise step's distributions over its converged cases (module notes)."""
    ok = cols["cruise_failure"] == ""
    return CruiseStepSummary(
        condition=CruiseCondition(alt_m=CRUISE_ALT_M, mach=CRUISE_MACH, pla_from_deg=CRUISE_PLA_DEG,
                                  pla_to_deg=CRUISE_STEP_PLA_DEG, rise_s_max=CRUISE_RISE_REQUIRED_S),
        failed_cases=int((~ok).sum()), **(_distributions(cols, ok, "cruise_") if ok.any() else {}))


def _agreement(gradient: GradientSensitivity, regression: RegressionSensitivity) -> Agreement:
    """How the two sensitivities of one figure compare over the inputs both give (health's:
    wear and scatter): each one's largest driver, and the rank correlation of the
    coefficients' magnitudes (Spearman's: 1 when both order the inputs alike)."""
    g, r = gradient.coefficients, regression.coefficients
    names = [k for k in g if k in r]
    a, b = np.abs([g[k] for k in names]), np.abs([r[k] for k in names])
    rho = float(spearmanr(a, b).statistic) if np.ptp(a) > 0 and np.ptp(b) > 0 else float("nan")
    return Agreement(largest_by_gradient=max(names, key=lambda k: abs(g[k])),
                     largest_by_regression=max(names, key=lambda k: abs(r[k])), rank_correlation=rho,
                     inputs_compared=len(names))


def _sensitivities(cols: dict, samples: FleetSamples, gradients: SensitivityFigures | None,
                   gradient_error: str | None) -> SensitivityFigures:
    inputs = samples.regression_inputs()
    sens = {}
    for figure in ("t95_s", "SM_LPC_min_pct", "SM_HPC_min_pct"):
        try:
            r = regression_sensitivities(inputs, cols[figure], figure=figure)
        except InputError as err:  # too few finite cases to regress on: said, not hidden
            regression = Unavailable(error=str(err))
        else:
            ranked = sorted(r.coefficients.items(), key=lambda kv: -abs(kv[1]))
            # the cases left out: not converged, or (t95) never reaching 95 % in the window
            regression = RegressionSensitivity(method="standardized linear regression over the samples", r2=r.r2,
                                               cases=r.cases, cases_left_out=int(samples.n - r.cases),
                                               coefficients=dict(ranked))
        g = getattr(gradients, figure) if gradients is not None else None
        if gradient_error is not None:
            g = Unavailable(error=gradient_error)
        agree = (_agreement(g, regression) if isinstance(g, GradientSensitivity)
                 and isinstance(regression, RegressionSensitivity) else None)
        sens[figure] = FigureSensitivity(regression=regression, gradient=g, agreement=agree)
    return SensitivityFigures(**sens)


def fleet_summary(cols: dict, samples: FleetSamples, gradients: SensitivityFigures | None = None,
                  sets: HealthSets = HealthSets(), *, gradient_error: str | None = None) -> FleetSummary:
    """The answers (module notes) of a flown fleet, its per-case columns `cols`; gradients:
    the mean sensitivities of the differentiated cases (`montecarlo_gradients.
    mean_sensitivities`), or None where none were taken; gradient_error: why they failed,
    where they did; sets: the system's healths (the worst cases' inputs)."""
    ok = cols["failure"] == ""
    order = np.argsort(-_severity(cols), kind="stable")[:WORST]
    table = samples.columns(sets)
    cruise = ("cruise_failure", "cruise_limits_exceeded") if "cruise_failure" in cols else ()
    cruise_figures = [k for k in cols if k.startswith("cruise_") and k not in cruise
                      and not k.endswith("_took_control")]
    worst = [{"case": int(cols["case"][i]), "failure": str(cols["failure"][i]),
              "limits_exceeded": str(cols["limits_exceeded"][i]),
              **{k: float(cols[k][i]) for k in CASE_FIGURES},
              **{k: str(cols[k][i]) for k in cruise}, **{k: float(cols[k][i]) for k in cruise_figures},
              "inputs": {k: float(v[i]) for k, v in table.items()}} for i in order]
    figures = {k: cols[k] for k in CASE_FIGURES} | {k: v for k, v in cols.items() if k.endswith("_took_control")}
    return FleetSummary(
        cases=int(samples.n), failed_cases=int((~ok).sum()),
        p_fail=FailureRates(**{k: p_fail(v) for k, v in _requirements(cols).items()}),
        requirements=Requirements(t95_s_max=T95_REQUIRED_S, SM_min_pct=SM_FLOOR_PCT, t95_window_s=WINDOW_S),
        **(_distributions(figures, ok) if ok.any() else {}),
        cruise_step=_cruise_summary(cols) if "cruise_failure" in cols else None,
        sensitivities=_sensitivities(cols, samples, gradients, gradient_error), worst_cases=worst)
