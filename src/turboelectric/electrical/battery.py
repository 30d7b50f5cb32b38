"""A battery pack as a Thevenin equivalent circuit with a lumped two-node thermal model, SI
units, for the DC buses' load levelling (issue 22).

One cell, every cell of the pack alike (a pack of n_series × n_parallel cells is one cell
scaled: pack voltage n_s·v, pack current n_p·i):

    v = OCV(SOC) − i·R0 − Σ_k v_k,        current i > 0 discharging [A]
    dSOC/dt = −i / (3600·Q)                Q the cell's capacity [A·h]
    dv_k/dt = (i·R_k − v_k) / (R_k·C_k)    k = 1 … n_RC, v_k the drop over the pair [V]

OCV(SOC) is a table, linear between nodes and held at its ends; R0, R_k, C_k are constants
(a cell's values at its reference temperature and mid SOC). Heat per cell, irreversible in
the resistances plus the reversible (entropic) part,

    q = i²·R0 + Σ_k v_k²/R_k − i·T·dOCV/dT,

goes into the cell's thermal mass, from it through a conductance to the pack structure
(housing and cold plate, its own thermal mass per cell), and from the structure to the
coolant or the air: two nodes, the cell's and the structure's temperature.

The terminal power a bus asks for fixes the current through the quadratic
P = i·(E − i·R0), E = OCV − Σv_k (`current_for_power`): its smaller root is the operating
point, and no current gives more than E²/(4·R0), the power limit of the circuit (a demand
beyond it is held there). A pack
outside its limits (SOC, cell voltage, current, cell temperature) is the caller's to refuse
or to derate: `margins` gives each limit's distance, positive inside.

`Cell.samsung_inr18650_30q` is the published cell: its datasheet gives the capacity, the
voltages, the current limits and the mass; the circuit's resistances, time constants, OCV
curve and thermal values are *assumed* (typical of an 18650 NMC power cell; no public
source fixes them for this cell). `size_pack` builds a pack from an energy and a power.
`BatteryInputs` is what the system file's [battery] section gives (systems.system_file):
the pack's energy and power on each DC bus (none in the STARC-ABL as published), its
cell's values, thermal path, SOC window and converter efficiency; the OCV curve stays the
embedded one.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import jax
import jax.numpy as jnp

from turboelectric.electrical.dcdc import DCDCConverter
from turboelectric.errors import InputError
from turboelectric.ode import rk4_step

SECONDS_PER_HOUR = 3600.0

# *Assumed* (BatteryInputs gives the reasons): the pack's usable SOC window, its cells'
# temperature limit, its thermal path per cell, its nominal voltage and its cells' share of
# its mass; the defaults of Pack, size_pack and BatteryInputs alike
SOC_MIN, SOC_MAX = 0.2, 0.9
T_CELL_MAX_K = 333.15
G_CELL_STRUCTURE_W_PER_K = 0.3
G_STRUCTURE_COOLANT_W_PER_K = 0.2
STRUCTURE_HEAT_CAPACITY_J_PER_K = 20.0
V_PACK_NOMINAL_V = 800.0
CELL_MASS_FRACTION = 0.7
# The energy management's settings (control.ems) as the system file gives them. *Assumed*:
# the generators' share may rise by 0.5 MW/s on each bus, slower than the GTF's own spool-up
# from idle to takeoff asks of it without packs; a recharge of up to 100 kW towards the
# starting SOC at levers up to 55° (idle, descent, taxi).
EMS_RAMP_W_PER_S = 0.5e6
EMS_RECHARGE_W = 100e3
EMS_SOC_INITIAL = EMS_SOC_TARGET = 0.8
EMS_PLA_RECHARGE_MAX_DEG = 55.0


# *Assumed*: an NMC-graphite open-circuit voltage curve ending at the 30Q's charge voltage,
# (SOC [-], OCV [V])
OCV_CURVE = ((0.0, 2.90), (0.05, 3.30), (0.1, 3.45), (0.2, 3.55), (0.3, 3.61), (0.4, 3.66), (0.5, 3.71),
             (0.6, 3.79), (0.7, 3.88), (0.8, 3.97), (0.9, 4.07), (1.0, 4.19))


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class Cell:
    """One cell's equivalent circuit and ratings.

    capacity_Ah [A·h]; SOC_table [-] (rising, 0 … 1) and OCV_table_V [V] the open-circuit
    voltage on it; R0_ohm [Ω] the series resistance; R_rc_ohm [Ω], C_rc_F [F] the RC pairs
    (equal length, one or two); dOCV_dT [V/K] the entropic coefficient; V_min, V_max [V]
    the voltage limits; I_discharge_max_A, I_charge_max_A [A] continuous current limits;
    V_nominal [V]; mass_kg [kg]; heat_capacity_J_per_K [J/K].
    """

    capacity_Ah: float
    SOC_table: jax.Array
    OCV_table_V: jax.Array
    R0_ohm: float
    R_rc_ohm: jax.Array
    C_rc_F: jax.Array
    dOCV_dT: float
    V_min: float
    V_max: float
    I_discharge_max_A: float
    I_charge_max_A: float
    V_nominal: float
    mass_kg: float
    heat_capacity_J_per_K: float

    @classmethod
    def samsung_inr18650_30q(cls) -> "Cell":
        """Samsung SDI INR18650-30Q: `BatteryInputs`' cell (its sources there)."""
        return BatteryInputs().cell()


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class Pack:
    """n_series × n_parallel cells with their thermal path and operating limits.

    G_cell_structure [W/K] and G_structure_coolant [W/K]: conductances per cell;
    structure_heat_capacity_J_per_K [J/K]: the structure's thermal mass per cell;
    SOC_min, SOC_max [-]: the usable window; T_cell_max_K [K]; mass_kg: the whole pack's,
    cells and structure [kg], as `size_pack` reckons it (0 in a pack built by hand, which
    has no mass model). n_series and n_parallel are floats so packs vmap.
    """

    cell: Cell
    n_series: float
    n_parallel: float
    G_cell_structure: float = G_CELL_STRUCTURE_W_PER_K
    G_structure_coolant: float = G_STRUCTURE_COOLANT_W_PER_K
    structure_heat_capacity_J_per_K: float = STRUCTURE_HEAT_CAPACITY_J_PER_K
    SOC_min: float = SOC_MIN
    SOC_max: float = SOC_MAX
    T_cell_max_K: float = T_CELL_MAX_K
    mass_kg: float = 0.0

    @property
    def energy_Wh(self):
        """Nominal energy: cells × capacity × nominal voltage [W·h]."""
        return self.n_series * self.n_parallel * self.cell.capacity_Ah * self.cell.V_nominal

    @property
    def usable_energy_Wh(self):
        """The nominal energy within the SOC window [W·h]."""
        return self.energy_Wh * (self.SOC_max - self.SOC_min)

    @property
    def R0_ohm(self):
        """The pack's series resistance [Ω]."""
        return self.n_series * self.cell.R0_ohm / self.n_parallel


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class PackState:
    """SOC [-]; v_rc [V] the drop over each RC pair of a cell; T_cell_K, T_structure_K [K]."""

    SOC: jax.Array
    v_rc: jax.Array
    T_cell_K: jax.Array
    T_structure_K: jax.Array


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class PackMargins:
    """Distance to each limit, positive inside, in the limit's own unit: SOC [-] above
    SOC_min and below SOC_max, cell voltage [V] above V_min and below V_max, cell current [A]
    below its discharge and charge limits, cell temperature [K] below T_cell_max_K."""

    SOC_low: jax.Array
    SOC_high: jax.Array
    V_low: jax.Array
    V_high: jax.Array
    I_discharge: jax.Array
    I_charge: jax.Array
    T_cell: jax.Array


