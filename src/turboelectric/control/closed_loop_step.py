"""One sample of the controlled STARC-ABL system: power lever → schedules → FADECs and
tail-fan controller → plant.

Data flow of one step (paper Fig. 3, 6): the pilot's PLA (with the user's offsets for the
GTFs and the tail fan) gives each GTF's Nfc command and the tail fan's Nc command on
altitude and Mach; each GTF's FADEC, with gains scheduled on (altitude, Mach, measured
Nfc), returns its fuel flow through the Min/Max logic; VBV and VAFN follow their open-loop
schedules on the measured corrected fan speed; the tail-fan controller returns the total
motor torque, split over the connected strings. The plant then advances one step (the
T-MATS scheme of solvers.transient) and its sensors are read for the next sample.

Profiles (PLA, altitude, Mach, ISA deviation, offsets, string states) are time series at
the sample time; health is per GTF and fixed for a run.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import jax
import jax.numpy as jnp

from turboelectric.control import ems as ems_rule
from turboelectric.control import fadec
from turboelectric.control.accel_schedule import AccelSchedule, scheduled_limits
from turboelectric.control.ems import EMS, EMSState
from turboelectric.control.fadec import GTFLimits, GTFLoopGains, GTFSensed, TailFanLimits
from turboelectric.control.gain_design import FADEC_COLUMN, FADECTable, GainTable, TailFanGainTable, scheduled_fadec
from turboelectric.control.gain_design import scheduled_tailfan_gains
from turboelectric.control.power_management import PowerManagement, gtf_nfc_demand
from turboelectric.control.schedules import Schedules, schedule_at
from turboelectric.gas.atmosphere import P0, isa
from turboelectric.solvers.pwlm import PWLM
from turboelectric.solvers.transient import StepCarry, make_step
from turboelectric.systems.gtf import GTFInputs
from turboelectric.systems.starc_abl import FLOW_BLOCKS, STARCDesign, STARCInputs, starc_plant

__all__ = [
    "DT",
    "LOOP_TOL",
    "GTF_SIGNALS",
    "ACTIVE_NAMES",
    "TAILFAN_ACTIVE_NAMES",
    "CMD_WIDTH",
    "ControllerDesign",
    "Profile",
    "constant_profile",
    "profile_rows",
    "TailFanSensed",
    "LoopState",
    "gtf_sensed",
    "Command",
    "scheduled_loop_gains",
    "air_data_delta",
    "plant_inputs",
    "ControlStep",
    "control_step",
    "make_loop_step",
]

DT = 0.015
# The flow balance's scaled residual has a round-off floor near 1e-10 at some low-speed
# points (a mission's touchdown, Mach 0.22 → 0 at idle, stalled there for 30 iterations),
# so the loop accepts 1e-9: still six orders below anything the controllers can sense.
LOOP_TOL = 1e-9
# what the controllers measure of each GTF (the fields of GTFSensed, as the plant names them)
GTF_SIGNALS = tuple(f.name for f in dataclasses.fields(GTFSensed))
ACTIVE_NAMES = fadec.ACTIVE
TAILFAN_ACTIVE_NAMES = fadec.TAILFAN_ACTIVE


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class ControllerDesign:
    """Everything the controllers need: the PWLM the gains were designed on, the designed
    gain tables (the set-point loop's design record and the FADEC's stacked schedule), the
    tail fan's gain table, the schedules, the power management, the limits of each GTF
    (one GTFLimits with a leading axis of 2) and of the tail fan, and the lags [s]."""

    pwlm: PWLM
    gtf_gains: GainTable
    fadec_table: FADECTable
    tailfan_gains: TailFanGainTable
    schedules: Schedules
    power: PowerManagement
    gtf_limits: GTFLimits
    tailfan_limits: TailFanLimits
    tau_sensor: float = 0.02
    tau_fuel: float = 1.0 / (2.0 * jnp.pi * 6.0)
    tau_torque: float = 0.005
    omega_accel: float = 8.0
    accel: AccelSchedule | None = None  # the acceleration schedule; None: GTFLimits.Ndot_max everywhere
    ems: EMS | None = None  # the packs' energy management (control.ems); None: no battery, as published


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class Profile:
    """Time series at the sample time, each of length n: pla_deg [deg]; alt_m [m]; mach [-];
    dT_isa [K]; pla_offset_gtf_deg, pla_offset_tailfan_deg [deg] (the optimized mission's
    +2° / −2°); connected (n, 2) string states; dt_s [s] the length of each sample, or None
    for the loop's fixed sample time (a mission takes long samples in its steady segments
    and the controller's own in its manoeuvres: `studies.mission`)."""

    pla_deg: jax.Array
    alt_m: jax.Array
    mach: jax.Array
    dT_isa: jax.Array
    pla_offset_gtf_deg: jax.Array
    pla_offset_tailfan_deg: jax.Array
    connected: jax.Array
    dt_s: jax.Array | None = None


