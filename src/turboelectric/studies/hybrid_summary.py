"""The hybrid study's typed summaries (`turboelectric hybrid`'s JSON): each takeoff case's
figures with and without packs, the sweep of pack powers, the smallest pack that meets the
requirements, every run's energy balance (studies.hybrid_energy), the mission both ways
(studies.hybrid_mission), the faults at cruise (studies.hybrid_faults) and the split
optimized by gradient (studies.hybrid_split).
"""

from __future__ import annotations

from dataclasses import dataclass

from turboelectric.report.summary import Record, optional

__all__ = ["Balance", "CaseMetrics", "DirectionCheck", "EMSSettings", "FaultsBothWays", "FaultWithPacks",
           "HybridMission", "HybridSummary", "HybridTakeoff", "HybridTakeoffs", "PackSummary", "PackSweepPoint",
           "RunBalances", "SmallestPack", "SplitEvaluation", "SplitRecord"]


@dataclass(frozen=True)
class CaseMetrics(Record):
    """One takeoff's figures (studies.hybrid.case_metrics): the total thrust's t95, the
    tail fan's, the slower GTF's, the lower of the GTFs' margins, the higher peak EGT; the
    packs' use where the run had packs."""

    t95_s: float
    t95_tailfan_s: float
    t95_gtf_s: float
    SM_LPC_min_pct: float
    SM_HPC_min_pct: float
    EGT_max_K: float
    pack_P_bus_max_kW: float | None = optional()
    pack_P_bus_min_kW: float | None = optional()
    pack_SOC_min: float | None = optional()
    pack_SOC_last: float | None = optional()
    pack_I_max_A: float | None = optional()
    pack_T_cell_max_K: float | None = optional()
    pack_throughput_kWh: float | None = optional()


@dataclass(frozen=True)
class HybridTakeoff(Record):
    """One configuration's takeoff: the worst of its cases, and each case by name."""

    t95_s: float
    SM_LPC_min_pct: float
    SM_HPC_min_pct: float
    EGT_max_K: float
    cases: dict[str, CaseMetrics]


@dataclass(frozen=True)
class HybridTakeoffs(Record):
    with_battery: HybridTakeoff
    without_battery: HybridTakeoff
    ems_law_without_pack: HybridTakeoff  # the EMS's law with no pack to give: what the law alone changes
    optimized_split: HybridTakeoff | None = optional()


@dataclass(frozen=True)
class PackSummary(Record):
    """Each bus's pack as built (none: its size zero); the masses at the assumed specific
    energies, by that energy [Wh/kg]."""

    energy_kWh: float
    power_kW: float
    n_series: float | None = optional()
    n_parallel: float | None = optional()
    nominal_energy_kWh: float | None = optional()
    usable_energy_kWh: float | None = optional()
    mass_kg_per_bus: float = 0.0
    mass_kg_total: float | None = optional()
    mass_kg_total_at_assumed_Wh_per_kg: dict[str, float] | None = optional()


@dataclass(frozen=True)
class HybridRequirements(Record):
    t95_s_below: float
    SM_min_pct: float


@dataclass(frozen=True)
class PackSweepPoint(Record):
    energy_kWh: float
    power_kW: float
    cases: dict[str, CaseMetrics]
    meets: bool


@dataclass(frozen=True)
class SmallestPack(Record):
    """The smallest pack of the sweep that meets the requirements (None, None: none does)."""

    kWh: float | None
    kW: float | None
    without_battery_meets: bool


@dataclass(frozen=True)
class Balance(Record):
    """One energy balance of a run: what is left over, what flowed, their ratio."""

    residual_J: float
    throughput_J: float
    rel_err: float


@dataclass(frozen=True)
class RunBalances(Record):
    """A run's balances (studies.hybrid_energy's module notes): each bus, the shafts, each
    engine and, with packs, each pack and its terminals; `rel_err` the largest."""

    bus1: Balance
    bus2: Balance
    shaft: Balance
    engine1: Balance
    engine2: Balance
    pack1: Balance | None = optional()
    terminal1: Balance | None = optional()
    pack2: Balance | None = optional()
    terminal2: Balance | None = optional()
    rel_err: float = 0.0


@dataclass(frozen=True)
class WithAndWithout(Record):
    without_battery: float
    with_battery: float