def rested(pack: Pack, SOC, T_K) -> PackState:
    """A pack at rest: no drop over the RC pairs, cells and structure at T_K."""
    n_rc = pack.cell.R_rc_ohm.shape[0]
    return PackState(SOC=jnp.asarray(SOC, dtype=float), v_rc=jnp.zeros(n_rc),
                     T_cell_K=jnp.asarray(T_K, dtype=float),
                     T_structure_K=jnp.asarray(T_K, dtype=float))


def rested_on_both_buses(pack: Pack, SOC, T_K) -> PackState:
    """`rested` for each of the two DC buses' packs (leading axis 2)."""
    return jax.tree_util.tree_map(lambda v: jnp.stack([v, v]), rested(pack, SOC, T_K))


def ocv(cell: Cell, SOC):
    """Open-circuit voltage of a cell at SOC [V]: the table, linear, held at its ends."""
    return jnp.interp(SOC, cell.SOC_table, cell.OCV_table_V)


def cell_voltage(pack: Pack, state: PackState, I_pack):
    """Terminal voltage of one cell carrying its share of the pack current I_pack [V]."""
    i = I_pack / pack.n_parallel
    return ocv(pack.cell, state.SOC) - i * pack.cell.R0_ohm - jnp.sum(state.v_rc, axis=-1)