def constant_profile(n, *, alt_m=0.0, mach=0.0, dT_isa=0.0, pla_deg=51.0, offsets=(0.0, 0.0)) -> Profile:
    full = lambda v: jnp.full(n, float(v))  # noqa: E731
    return Profile(pla_deg=full(pla_deg), alt_m=full(alt_m), mach=full(mach), dT_isa=full(dT_isa),
                   pla_offset_gtf_deg=full(offsets[0]), pla_offset_tailfan_deg=full(offsets[1]),
                   connected=jnp.ones((n, 2)))


def profile_rows(profile: Profile) -> dict:
    """The profile as the scan takes it: {field name: time series}, a row per step."""
    return {f.name: getattr(profile, f.name) for f in dataclasses.fields(profile)}


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class TailFanSensed:
    """What the tail-fan controller measures: Nc_pct [%], N [rad/s]."""

    Nc_pct: jax.Array
    N: jax.Array


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class LoopState:
    """Carry of the closed loop: the plant's step carry, both FADECs (stacked, leading axis
    2), the tail-fan controller, and the latest measurements (per GTF, each field (2,); the
    tail fan's); with a battery on the buses, its EMS state (control.ems)."""

    plant: StepCarry
    fadecs: fadec.FADECState
    tailfan: fadec.TailFanControllerState
    measured_gtf: GTFSensed
    measured_tailfan: TailFanSensed
    battery: EMSState | None = None


def gtf_sensed(gtf1, gtf2) -> GTFSensed:
    """Both GTFs' measurements from their outputs, each field (2,) (GTF1, GTF2)."""
    return GTFSensed(**{k: jnp.stack([getattr(gtf1, k), getattr(gtf2, k)]) for k in GTF_SIGNALS})


def _measure(y):
    """What the controllers read each sample: both GTFs' GTFSensed, the tail fan's
    TailFanSensed. Only these are computed inside the loop (`run_closed_loop`'s notes)."""
    return gtf_sensed(y.gtf1, y.gtf2), TailFanSensed(Nc_pct=y.tailfan.Nc_pct, N=y.tailfan.N)


def scheduled_loop_gains(ctrl: ControllerDesign, alt, mach, nfc) -> GTFLoopGains:
    """The FADEC's scheduled gains at (alt [m], Mach [-], sensed Nfc [%]); traceable."""
    v = scheduled_fadec(ctrl.fadec_table, alt, mach, nfc)
    c = FADEC_COLUMN
    return GTFLoopGains(Kp=v[c["Kp"]], Ki=v[c["Ki"]], scale=v[c["scale_Nfc"]:c["scale_EGT"] + 1],
                        b_Ndot=v[c["b_Ndot"]])


def air_data_delta(alt_m, mach):
    """δ = free-stream total pressure / 101,325 Pa, as the air-data computer gives it
    (isentropic ram, γ = 1.4): what the FADEC corrects its acceleration limits by. The
    engine-face δ2 is this times the inlet recovery (above 0.99 on the GTF)."""
    return isa(alt_m).Ps / P0 * (1.0 + 0.2 * mach**2) ** 3.5


