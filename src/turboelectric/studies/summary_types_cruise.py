"""The typed summaries of the studies at cruise and along the mission: the power split
(studies.powersplit) and the 900 nmi mission (studies.mission); studies.summary_types
says what the summaries are for and has the others.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from turboelectric.control.closed_loop_records import LimitViolation
from turboelectric.report.summary import Record, optional

# -- the power split at cruise (studies.powersplit) -----------------------------------


@dataclass(frozen=True)
class SweepPoint(Record):
    """One steady state of the thrust-matched sweep (GTF figures are GTF1's)."""

    tailfan_PLA_deg: float
    tailfan_Nc_pct: float
    GTF_PLA_deg: float
    GTF_Nfc_pct: float
    Fn_total_N: float
    Wf_total_kg_s: float
    TSFC_kg_per_N_s: float
    GTF_P_LP_ext_W: float
    GTF_SM_HPC_pct: float
    GTF_SM_LPC_pct: float
    GTF_T4_K: float
    tailfan_thrust_fraction: float


@dataclass(frozen=True)
class SweepOptimum(Record):
    """The lowest-TSFC sweep point against the baseline; `interior` where it is not at an
    end of the sweep."""

    tailfan_PLA_deg: float
    GTF_PLA_deg: float
    tailfan_offset_deg: float
    GTF_offset_deg: float
    TSFC_change_pct: float
    extraction_change_per_string_hp: float
    interior: bool


@dataclass(frozen=True)
class GradientOptimum(Record):
    """The optimum between the sweep's points, by L-BFGS-B on the exact gradient."""

    tailfan_PLA_deg: float
    tailfan_offset_deg: float
    GTF_Nfc_pct: float
    TSFC_change_pct: float
    gradient_per_deg: float
    iterations: int
    evaluations: int
    optimizer_message: str
    GTF_within_max: bool
    offset_vs_sweep_deg: float


@dataclass(frozen=True)
class SplitAtCondition(Record):
    optimum: SweepOptimum
    baseline_TSFC_vs_nominal_pct: float
    baseline: SweepPoint
    feasible_points: int
    gradient_optimum: GradientOptimum | None = optional()


@dataclass(frozen=True)
class PowersplitPaper(Record):
    optimum: str
    machines_098: str = field(metadata={"json_name": "machines_0.98"})
    end_of_life: str


@dataclass(frozen=True)
class PowersplitSummary(Record):
    """Every case (by name) at every cruise condition (by its label, "35000 ft, M 0.80")."""

    cruise_pla_deg: float
    sweep_step_deg: float
    cases: dict[str, dict[str, SplitAtCondition]]
    paper: PowersplitPaper


# -- the 900 nmi mission (studies.mission) ---------------------------------------------


@dataclass(frozen=True)
class LeverOffsets(Record):
    """A case's lever trims at the waypoints [deg]."""

    t_s: tuple[float, ...]
    GTF: tuple[float, ...]
    tailfan: tuple[float, ...]


@dataclass(frozen=True)
class MissionCase(Record):
    """One case flown (studies.mission's module notes). The lever group where the case's
    levers were trimmed, the changes against the nominal case where it was flown."""

    health: tuple[str, str]
    lever_rule: str
    cruise_TSFC_kg_per_N_s: float
    cruise_Fn_N: float
    SM_HPC_mean_pct: float
    power_extracted_mean_W: float
    fuel_burned_kg: float
    SM_LPC_min_pct: float
    SM_LPC_min_at_s: float
    SM_LPC_min_phase: str
    SM_LPC_below_10pct_s: float
    SM_HPC_min_pct: float
    EGT_max_K: float
    EGT_max_at_s: float
    EGT_max_phase: str
    EGT_limit_K: float
    limit_violations: tuple[LimitViolation, ...]
    chord_iterations_per_step: float
    GTF_lever_offset_cruise_deg: float | None = optional()
    tailfan_lever_offset_cruise_deg: float | None = optional()
    lever_offsets_deg: LeverOffsets | None = optional()
    thrust_shortfall_max_pct: float | None = optional()
    cruise_TSFC_change_pct: float | None = optional()
    cruise_Fn_change_pct: float | None = optional()
    SM_HPC_mean_change_pct: float | None = optional()
    power_extracted_mean_change_pct: float | None = optional()
    power_extracted_cruise_change_pct: float | None = optional()
    fuel_burned_change_pct: float | None = optional()


@dataclass(frozen=True)
class OptimizedPaper(Record):
    cruise_TSFC_change_pct: float
    power_extracted_cruise_change_pct: float


@dataclass(frozen=True)
class DeterioratedPaper(Record):
    SM_HPC_mean_change_pct: float
    power_extracted_mean_change_pct: float


@dataclass(frozen=True)
class MissionPaper(Record):
    """The paper's Fig. 16 figures (its text) [%]."""

    optimized: OptimizedPaper
    deteriorated: DeterioratedPaper


@dataclass(frozen=True)
class MissionSummary(Record):
    """The mission: its profile's range and duration, each case by name (nominal,
    deteriorated, optimized), the paper's figures and where ours may differ."""

    range_nmi: float
    duration_s: float
    samples: int
    cruise_window_s: tuple[float, float] | None
    cases: dict[str, MissionCase]
    profile: str
    wall_s: float
    paper: MissionPaper
    differences: str
