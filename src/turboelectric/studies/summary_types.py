"""The typed summaries the studies hand on: what a study found, by name, as it crosses into
the paper's findings, the command line's text and the tests. Their JSON (summary.json,
`--json`) is `report.writer.jsonable` of them (report.summary: the base and its rules), so
the documents a user reads keep their keys while the code reads attributes: a renamed
quantity fails where it is read, not as a missing key at the end of a run.

A mapping stays a mapping only where its keys are the user's choice (the cases a run
flew, the flight conditions of a sweep) or a table read whole; the machines of the system
(GTF1, GTF2, the tail fan) and the health states are fields.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from turboelectric.report.summary import ByHealth, PerGTF, PerMachine, Record, Spread, optional
from turboelectric.studies.summary_types_cruise import MissionSummary, PowersplitSummary
from turboelectric.studies.takeoff_metrics import TakeoffSummary
from turboelectric.validation.compare import PathMeans, SecondsPerPoint
from turboelectric.validation.table1 import GTFTable1, TailfanTableA1

__all__ = ["ByHealth", "PerGTF", "PerMachine", "Record", "Spread", "optional"]  # and the summaries below


# -- the controller design (studies.controller) ---------------------------------------


@dataclass(frozen=True)
class Node(Record):
    """A PWLM node: flight condition and power setting."""

    alt_ft: float
    mach: float
    Nfc_pct: float


@dataclass(frozen=True)
class MarginRequirement(Record):
    GM_dB: float
    PM_deg: float


@dataclass(frozen=True)
class TailfanLoops(Record):
    """The tail fan's loops as its design read them."""

    nodes: int
    design_GM_dB_min: float
    design_PM_deg_min: float


@dataclass(frozen=True)
class IdleToMax(Record):
    idle: float
    max: float


@dataclass(frozen=True)
class Range(Record):
    min: float
    max: float


@dataclass(frozen=True)
class AccelerationSchedule(Record):
    Ndot_corrected_rad_s2: Range
    sea_level_static_Ndot_corrected_rad_s2: IdleToMax
    SM_HPC_floor_pct: float
    budget_fraction: float


@dataclass(frozen=True)
class ControllerSummary(Record):
    """The designed controller's loops checked by python-control at every PWLM node.
    `limits`: the designed limits as the report shows them, keyed by limit and unit (a
    table of the rules of control.limits, read whole)."""

    points: int
    GM_dB_min: float
    GM_dB_min_at: Node
    PM_deg_min: float
    PM_deg_min_at: Node
    crossover_rad_s: Spread
    count_GM_below_6dB: int
    count_PM_below_60deg: int
    requirement: MarginRequirement
    tailfan: TailfanLoops
    limits: dict[str, float]
    acceleration_schedule: AccelerationSchedule | None = optional()
    egt_raise: float | None = optional()
    system: str | None = optional()


# -- the envelope study on the PWLM (studies.envelope_response) ----------------------


@dataclass(frozen=True)
class RiseTimes(Record):
    """Rise time 10-90 % over the points [s]: inf where a point never rises."""

    median: float
    p95: float
    max: float
    min: float


@dataclass(frozen=True)
class TailfanRiseTimes(Record):
    median: float
    p95: float
    max: float
    nodes: int


@dataclass(frozen=True)
class LimiterUse(Record):
    """Points at which a limit regulator took control at some sample, and the share of all
    samples it held."""

    points: int
    share_of_samples: float


@dataclass(frozen=True)
class EnvelopePaper(Record):
    """What the paper says of the same study (its Fig. 10, 11 in words)."""

    rise_time: str
    count_SM_HPC_below_10pct: str
    tailfan: str


@dataclass(frozen=True)
class EnvelopeSummary(Record):
    """The 10 % PLA step at every envelope point. `limiters`: by regulator, those that took
    control anywhere; `nonlinear_comparison`: the table of the points rerun on the
    nonlinear loop, where it was run."""

    points: int
    rise_time_s: RiseTimes
    count_rise_over_3s: int
    count_rise_over_5s: int
    count_SM_HPC_below_10pct: int
    count_SM_HPC_below_10pct_at_start: int  # of those, the points already below it before the step
    count_never_rising: int
    count_started_at_altitude_idle: int  # below the altitude idle: the step starts from that idle
    SM_HPC_min_pct: float
    SM_LPC_min_pct: float
    overshoot_max_pct: float
    count_limiter_active: int
    limiters: dict[str, LimiterUse]
    tailfan_rise_time_s: TailfanRiseTimes
    paper: EnvelopePaper
    nonlinear_comparison: list[dict] | None = optional()