# Where each field of a Command lies in its vector (the records' "commands"): a per-GTF
# field as (GTF1, GTF2), the tail-fan nozzle as one column; the packs' bus powers after
# them where there are packs (a vector of CMD_WIDTH + 2).
_COMMAND_COLUMNS = {"Wf": slice(0, 2), "VBV": slice(2, 4), "VAFN": slice(4, 6), "VAFN_tailfan": 6,
                    "tau_motor": slice(7, 9)}
CMD_WIDTH = 9
_BATTERY_COLUMNS = slice(CMD_WIDTH, CMD_WIDTH + 2)


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class Command:
    """What the controllers set for one step: each GTF's fuel flow Wf [kg/s], bleed valve
    VBV [-] and bypass nozzle VAFN [-] (each (2,): GTF1, GTF2), the tail-fan nozzle
    VAFN_tailfan [-], each motor's torque tau_motor [N·m] (2,), and where there are packs
    each one's power into its bus P_battery_W [W] (2,) (None: no packs). Recording this and not
    the whole STARCInputs keeps a long run's record small; `plant_inputs` rebuilds the
    inputs from it. Any leading axes (a record's time axis) come before the fields' own."""

    Wf: jax.Array
    VBV: jax.Array
    VAFN: jax.Array
    VAFN_tailfan: jax.Array
    tau_motor: jax.Array
    P_battery_W: jax.Array | None = None

    def to_vector(self):
        """The command as one vector of CMD_WIDTH (CMD_WIDTH + 2 with packs) on its last
        axis, as the records keep it."""
        packs = [] if self.P_battery_W is None else [self.P_battery_W]
        return jnp.concatenate([self.Wf, self.VBV, self.VAFN, self.VAFN_tailfan[..., None], self.tau_motor, *packs],
                               axis=-1)

    @classmethod
    def from_vector(cls, v) -> Command:
        """The command of `to_vector`'s layout (numpy or JAX, any leading axes)."""
        packs = v[..., _BATTERY_COLUMNS] if v.shape[-1] == CMD_WIDTH + 2 else None
        return cls(**{k: v[..., i] for k, i in _COMMAND_COLUMNS.items()}, P_battery_W=packs)


def _command(row, Wf, sched1, sched2, sched_tf, tau_total) -> Command:
    """The plant's command of one step from the FADECs' fuel flows, the schedules at each
    GTF's (and the tail fan's) measured speed and the tail-fan controller's total torque."""
    # Each motor is given the share of the torque that its string's generator may take by
    # the extraction schedule at its own GTF's measured speed: an engine that lags (an
    # end-of-life one on its EGT limit, one pulled back) is loaded less, instead of being
    # dragged down by an even split of the tail fan's demand.
    allowed = row["connected"] * jnp.stack([sched1.P_LP_ext_W, sched2.P_LP_ext_W])
    share = allowed / jnp.maximum(jnp.sum(allowed), 1e-12)
    return Command(Wf=Wf, VBV=jnp.stack([sched1.VBV, sched2.VBV]), VAFN=jnp.stack([sched1.VAFN, sched2.VAFN]),
                   VAFN_tailfan=sched_tf.tailfan_VAFN, tau_motor=jnp.stack([tau_total * share[0],
                                                                            tau_total * share[1]]))


def plant_inputs(base: STARCInputs, row, cmd: Command) -> STARCInputs:
    """The plant's inputs of one step: the trimmed base, the flight condition of the
    profile row, the controllers' command."""
    def gtf(u: GTFInputs, i):
        return dataclasses.replace(u, alt_m=row["alt_m"], mach=row["mach"], dT_isa=row["dT_isa"], Wf=cmd.Wf[i],
                                   VBV=cmd.VBV[i], VAFN=cmd.VAFN[i])

    tf = dataclasses.replace(base.tailfan, alt_m=row["alt_m"], mach=row["mach"], dT_isa=row["dT_isa"],
                             VAFN=cmd.VAFN_tailfan, tau_motor_1=cmd.tau_motor[0], tau_motor_2=cmd.tau_motor[1])
    return STARCInputs(gtf1=gtf(base.gtf1, 0), gtf2=gtf(base.gtf2, 1), tailfan=tf, connected=row["connected"],
                       P_battery_W=base.P_battery_W if cmd.P_battery_W is None else cmd.P_battery_W)


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class ControlStep:
    """What the controllers decide at one sample: the FADECs' and the tail-fan controller's
    new states, the plant's command (each GTF's fuel flow, VBV and VAFN among it), each
    GTF's regulators' candidates Wf_reg, the regulator in control of each (`active`,
    `tailfan_active`), the total motor torque tau_tailfan [N·m], the Nfc and Nc commands
    [%]; with packs, the generators' new bus-side reference P_gen_ref [W] (2,)."""

    fadecs: fadec.FADECState
    tailfan: fadec.TailFanControllerState
    cmd: Command
    Wf_reg: jax.Array
    active: jax.Array
    tailfan_active: jax.Array
    tau_tailfan: jax.Array
    Nfc_cmd: jax.Array
    Nc_cmd: jax.Array
    P_gen_ref: jax.Array | None = None


