"""What one takeoff run is measured by (studies.takeoff's module notes): the times to 95 %
of rated thrust, the stall margins after the step, the peak EGT, the use of each FADEC
maximum and the spans in which each limit regulator held the fuel, as typed summaries;
and the takeoff study's summary. The takeoff study, the tuning, the hybrid study and the
tests read the same metrics.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from turboelectric.control.closed_loop import (
    ACTIVE_NAMES,
    DT,
    RECORDED_COLUMN,
    TAILFAN_ACTIVE_NAMES,
    TAILFAN_RECORDED_COLUMN,
)
from turboelectric.report.summary import PerGTF, PerMachine, Record, optional

__all__ = ["EGTDesignedLimit", "LimitUse", "RatedThrust", "RegulatorSpan", "T95", "TakeoffFindings", "TakeoffMetrics",
           "TakeoffSummary", "VBVBaselineRule", "active_spans", "limit_use", "summarize", "time_to_fraction"]

STEP_TIME_S = 1.0


@dataclass(frozen=True)
class T95(Record):
    """Time from the step to 95 % of rated thrust [s]; inf if never reached."""

    GTF1: float
    GTF2: float
    tailfan: float
    total: float


@dataclass(frozen=True)
class RegulatorSpan(Record):
    """A run of samples in which one limit regulator held the fuel (or the tail fan's power)."""

    regulator: str
    t_start_s: float
    t_end_s: float


@dataclass(frozen=True)
class LimitUse(Record):
    """The peak of each FADEC maximum over the run [% of the limit, 100 = on it]."""

    N_L: float
    N_H: float
    Ps3: float
    EGT: float


@dataclass(frozen=True)
class RatedThrust(Record):
    """Rated takeoff thrust [N]: per GTF, of the tail fan and in total."""

    GTF: float
    tailfan: float
    total: float


@dataclass(frozen=True)
class TakeoffMetrics(Record):
    """The metrics of one run (module notes); limit_use_pct only where the controller's
    limits were given."""

    t95_s: T95
    SM_LPC_min_pct: PerGTF[float]
    SM_HPC_min_pct: PerGTF[float]
    SM_fan_min_pct: PerMachine
    EGT_max_K: PerGTF[float]
    limits_active: PerGTF[tuple[RegulatorSpan, ...]]
    tailfan_limits_active: tuple[RegulatorSpan, ...]
    rated_thrust_N: RatedThrust
    limit_use_pct: PerGTF[LimitUse] | None = optional()


@dataclass(frozen=True)
class EGTDesignedLimit(Record):
    """The Fig. 12 case flown on the EGT limit as designed (the raise undone)."""

    EGT_limit_K: float
    egt_raise_undone_fraction: float
    EGT_regulator_in_control: PerGTF[bool]
    EGT_regulator_holds_at_end: PerGTF[bool]
    t95_s: T95
    EGT_max_K: PerGTF[float]
    limits_active: PerGTF[tuple[RegulatorSpan, ...]]


@dataclass(frozen=True)
class VBVBaselineRule(Record):
    """The Fig. 12 case flown with the VBV on its baseline rule alone."""

    SM_LPC_min_pct: PerGTF[float]
    SM_HPC_min_pct: PerGTF[float]
    t95_s: T95


@dataclass(frozen=True)
class TakeoffFindings(Record):
    """The paper's two takeoff findings (module notes)."""

    EGT_designed_limit: EGTDesignedLimit
    VBV_baseline_rule: VBVBaselineRule


@dataclass(frozen=True)
class TakeoffSummary(Record):
    """The takeoff study: each case flown, by name, and the findings where they were run."""

    cases: dict[str, TakeoffMetrics]
    step_time_s: float
    pla_deg: tuple[float, float]
    egt_raise: float
    findings: TakeoffFindings | None = optional()


def time_to_fraction(t, y, target, t0):
    """First time after t0 at which y reaches target, minus t0 [s]; inf if never."""
    t, y = np.asarray(t), np.asarray(y)
    hit = np.nonzero((t >= t0) & (y >= target))[0]
    return round(float(t[hit[0]] - t0), 6) if hit.size else float("inf")


def active_spans(t, active, names, skip=0) -> tuple[RegulatorSpan, ...]:
    """The runs of each regulator other than index `skip`, in time order."""
    t, active = np.asarray(t), np.asarray(active)
    spans = []
    start = 0
    for k in range(1, active.size + 1):
        if k == active.size or active[k] != active[start]:
            if int(active[start]) != skip:
                spans.append(RegulatorSpan(regulator=names[int(active[start])], t_start_s=round(float(t[start]), 6),
                                           t_end_s=round(float(t[k - 1] + DT), 6)))
            start = k
    return tuple(spans)


def limit_use(result, limits) -> PerGTF[LimitUse]:
    """How close each GTF came to each FADEC maximum; `limits` the controller's GTFLimits
    (leading axis 2)."""
    gtf = np.asarray(result.records["gtf"])
    col = RECORDED_COLUMN

    def of(i):
        return LimitUse(**{name: float(gtf[:, i, col[name]].max() / np.asarray(getattr(limits, f"{name}_max"))[i]
                                       * 100.0) for name in ("N_L", "N_H", "Ps3", "EGT")})

    return PerGTF(GTF1=of(0), GTF2=of(1))


def summarize(result, rated_gtf_N, rated_total_N, rated_tailfan_N, step_time_s=STEP_TIME_S,
              limits=None) -> TakeoffMetrics:
    """The metrics of one run; with the controller's GTFLimits, also how much of each limit
    it used (`limit_use`)."""
    t = np.asarray(result.t)
    rec = {k: np.asarray(v) for k, v in result.records.items()}
    gtf = rec["gtf"]  # (n, 2, len(RECORDED))
    col = RECORDED_COLUMN
    Fn = gtf[:, :, col["Fn"]]
    Fn_tf = rec["tailfan"][:, TAILFAN_RECORDED_COLUMN["Fn"]]
    total = Fn.sum(axis=1) + Fn_tf
    after = t >= step_time_s

    def per_gtf(fn):
        return PerGTF(GTF1=fn(0), GTF2=fn(1))

    return TakeoffMetrics(
        t95_s=T95(GTF1=time_to_fraction(t, Fn[:, 0], 0.95 * rated_gtf_N, step_time_s),
                  GTF2=time_to_fraction(t, Fn[:, 1], 0.95 * rated_gtf_N, step_time_s),
                  tailfan=time_to_fraction(t, Fn_tf, 0.95 * rated_tailfan_N, step_time_s),
                  total=time_to_fraction(t, total, 0.95 * rated_total_N, step_time_s)),
        SM_LPC_min_pct=per_gtf(lambda i: float(gtf[after, i, col["SM_LPC"]].min())),
        SM_HPC_min_pct=per_gtf(lambda i: float(gtf[after, i, col["SM_HPC"]].min())),
        SM_fan_min_pct=PerMachine(GTF1=float(gtf[after, 0, col["SM_fan"]].min()),
                                  GTF2=float(gtf[after, 1, col["SM_fan"]].min()),
                                  tailfan=float(rec["tailfan"][after, TAILFAN_RECORDED_COLUMN["SM_fan"]].min())),
        EGT_max_K=per_gtf(lambda i: float(gtf[:, i, col["EGT"]].max())),
        limits_active=per_gtf(lambda i: active_spans(t, rec["active"][:, i], ACTIVE_NAMES)),
        tailfan_limits_active=active_spans(t, rec["tailfan_active"], TAILFAN_ACTIVE_NAMES),
        rated_thrust_N=RatedThrust(GTF=rated_gtf_N, tailfan=rated_tailfan_N, total=rated_total_N),
        limit_use_pct=None if limits is None else limit_use(result, limits))