# -- the detailed electrical model against the power flow (studies.electrical_compare) --


@dataclass(frozen=True)
class DiffStats(Record):
    """One quantity's difference, detailed model over power flow, along the takeoff [%]."""

    max_transient_diff_pct: float
    max_transient_diff_at_s: float
    steady_diff_pct: float
    initial_diff_pct: float


@dataclass(frozen=True)
class DiffBounds(Record):
    """The paper's bounds on the differences [%]."""

    max_transient_diff_pct: float
    steady_diff_pct: float


@dataclass(frozen=True)
class ElectricalCompareSummary(Record):
    """The three powers of Fig. 13 and the tail-fan speed, each detailed against power flow;
    the fan map's torque against the power flow's shaft balance; what the run cost."""

    generator_power: DiffStats
    tailfan_required_power: DiffStats
    motor_power: DiffStats
    tailfan_speed: DiffStats
    fan_map_vs_powerflow_torque: DiffStats
    speed_command: str
    detailed_wall_with_compile_s: float
    simulated_s: float
    integrator_step_s: float
    DC_link_range_V: tuple[float, float]
    paper: DiffBounds
    differences: str


# -- the GTF layer's steady results (studies.steady_stage) ---------------------------


@dataclass(frozen=True)
class SteadyEnvelope(Record):
    """The 726-point steady envelope of one health state."""

    points: int
    converged_count: int
    max_residual_norm: float
    solve_s: float
    solve_per_point_s: float
    SM_LPC_min_pct: float
    SM_HPC_min_pct: float
    SM_fan_min_pct: float
    T4_max_K: float
    EGT_max_K: float
    Fn_max_N: float


@dataclass(frozen=True)
class FlightPoint(Record):
    alt_m: float
    mach: float
    Nfc_pct: float


@dataclass(frozen=True)
class ExtractionSweep(Record):
    """The LP-extraction sweep at one condition; `rows` its table (extraction_sweep.csv)."""

    condition: FlightPoint
    rows: list[dict]


@dataclass(frozen=True)
class Headline(Record):
    """The few figures `turboelectric paper` prints."""

    design_Fn_N: float
    design_TSFC_kg_per_N_s: float
    design_BPR: float
    design_LP_extraction_W: float
    envelope_points_converged: str
    envelope_solve_s: float


@dataclass(frozen=True)
class SteadySummary(Record):
    """The GTF layer's steady results. `design_point`: the design point's record
    (report.records.gtf_point_record, the `design` command's JSON)."""

    design_point: dict
    envelope: ByHealth[SteadyEnvelope]
    extraction_sweep: ExtractionSweep
    headline: Headline


# -- Table 1, A.1 against pyCycle (studies.validation_page) --------------------------


@dataclass(frozen=True)
class LiveValidation(Record):
    """Live pyCycle points run with the report (--validate-live)."""

    points: int
    failed_points: int
    core: PathMeans
    bypass: PathMeans
    per_point_s: SecondsPerPoint


@dataclass(frozen=True)
class ValidationSummary(Record):
    """Table 1 (each health, its per-point rows left in the page's CSV), Table A.1 and the
    live points where run."""

    new: GTFTable1
    eol: GTFTable1
    tailfan: TailfanTableA1
    live: LiveValidation | None = optional()


# -- the paper's run (studies.paper) ---------------------------------------------------


@dataclass(frozen=True)
class PaperSummary(Record):
    """Each stage's summary (those the run ran), then the front page's tables: our findings
    next to the paper's, the assumptions, the model's notes met on the way, and the wall
    time of each stage [s]."""

    steady: SteadySummary | None = optional()
    headline: Headline | None = optional()
    validation: ValidationSummary | None = optional()
    controller: ControllerSummary | None = optional()
    takeoff: TakeoffSummary | None = optional()
    electrical_compare: ElectricalCompareSummary | None = optional()
    envelope_response: EnvelopeSummary | None = optional()
    powersplit: PowersplitSummary | None = optional()
    mission: MissionSummary | None = optional()
    findings: list[dict] = field(default_factory=list)
    assumptions: list[dict] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    stage_wall_s: dict[str, float] = field(default_factory=dict)