def terminal_voltage(pack: Pack, state: PackState, I_pack):
    """Pack terminal voltage at pack current I_pack (positive discharging) [V]."""
    return pack.n_series * cell_voltage(pack, state, I_pack)


def heat_per_cell(pack: Pack, state: PackState, I_pack):
    """Heat released in one cell [W]: resistive in R0 and the RC pairs, and reversible."""
    cell = pack.cell
    i = I_pack / pack.n_parallel
    irreversible = i * i * cell.R0_ohm + jnp.sum(state.v_rc**2 / cell.R_rc_ohm, axis=-1)
    return irreversible - i * state.T_cell_K * cell.dOCV_dT


def derivatives(pack: Pack, state: PackState, I_pack, T_coolant_K) -> PackState:
    """Time derivatives of the state at pack current I_pack [A] and coolant T [K]."""
    cell = pack.cell
    i = I_pack / pack.n_parallel
    to_structure = pack.G_cell_structure * (state.T_cell_K - state.T_structure_K)
    to_coolant = pack.G_structure_coolant * (state.T_structure_K - T_coolant_K)
    return PackState(
        SOC=-i / (SECONDS_PER_HOUR * cell.capacity_Ah),
        v_rc=(i * cell.R_rc_ohm - state.v_rc) / (cell.R_rc_ohm * cell.C_rc_F),
        T_cell_K=(heat_per_cell(pack, state, I_pack) - to_structure) / cell.heat_capacity_J_per_K,
        T_structure_K=(to_structure - to_coolant) / pack.structure_heat_capacity_J_per_K,
    )


def step(pack: Pack, state: PackState, I_pack, T_coolant_K, dt) -> PackState:
    """One classical Runge-Kutta step of dt [s] at constant current and coolant temperature."""
    return rk4_step(lambda s, _: derivatives(pack, s, I_pack, T_coolant_K), state, dt)


def max_power_W(pack: Pack, state: PackState):
    """The most power the circuit can deliver at its terminals now, E²/(4·R0) [W] (at a
    current of E/(2·R0), far beyond any cell's rating: the current limit binds first)."""
    E = pack.n_series * (ocv(pack.cell, state.SOC) - jnp.sum(state.v_rc, axis=-1))
    return E * E / (4.0 * pack.R0_ohm)


def current_for_power(pack: Pack, state: PackState, P_W):
    """Pack current [A] that delivers terminal power P_W [W] (negative: charging), the root
    of P = I·(E − I·R0) on the stable branch. A P beyond `max_power_W` has no root: it is
    held at that limit, and the current returned is the limit's, E/(2·R0) (its derivative
    by P zero there); `margins` then shows the current far outside the cell's rating."""
    E = pack.n_series * (ocv(pack.cell, state.SOC) - jnp.sum(state.v_rc, axis=-1))
    R = pack.R0_ohm
    P = jnp.minimum(P_W, E * E / (4.0 * R))
    disc = E * E - 4.0 * R * P
    # √ of a discriminant that reaches zero at the limit: its derivative there is infinite,
    # so the root is taken of a floor and the limit's branch has its own (zero) slope
    positive = disc > 1e-12 * E * E
    root = jnp.sqrt(jnp.where(positive, disc, 1.0))
    # the rationalised form 2P/(E + √disc) keeps precision at small P and is exact at P = 0
    return jnp.where(positive, 2.0 * P / (E + root), E / (2.0 * R))


def margins(pack: Pack, state: PackState, I_pack) -> PackMargins:
    """Each limit's distance at pack current I_pack (see PackMargins)."""
    cell = pack.cell
    i = I_pack / pack.n_parallel
    v = cell_voltage(pack, state, I_pack)
    return PackMargins(
        SOC_low=state.SOC - pack.SOC_min, SOC_high=pack.SOC_max - state.SOC,
        V_low=v - cell.V_min, V_high=cell.V_max - v,
        I_discharge=cell.I_discharge_max_A - i, I_charge=cell.I_charge_max_A + i,
        T_cell=pack.T_cell_max_K - state.T_cell_K,
    )