@dataclass(frozen=True)
class SOCRange(Record):
    start: float
    min: float
    max: float
    end: float


@dataclass(frozen=True)
class MissionBalances(Record):
    without_battery: RunBalances
    with_battery: RunBalances


@dataclass(frozen=True)
class HybridMission(Record):
    """The mission's nominal case without and with packs (studies.hybrid_mission's notes)."""

    fuel_burned_kg: WithAndWithout
    fuel_change_in_loop_kg: float
    pack_mass_kg_total: float
    aircraft_mass_kg_assumed: float
    pack_mass_fuel_kg: float
    net_fuel_effect_kg: float
    net_fuel_effect_pct: float
    SOC: SOCRange
    SOC_deficit_kWh: float
    throughput_kWh: float
    discharged_kWh: float
    charged_kWh: float
    energy_balance: MissionBalances
    profile: str | None = optional()


@dataclass(frozen=True)
class FaultWithPacks(Record):
    """An event's figures (studies.electrical_faults.FaultSummary's, those kept); with packs,
    theirs and the pack that carries the event."""

    fan_power_kept_pct: float
    fan_speed_kept_pct: float
    healthy_bus_excursion_pct: tuple[float, float]
    motor_torque_dip_pct: float
    recovery_s: float
    fan_power_before_W: float
    healthy_bus_final_V: float
    battery_P_end_W: tuple[float, float] | None = optional()
    battery_P_pack_end_W: tuple[float, float] | None = optional()
    battery_SOC_end: tuple[float, float] | None = optional()
    ride_through_s: float | None = optional()
    ride_through_limit: str | None = optional()
    carrying_string: int | None = optional()


@dataclass(frozen=True)
class FaultsBothWays(Record):
    without_battery: FaultWithPacks
    with_battery: FaultWithPacks


@dataclass(frozen=True)
class EMSSettings(Record):
    ramp_W_per_s: float
    recharge_W: float
    SOC_initial: float
    SOC_target: float
    pla_recharge_max_deg: float


@dataclass(frozen=True)
class SplitEvaluation(Record):
    """One evaluation of the split's objective (its parts) and gradient."""

    ramp_factor: tuple[float, ...]
    objective: float
    shortfall_s: float
    penalty: float
    pack_throughput_kWh: float
    failed: bool
    gradient: tuple[float, ...]


@dataclass(frozen=True)
class DirectionCheck(Record):
    """The gradient along its own direction against a central difference (None where the
    gradient is zero: no direction to check)."""

    slope: float
    central_difference: float | None
    rel_err: float | None
    h: float
    zero_gradient: bool


@dataclass(frozen=True)
class SplitRecord(Record):
    """The split's optimization (studies.hybrid_split) and, once flown, the ramp factors
    kept after the pull-backs toward the rule."""

    knots_Nfc_pct: tuple[float, ...]
    names: tuple[str, ...]
    cases: tuple[str, ...]
    pack_weight_s_per_kWh: float
    start: SplitEvaluation
    optimized: SplitEvaluation
    iterations: int
    evaluations: int
    optimizer_message: str
    gradient_check: DirectionCheck
    compile_and_first_s: float
    wall_s: float
    history: tuple[SplitEvaluation, ...]
    ramp_factor: tuple[float, ...] | None = optional()
    backtracks: int | None = optional()
    kept_rule: bool | None = optional()
    SM_floor_flown_pct: float | None = optional()


@dataclass(frozen=True)
class HybridSummary(Record):
    """The hybrid study (studies.hybrid's module notes). `energy_balance`: every run's, by
    the run's name ("with_battery.new", "mission.with_battery", ...); `faults`: by event;
    `pybamm`: the cell model against PyBaMM's, or why it was skipped (validation.
    battery_pybamm's record)."""

    pack: PackSummary
    takeoff: HybridTakeoffs
    requirements: HybridRequirements
    sweep: tuple[PackSweepPoint, ...]
    smallest_pack: SmallestPack
    energy_balance: dict[str, RunBalances]
    energy_balance_rel_err: float
    mission: HybridMission | None
    faults: dict[str, FaultsBothWays] | None
    ems: EMSSettings
    split: SplitRecord | None
    egt_raise: float
    pybamm_voltage_max_err_pct: float | None
    pybamm: dict