def control_step(ctrl: ControllerDesign, state: LoopState, row, dt) -> ControlStep:
    """The controllers of one sample from the last sample's measurements (`state`) and the
    profile's row; the plant is not evaluated."""
    alt, mach = row["alt_m"], row["mach"]
    pla_gtf = row["pla_deg"] + row["pla_offset_gtf_deg"]
    pla_tf = row["pla_deg"] + row["pla_offset_tailfan_deg"]
    nfc_cmd = gtf_nfc_demand(ctrl.power, pla_gtf, alt, mach)
    # The tail fan's speed command follows the extraction schedule on the GTFs' measured
    # corrected fan speed, shifted by the difference the two levers' offsets command: in
    # steady state this is the schedule at the tail fan's own PLA, and in a transient the
    # generators are never asked for more than the spooling GTFs' schedule allows (a
    # command on the lever alone would load idling engines with full tail-fan power).
    conn = row["connected"]
    sensed_nfc = state.fadecs.sensed.Nfc_pct
    nfc_level = jnp.sum(conn * sensed_nfc) / jnp.maximum(jnp.sum(conn), 1e-12)
    offset = gtf_nfc_demand(ctrl.power, pla_tf, alt, mach) - nfc_cmd
    ems = ctrl.ems
    # With packs the tail fan follows its lever: the packs carry what the spooling GTFs'
    # schedule cannot yet give (control.ems).
    nc_level = nfc_level if ems is None else nfc_cmd
    nc_cmd = schedule_at(ctrl.schedules, alt, mach, nc_level + offset).tailfan_nc_pct

    delta = air_data_delta(alt, mach)

    def one_fadec(fs, meas: GTFSensed, limits):
        limits = scheduled_limits(ctrl.accel, limits, alt, mach, row["dT_isa"], fs.sensed.N_H)
        gains = scheduled_loop_gains(ctrl, alt, mach, fs.sensed.Nfc_pct)
        return fadec.fadec_step(fs, meas, nfc_cmd, gains, limits, delta, dt=dt, tau_sensor=ctrl.tau_sensor,
                                tau_fuel=ctrl.tau_fuel, omega_accel=ctrl.omega_accel)

    fadecs, Wf, active, Wf_reg = jax.vmap(one_fadec)(state.fadecs, state.measured_gtf, ctrl.gtf_limits)
    sched1 = schedule_at(ctrl.schedules, alt, mach, fadecs.sensed.Nfc_pct[0])
    sched2 = schedule_at(ctrl.schedules, alt, mach, fadecs.sensed.Nfc_pct[1])
    sched_tf = schedule_at(ctrl.schedules, alt, mach, 0.5 * (fadecs.sensed.Nfc_pct[0] + fadecs.sensed.Nfc_pct[1]))
    mt = state.measured_tailfan
    tf_limits, P_gen_ref = ctrl.tailfan_limits, None
    if ems is not None:
        P_schedule = conn * jnp.stack([sched1.P_LP_ext_W, sched2.P_LP_ext_W]) * ems.eta_supply
        give, _ = ems_rule.pack_limits(ems, state.battery.pack)
        # the motors may take what the generators' schedule and the packs give together
        P_available = jnp.sum(P_schedule + conn * give) * ems.eta_demand
        tf_limits = dataclasses.replace(tf_limits, P_max=jnp.minimum(tf_limits.P_max, P_available))
    # the tail-fan controller's filtered measurements are (Nc_pct, N): fadec.tailfan_step
    Kp_t, Ki_t, dNc_dN = scheduled_tailfan_gains(ctrl.tailfan_gains, alt, mach, state.tailfan.sensed_Nc_pct)
    tfc, tau, tf_active = fadec.tailfan_step(state.tailfan, mt.Nc_pct, mt.N, nc_cmd, Kp_t, Ki_t, dNc_dN,
                                             tf_limits, dt=dt, tau_sensor=ctrl.tau_sensor,
                                             tau_torque=ctrl.tau_torque)
    cmd = _command(row, Wf, sched1, sched2, sched_tf, tau)
    if ems is not None:
        P_demand = cmd.tau_motor * mt.N / ems.eta_demand
        P_gen_ref = ems_rule.generator_reference(ems, state.battery.P_gen_ref, P_demand, dt, fadecs.sensed.Nfc_pct)
        cmd = dataclasses.replace(cmd, P_battery_W=ems_rule.battery_power(ems, state.battery, P_demand, P_gen_ref,
                                                                          conn, row["pla_deg"]))
    return ControlStep(fadecs=fadecs, tailfan=tfc, cmd=cmd, Wf_reg=Wf_reg, active=active, tailfan_active=tf_active,
                       tau_tailfan=tau, Nfc_cmd=nfc_cmd, Nc_cmd=nc_cmd, P_gen_ref=P_gen_ref)