def sustained_cell_voltage(cell: Cell, SOC, i):
    """A cell's terminal voltage [V] carrying i [A] long enough for its RC pairs to charge
    fully (the drop over its whole DC resistance, R0 + ΣR_k), from OCV at SOC."""
    return ocv(cell, SOC) - i * (cell.R0_ohm + jnp.sum(cell.R_rc_ohm))


def size_pack(cell: Cell, energy_kWh: float, power_kW: float, *, V_pack_nominal: float = V_PACK_NOMINAL_V,
              cell_mass_fraction: float = CELL_MASS_FRACTION, SOC_min: float = SOC_MIN, SOC_max: float = SOC_MAX,
              **pack_options) -> Pack:
    """The smallest pack of `cell` that holds energy_kWh [kW·h] in its usable SOC window and
    delivers power_kW [kW] at its terminals at the bottom of the window, sustained, within
    the cell's continuous discharge current.

    n_series puts the nominal pack voltage at V_pack_nominal [V] or just above (the DC/DC
    converter between pack and bus takes the difference, *assumed* 800 V); n_parallel is
    the larger of what the energy needs (n_s·n_p·Q·V_nominal·(SOC_max − SOC_min) ≥ E) and
    what the power needs (n_s·n_p·I_max·v ≥ P, v the cell's voltage at SOC_min carrying I_max
    with its RC pairs charged: `sustained_cell_voltage`). cell_mass_fraction [-]: the cells'
    share of the pack mass (*assumed* 0.7: housing, cooling, wiring and electronics the
    rest). Other keywords go to `Pack` (the thermal path, the temperature limit).
    """
    for name, value in (("energy_kWh", energy_kWh), ("power_kW", power_kW),
                        ("V_pack_nominal", V_pack_nominal)):
        if not (math.isfinite(value) and value > 0.0):
            raise InputError(f"{name} = {value!r}: a pack needs a positive, finite value")
    if not 0.0 < cell_mass_fraction <= 1.0:
        raise InputError(f"cell_mass_fraction = {cell_mass_fraction!r}: must lie in (0, 1]")
    if not 0.0 <= SOC_min < SOC_max <= 1.0:
        raise InputError(f"SOC window {SOC_min!r}..{SOC_max!r}: must satisfy 0 <= SOC_min < SOC_max <= 1")
    I_max = float(cell.I_discharge_max_A)
    v_at_rating = float(sustained_cell_voltage(cell, SOC_min, I_max))
    if not v_at_rating > float(cell.V_min):
        raise InputError(f"the cell carrying its {I_max:g} A rating at SOC_min {SOC_min:g} sags to "
                         f"{v_at_rating:.3f} V, below its {float(cell.V_min):g} V cut-off: raise SOC_min")
    n_series = math.ceil(V_pack_nominal / float(cell.V_nominal) - 1e-9)
    string_Wh = n_series * float(cell.V_nominal) * float(cell.capacity_Ah) * (SOC_max - SOC_min)
    string_W = n_series * I_max * v_at_rating
    n_parallel = max(math.ceil(energy_kWh * 1e3 / string_Wh - 1e-9),
                     math.ceil(power_kW * 1e3 / string_W - 1e-9), 1)
    mass = n_series * n_parallel * float(cell.mass_kg) / cell_mass_fraction
    return Pack(cell=cell, n_series=float(n_series), n_parallel=float(n_parallel), SOC_min=SOC_min,
                SOC_max=SOC_max, mass_kg=mass, **pack_options)