def make_loop_step(system: STARCDesign, ctrl: ControllerDesign, base: STARCInputs, dt: float = DT, *,
                   method: str = "euler", batch_axis=None, differentiable: bool = False):
    """step(LoopState, profile row) -> (LoopState, record) for `lax.scan`; a row's dt_s,
    when the profile has one, overrides dt. batch_axis: the vmap axis name when cases
    run side by side (solvers.chord). The record's "commands" is the Command as its
    vector (`Command.from_vector` names it)."""
    dt_fixed = dt
    # A closed loop moves the operating point every step (fuel, bleed, torque all follow the
    # controllers), so a Jacobian that merely contracts is kept too long: ask for a fresh one
    # unless an iteration gains a factor 20 (a fresh one gains about 1000).
    plant_step = make_step(starc_plant, system, dt, method=method, measure=_measure, refresh_ratio=0.05,
                           batch_axis=batch_axis, tol=LOOP_TOL, differentiable=differentiable,
                           jacobian_blocks=FLOW_BLOCKS)

    def step(state: LoopState, row):
        dt = dt_fixed if row.get("dt_s") is None else row["dt_s"]
        c = control_step(ctrl, state, row, dt)
        plant, rec = plant_step(state.plant, plant_inputs(base, row, c.cmd), dt)
        g, t = rec.measured
        packs = None
        if ctrl.ems is not None:
            packs, battery_record = ems_rule.pack_step(ctrl.ems, state.battery, row["connected"] * c.cmd.P_battery_W,
                                                       c.P_gen_ref, dt)
        new = LoopState(plant=plant, fadecs=c.fadecs, tailfan=c.tailfan, measured_gtf=g, measured_tailfan=t,
                        battery=packs)
        out = {"t_states": rec.s, "x": rec.x, "commands": c.cmd.to_vector(), "Wf": c.cmd.Wf, "Wf_reg": c.Wf_reg,
               "active": c.active, "tailfan_active": c.tailfan_active, "tau_tailfan": c.tau_tailfan,
               "Nfc_cmd": c.Nfc_cmd, "Nc_cmd": c.Nc_cmd, "VBV": c.cmd.VBV, "converged": rec.converged,
               "residual_norm": rec.residual_norm, "worst_residual": rec.worst_residual,
               "start_converged": rec.start_converged, "iterations": rec.iterations, "jacobians": rec.jacobians}
        if ctrl.ems is not None:
            out["battery"] = battery_record
        return new, out

    return step