@dataclass(frozen=True)
class BatteryInputs:
    """The battery on each DC bus as the system file gives it, SI units but for the pack's
    size in kW·h and kW. energy_kWh 0 (and power_kW 0): no battery, the STARC-ABL as
    published [P §IV]. The cell: Samsung SDI INR18650-30Q, specification of product v1.0
    (February 2015): minimum capacity 2.95 A·h at 0.2 C, nominal 3.6 V, charge to 4.20 V,
    cut-off 2.5 V, 15 A maximum continuous discharge, 4 A rated charge, 48.0 g maximum.
    *Assumed*: its circuit (R0 20 mΩ; 10 mΩ with 10 s and 8 mΩ with 200 s), dOCV/dT
    0.1 mV/K, heat capacity 0.9 J/(g·K), OCV_CURVE; the pack's thermal path (per cell), its
    800 V nominal voltage, 70 % of its mass in cells, the SOC window 0.2–0.9, the 60 °C cell
    limit, and the DC/DC converter's efficiency (Table 2 has none: its rectifier's and
    inverter's 0.98). energy_kWh is the energy within the SOC window, power_kW what the
    pack sustains at its bottom (`size_pack`). The ems_ fields: the energy management's
    settings (control.ems.EMS, its fields of those names; recharge in kW)."""

    energy_kWh: float = 0.0
    power_kW: float = 0.0
    V_pack_nominal: float = V_PACK_NOMINAL_V
    cell_mass_fraction: float = CELL_MASS_FRACTION
    SOC_min: float = SOC_MIN
    SOC_max: float = SOC_MAX
    T_cell_max_K: float = T_CELL_MAX_K
    G_cell_structure: float = G_CELL_STRUCTURE_W_PER_K
    G_structure_coolant: float = G_STRUCTURE_COOLANT_W_PER_K
    structure_heat_capacity_J_per_K: float = STRUCTURE_HEAT_CAPACITY_J_PER_K
    converter_eff: float = 0.98
    cell_capacity_Ah: float = 2.95
    cell_V_nominal: float = 3.6
    cell_V_min: float = 2.5
    cell_V_max: float = 4.2
    cell_I_discharge_max_A: float = 15.0
    cell_I_charge_max_A: float = 4.0
    cell_mass_kg: float = 0.048
    cell_R0_ohm: float = 0.020
    cell_R1_ohm: float = 0.010
    cell_tau1_s: float = 10.0
    cell_R2_ohm: float = 0.008
    cell_tau2_s: float = 200.0
    cell_dOCV_dT: float = 1.0e-4
    cell_heat_capacity_J_per_K: float = 43.2
    ems_ramp_W_per_s: float = EMS_RAMP_W_PER_S
    ems_recharge_kW: float = EMS_RECHARGE_W / 1e3
    ems_SOC_initial: float = EMS_SOC_INITIAL
    ems_SOC_target: float = EMS_SOC_TARGET
    ems_pla_recharge_max_deg: float = EMS_PLA_RECHARGE_MAX_DEG

    def cell(self) -> Cell:
        """The cell these inputs describe, on the embedded OCV curve."""
        soc, v = zip(*OCV_CURVE, strict=True)
        R = jnp.array([self.cell_R1_ohm, self.cell_R2_ohm])
        return Cell(capacity_Ah=self.cell_capacity_Ah, SOC_table=jnp.array(soc), OCV_table_V=jnp.array(v),
                    R0_ohm=self.cell_R0_ohm, R_rc_ohm=R, C_rc_F=jnp.array([self.cell_tau1_s, self.cell_tau2_s]) / R,
                    dOCV_dT=self.cell_dOCV_dT, V_min=self.cell_V_min, V_max=self.cell_V_max,
                    I_discharge_max_A=self.cell_I_discharge_max_A, I_charge_max_A=self.cell_I_charge_max_A,
                    V_nominal=self.cell_V_nominal, mass_kg=self.cell_mass_kg,
                    heat_capacity_J_per_K=self.cell_heat_capacity_J_per_K)

    def pack(self) -> Pack | None:
        """The pack on one bus (`size_pack`), or None where there is no battery."""
        if self.energy_kWh == 0.0 and self.power_kW == 0.0:
            return None
        return size_pack(self.cell(), self.energy_kWh, self.power_kW, V_pack_nominal=self.V_pack_nominal,
                         cell_mass_fraction=self.cell_mass_fraction, G_cell_structure=self.G_cell_structure,
                         G_structure_coolant=self.G_structure_coolant,
                         structure_heat_capacity_J_per_K=self.structure_heat_capacity_J_per_K,
                         SOC_min=self.SOC_min, SOC_max=self.SOC_max, T_cell_max_K=self.T_cell_max_K)

    def converter(self, pack: Pack) -> DCDCConverter:
        """The pack's DC/DC converter: rated at the pack's power on the bus side, its pack-side
        current limit the cells' continuous discharge current."""
        return DCDCConverter(P_rated_W=1e3 * self.power_kW,
                             I_pack_max_A=pack.n_parallel * self.cell_I_discharge_max_A, eff=self.converter_eff)
