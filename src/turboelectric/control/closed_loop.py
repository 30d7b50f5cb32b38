"""The controlled STARC-ABL system: power lever → schedules → FADECs and tail-fan
controller → plant, stepped at the controller's sample time in `lax.scan`.

Data flow of one step (paper Fig. 3, 6): the pilot's PLA (with the user's offsets for the
GTFs and the tail fan) gives each GTF's Nfc command and the tail fan's Nc command on
altitude and Mach; each GTF's FADEC, with gains scheduled on (altitude, Mach, measured
Nfc), returns its fuel flow through the Min/Max logic; VBV and VAFN follow their open-loop
schedules on the measured corrected fan speed; the tail-fan controller returns the total
motor torque, split over the connected strings. The plant then advances one step (the
T-MATS scheme of solvers.transient) and its sensors are read for the next sample.

Profiles (PLA, altitude, Mach, ISA deviation, offsets, string states) are time series at
the sample time; health is per GTF and fixed for a run.

Runs: `run_closed_loop` is the whole profile as one traceable scan (to jit, vmap or
differentiate); `run_cases` / `simulate_cases` / `simulate_closed_loop`, what the studies
use, fly every run of the package through one compiled program of CASE_BATCH cases by
CHUNK_STEPS steps (notes at CASE_BATCH).
"""

from __future__ import annotations

import dataclasses
from functools import partial
from dataclasses import dataclass

import jax
import jax.numpy as jnp
import numpy as np

from turboelectric.control import fadec
from turboelectric.control.accel_schedule import AccelSchedule, scheduled_limits
from turboelectric.control.fadec import GTFLimits, GTFLoopGains, GTFSensed, TailFanLimits
from turboelectric.control.gain_design import FADECTable, GainTable, scheduled_fadec, scheduled_tailfan_gains
from turboelectric.gas.atmosphere import P0, isa
from turboelectric.control.power_management import PowerManagement, gtf_nfc_command, gtf_nfc_demand  # noqa: F401
from turboelectric.control.schedules import Schedules, schedule_at, scheduled_starc_inputs
from turboelectric.errors import ConvergenceError, InputError
from turboelectric.solvers.pwlm import PWLM
from turboelectric.solvers.batches import pad_last, stack
from turboelectric.solvers.kept import kept
from turboelectric.solvers.scan import packed_scan
from turboelectric.solvers.transient import StepCarry, initial_carry, make_step
from turboelectric.systems.gtf import GTFInputs
from turboelectric.systems.parameters import NEW_ENGINE
from turboelectric.systems.starc_abl import STARCDesign, STARCInputs, starc_plant

DT = 0.015
# The flow balance's scaled residual has a round-off floor near 1e-10 at some low-speed
# points (a mission's touchdown, Mach 0.22 → 0 at idle, stalled there for 30 iterations),
# so the loop accepts 1e-9: still six orders below anything the controllers can sense.
LOOP_TOL = 1e-9
RECORD_CHUNK = 2048  # steps per batch of the recorded signals' evaluation (run_closed_loop)
# what the controllers measure, per GTF then the tail fan (the `measure` of the plant step)
GTF_SIGNALS = ("Nfc_pct", "N_L", "N_H", "Ps3", "EGT")
ACTIVE_NAMES = fadec.ACTIVE
TAILFAN_ACTIVE_NAMES = fadec.TAILFAN_ACTIVE
RECORDED = ("Nfc_pct", "N_L", "N_H", "Ps3", "EGT", "T4", "SM_LPC", "SM_HPC", "SM_fan", "Fn", "Wf", "P_LP_ext")
TAILFAN_RECORDED = ("Nc_pct", "N", "P_motors", "SM_fan", "Fn")


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class ControllerDesign:
    """Everything the controllers need: the PWLM the gains were designed on, the designed
    gain tables (the set-point loop's design record and the FADEC's stacked schedule), the
    schedules, the power management, the limits of each GTF (one GTFLimits with a leading
    axis of 2) and of the tail fan, and the lags [s]."""

    pwlm: PWLM
    gtf_gains: GainTable
    fadec_table: FADECTable
    tailfan_gains: object
    schedules: Schedules
    power: PowerManagement
    gtf_limits: GTFLimits
    tailfan_limits: TailFanLimits
    tau_sensor: float = 0.02
    tau_fuel: float = 1.0 / (2.0 * jnp.pi * 6.0)
    tau_torque: float = 0.005
    omega_accel: float = 8.0
    accel: AccelSchedule | None = None  # the acceleration schedule; None: GTFLimits.Ndot_max everywhere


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


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class LoopState:
    """Carry of the closed loop: the plant's step carry, both FADECs (stacked, leading axis
    2), the tail-fan controller, and the latest measurements (per GTF (2, 5), tail fan (2,))."""

    plant: StepCarry
    fadecs: fadec.FADECState
    tailfan: fadec.TailFanControllerState
    measured_gtf: jax.Array
    measured_tailfan: jax.Array


def _measure(y):
    """What the controllers read each sample: GTF_SIGNALS per GTF (2, 5), the tail fan's
    Nc_pct and N (2,). Only these are computed inside the loop (module notes of run_closed_loop)."""
    g = jnp.stack([jnp.stack([getattr(o, k) for k in GTF_SIGNALS]) for o in (y.gtf1, y.gtf2)])
    return g, jnp.stack([y.tailfan.Nc_pct, y.tailfan.N])


def _recorded(y):
    g = jnp.stack([jnp.stack([getattr(o, k) for k in RECORDED]) for o in (y.gtf1, y.gtf2)])
    return g, jnp.stack([getattr(y.tailfan, k) for k in TAILFAN_RECORDED])


def scheduled_loop_gains(ctrl: ControllerDesign, alt, mach, nfc) -> GTFLoopGains:
    """The FADEC's scheduled gains at (alt [m], Mach [-], sensed Nfc [%]); traceable."""
    v = scheduled_fadec(ctrl.fadec_table, alt, mach, nfc)  # gain_design.FADEC_COLUMNS
    return GTFLoopGains(Kp=v[0], Ki=v[1], scale=v[2:7], b_Ndot=v[7])


def air_data_delta(alt_m, mach):
    """δ = free-stream total pressure / 101,325 Pa, as the air-data computer gives it
    (isentropic ram, γ = 1.4): what the FADEC corrects its acceleration limits by. The
    engine-face δ2 is this times the inlet recovery (above 0.99 on the GTF)."""
    return isa(alt_m).Ps / P0 * (1.0 + 0.2 * mach**2) ** 3.5


def _commands(row, Wf, sched1, sched2, sched_tf, tau_total):
    """What the controllers set in one step, as one vector (CMD_WIDTH,): fuel flows, VBV
    and VAFN of both GTFs, the tail-fan nozzle, the two motor torques. Recording this and
    not the whole STARCInputs keeps a long run's record small; `_apply` rebuilds the
    inputs from it."""
    # Each motor is given the share of the torque that its string's generator may take by
    # the extraction schedule at its own GTF's measured speed: an engine that lags (an
    # end-of-life one on its EGT limit, one pulled back) is loaded less, instead of being
    # dragged down by an even split of the tail fan's demand.
    allowed = row["connected"] * jnp.stack([sched1.P_LP_ext_W, sched2.P_LP_ext_W])
    share = allowed / jnp.maximum(jnp.sum(allowed), 1e-12)
    return jnp.stack([Wf[0], Wf[1], sched1.VBV, sched2.VBV, sched1.VAFN, sched2.VAFN, sched_tf.tailfan_VAFN,
                      tau_total * share[0], tau_total * share[1]])


CMD_WIDTH = 9


def _apply(base: STARCInputs, row, cmd) -> STARCInputs:
    """The plant's inputs of one step: the trimmed base, the flight condition of the
    profile row, the controllers' commands (`_commands`)."""
    def gtf(u: GTFInputs, i):
        return dataclasses.replace(u, alt_m=row["alt_m"], mach=row["mach"], dT_isa=row["dT_isa"], Wf=cmd[i],
                                   VBV=cmd[2 + i], VAFN=cmd[4 + i])

    tf = dataclasses.replace(base.tailfan, alt_m=row["alt_m"], mach=row["mach"], dT_isa=row["dT_isa"],
                             VAFN=cmd[6], tau_motor_1=cmd[7], tau_motor_2=cmd[8])
    return STARCInputs(gtf1=gtf(base.gtf1, 0), gtf2=gtf(base.gtf2, 1), tailfan=tf, connected=row["connected"])


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class ControlStep:
    """What the controllers decide at one sample: the FADECs' and the tail-fan controller's
    new states, the plant's command vector (`_commands`), each GTF's fuel flow Wf [kg/s]
    and its regulators' candidates Wf_reg, the regulator in control of each (`active`,
    `tailfan_active`), the total motor torque tau_tailfan [N·m], the Nfc and Nc commands
    [%] and the scheduled VBV of each GTF."""

    fadecs: fadec.FADECState
    tailfan: fadec.TailFanControllerState
    cmd: jax.Array
    Wf: jax.Array
    Wf_reg: jax.Array
    active: jax.Array
    tailfan_active: jax.Array
    tau_tailfan: jax.Array
    Nfc_cmd: jax.Array
    Nc_cmd: jax.Array
    VBV: jax.Array


def control_step(ctrl: ControllerDesign, state: LoopState, row, dt) -> ControlStep:
    """The controllers of one sample from the last sample's measurements (`state`) and the
    profile's row; the plant is not evaluated."""
    alt, mach = row["alt_m"], row["mach"]
    pla_gtf = row["pla_deg"] + row["pla_offset_gtf_deg"]
    pla_tf = row["pla_deg"] + row["pla_offset_tailfan_deg"]
    nfc_cmd = gtf_nfc_demand(ctrl.power, pla_gtf, alt, mach)
    m = state.measured_gtf  # (2, 5)
    # The tail fan's speed command follows the extraction schedule on the GTFs' measured
    # corrected fan speed, shifted by the difference the two levers' offsets command: in
    # steady state this is the schedule at the tail fan's own PLA, and in a transient the
    # generators are never asked for more than the spooling GTFs' schedule allows (a
    # command on the lever alone would load idling engines with full tail-fan power).
    conn = row["connected"]
    sensed_nfc = state.fadecs.sensed.Nfc_pct
    nfc_level = jnp.sum(conn * sensed_nfc) / jnp.maximum(jnp.sum(conn), 1e-12)
    offset = gtf_nfc_demand(ctrl.power, pla_tf, alt, mach) - nfc_cmd
    nc_cmd = schedule_at(ctrl.schedules, alt, mach, nfc_level + offset).tailfan_nc_pct

    delta = air_data_delta(alt, mach)

    def one_fadec(fs, m_i, limits):
        meas = GTFSensed(*[m_i[j] for j in range(5)])
        limits = scheduled_limits(ctrl.accel, limits, alt, mach, row["dT_isa"], fs.sensed.N_H)
        gains = scheduled_loop_gains(ctrl, alt, mach, fs.sensed.Nfc_pct)
        return fadec.fadec_step(fs, meas, nfc_cmd, gains, limits, delta, dt=dt, tau_sensor=ctrl.tau_sensor,
                                tau_fuel=ctrl.tau_fuel, omega_accel=ctrl.omega_accel)

    fadecs, Wf, active, Wf_reg = jax.vmap(one_fadec)(state.fadecs, m, ctrl.gtf_limits)
    sched1 = schedule_at(ctrl.schedules, alt, mach, fadecs.sensed.Nfc_pct[0])
    sched2 = schedule_at(ctrl.schedules, alt, mach, fadecs.sensed.Nfc_pct[1])
    sched_tf = schedule_at(ctrl.schedules, alt, mach, 0.5 * (fadecs.sensed.Nfc_pct[0] + fadecs.sensed.Nfc_pct[1]))
    mt = state.measured_tailfan
    Kp_t, Ki_t, dNc_dN = scheduled_tailfan_gains(ctrl.tailfan_gains, alt, mach, state.tailfan.sensed[0])
    tfc, tau, tf_active = fadec.tailfan_step(state.tailfan, mt[0], mt[1], nc_cmd, Kp_t, Ki_t, dNc_dN,
                                             ctrl.tailfan_limits, dt=dt, tau_sensor=ctrl.tau_sensor,
                                             tau_torque=ctrl.tau_torque)
    return ControlStep(fadecs=fadecs, tailfan=tfc, cmd=_commands(row, Wf, sched1, sched2, sched_tf, tau), Wf=Wf,
                       Wf_reg=Wf_reg, active=active, tailfan_active=tf_active, tau_tailfan=tau, Nfc_cmd=nfc_cmd,
                       Nc_cmd=nc_cmd, VBV=jnp.stack([sched1.VBV, sched2.VBV]))


def make_loop_step(system: STARCDesign, ctrl: ControllerDesign, base: STARCInputs, dt: float = DT, *,
                   method: str = "euler", batch_axis=None, differentiable: bool = False):
    """step(LoopState, profile row) -> (LoopState, record) for `lax.scan`; a row's dt_s,
    when the profile has one, overrides dt. batch_axis: the vmap axis name when cases
    run side by side (solvers.chord)."""
    dt_fixed = dt
    # A closed loop moves the operating point every step (fuel, bleed, torque all follow the
    # controllers), so a Jacobian that merely contracts is kept too long: ask for a fresh one
    # unless an iteration gains a factor 20 (a fresh one gains about 1000).
    plant_step = make_step(starc_plant, system, dt, method=method, measure=_measure, refresh_ratio=0.05,
                           batch_axis=batch_axis, tol=LOOP_TOL, differentiable=differentiable)

    def step(state: LoopState, row):
        dt = dt_fixed if row.get("dt_s") is None else row["dt_s"]
        c = control_step(ctrl, state, row, dt)
        plant, rec = plant_step(state.plant, _apply(base, row, c.cmd), dt)
        g, t = rec.measured
        new = LoopState(plant=plant, fadecs=c.fadecs, tailfan=c.tailfan, measured_gtf=g, measured_tailfan=t)
        out = {"t_states": rec.s, "x": rec.x, "commands": c.cmd, "Wf": c.Wf, "Wf_reg": c.Wf_reg, "active": c.active,
               "tailfan_active": c.tailfan_active, "tau_tailfan": c.tau_tailfan, "Nfc_cmd": c.Nfc_cmd,
               "Nc_cmd": c.Nc_cmd, "VBV": c.VBV, "converged": rec.converged,
               "residual_norm": rec.residual_norm, "worst_residual": rec.worst_residual,
               "start_converged": rec.start_converged, "iterations": rec.iterations, "jacobians": rec.jacobians}
        return new, out

    return step


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class ClosedLoopResult:
    """t [s] of each step's start, where its record is taken; records (dict of arrays with a
    leading time axis: plant states, the GTFs' RECORDED signals (n, 2, ·), the tail fan's
    TAILFAN_RECORDED, fuel flows, commands, VBV, the regulator in control); failed flag,
    fail_time [s] and fail_residual of the first step whose flow balance did not converge."""

    t: jax.Array
    records: dict
    failed: jax.Array
    fail_time: jax.Array
    fail_residual: jax.Array


class ClosedLoopError(ConvergenceError):
    """The closed-loop run stopped: a step's flow balance did not converge."""


def _row(profile: Profile):
    return {f.name: getattr(profile, f.name) for f in dataclasses.fields(profile)}


def trim(system: STARCDesign, ctrl: ControllerDesign, profile: Profile, health=(NEW_ENGINE, NEW_ENGINE)):
    """Steady state at the profile's first sample, on the schedules and commands of its
    PLA: (LoopState, base STARCInputs, the STARC steady state). Eager (runs the system
    Newton)."""
    from turboelectric.solvers.starc_steady import solve_starc_steady  # noqa: PLC0415 (solvers → control ok)

    r = jax.tree_util.tree_map(lambda v: np.asarray(v)[0], _row(profile))
    alt, mach = r["alt_m"], r["mach"]
    nfc = gtf_nfc_demand(ctrl.power, r["pla_deg"] + r["pla_offset_gtf_deg"], alt, mach)
    # the loop's tail-fan command in steady state (make_loop_step)
    nc = schedule_at(ctrl.schedules, alt, mach,
                     gtf_nfc_demand(ctrl.power, r["pla_deg"] + r["pla_offset_tailfan_deg"], alt, mach)).tailfan_nc_pct
    from turboelectric.solvers.starc_steady import STARCSteadyError  # noqa: PLC0415

    def solve(level, tf_nc, z0=None):
        base = scheduled_starc_inputs(ctrl.schedules, alt, mach, level, r["dT_isa"], health1=health[0],
                                      health2=health[1], connected=r["connected"])
        return solve_starc_steady(system, base, gtf_nfc_pct=[float(level), float(level)], tf_nc_pct=float(tf_nc),
                                  z0=z0)

    try:
        ss = solve(nfc, nc)
    except STARCSteadyError:
        # The parts-alone start is poor at some points (35,000 ft at the raised altitude
        # idle, 68 % Nfc); march there from a setting that solves, warm-starting each step.
        ss = None
        for start in (gtf_nfc_command(ctrl.power, r["pla_deg"] + r["pla_offset_gtf_deg"], alt, mach), 100.0):
            if abs(float(start) - float(nfc)) < 1e-9:
                continue
            try:
                z = solve(start, schedule_at(ctrl.schedules, alt, mach, start).tailfan_nc_pct).newton.x
                for f in np.linspace(0.0, 1.0, 6)[1:]:
                    level = start + f * (nfc - start)
                    tf = schedule_at(ctrl.schedules, alt, mach, level).tailfan_nc_pct + f * (
                        nc - schedule_at(ctrl.schedules, alt, mach, nfc).tailfan_nc_pct)
                    ss = solve(level, tf, z)
                    z = ss.newton.x
                break
            except STARCSteadyError:
                ss = None
        if ss is None:
            raise
    o = ss.outputs
    g = jnp.stack([jnp.stack([getattr(e, k) for k in GTF_SIGNALS]) for e in (o.gtf1, o.gtf2)])

    def f_init(wf, m):
        return fadec.fadec_init(wf, GTFSensed(*[m[j] for j in range(5)]))

    fadecs = jax.vmap(f_init)(jnp.stack([o.gtf1.Wf, o.gtf2.Wf]), g)
    tau = ss.inputs.tailfan.tau_motor_1 + ss.inputs.tailfan.tau_motor_2
    tfc = fadec.tailfan_init(tau, o.tailfan.Nc_pct, o.tailfan.N)
    state = LoopState(plant=initial_carry(ss.states, ss.newton.x[:18]), fadecs=fadecs, tailfan=tfc,
                      measured_gtf=g, measured_tailfan=jnp.stack([o.tailfan.Nc_pct, o.tailfan.N]))
    return state, ss.inputs, ss


def _recorded_at(system: STARCDesign, base: STARCInputs, x, s, cmd, row):
    """The RECORDED and TAILFAN_RECORDED signals of one step from its solved state."""
    return _recorded(starc_plant(system, x, s, _apply(base, row, cmd))[2])


def run_closed_loop(system: STARCDesign, ctrl: ControllerDesign, state0: LoopState, base: STARCInputs,
                    profile: Profile, dt: float = DT, method: str = "euler", batch_axis=None,
                    differentiable: bool = False) -> ClosedLoopResult:
    """Traceable: the closed loop over the whole profile in one scan (jit with method
    static; the system and the controller may be closed over as constants). Use
    `simulate_closed_loop` for the eager entry with trim and checks. Forward-mode
    derivatives (jax.jvp, jax.jacfwd) go through it as it is; with differentiable=True
    each step's solve differentiates by the implicit function theorem, so reverse mode
    (jax.grad of a whole run) does too (`solvers.chord.chord_solve_implicit`).

    Inside the loop the plant computes only what the controllers measure; the recorded
    signals (thrust, stall margins, T4, ...) come afterwards from one batched evaluation
    of the plant at every step's solved state and inputs, which costs a fraction of
    computing them step by step (the surge-line lookups of the stall margins alone
    doubled a step's cost). That evaluation runs in chunks of RECORD_CHUNK steps, so a
    long run (a mission of 10^5 steps) never holds the plant's intermediates for all
    its steps at once."""
    step = make_loop_step(system, ctrl, base, dt, method=method, batch_axis=batch_axis, differentiable=differentiable)
    n = profile.pla_deg.shape[0]
    rows = _row(profile)
    _, rec = packed_scan(step, state0, rows)

    # Padded to whole chunks (the last step repeated): lax.map evaluates a remainder with
    # a program of its own, which was a second copy of the whole plant to compile.
    chunk = min(n, RECORD_CHUNK)
    at_steps = jax.tree_util.tree_map(lambda v: pad_last(v, n + -n % chunk),
                                      (rec.pop("x"), rec["t_states"], rec["commands"], rows))
    g, tf = jax.lax.map(lambda a: _recorded_at(system, base, *a), at_steps, batch_size=chunk)
    rec["gtf"], rec["tailfan"] = g[:n], tf[:n]
    bad = ~rec["converged"]
    k = jnp.argmax(bad)
    failed = jnp.any(bad)
    h = jnp.full(n, dt) if profile.dt_s is None else profile.dt_s
    t = jnp.concatenate([jnp.zeros(1), jnp.cumsum(h)])
    return ClosedLoopResult(t=t[:n], records=rec, failed=failed, fail_time=jnp.where(failed, t[k], t[n]),
                            fail_residual=jnp.where(failed, rec["worst_residual"][k], 0.0))


# Every closed-loop run of the package (a takeoff, an envelope step, the mission) goes
# through one compiled program: CASE_BATCH cases side by side, CHUNK_STEPS steps per call,
# the carry handed from call to call. A run's length and its number of cases then never
# ask for a new compilation (each had cost half a minute), and a long run is a few dozen
# calls of it. Fewer cases are padded with copies of the last (the chord solver refreshes
# the Jacobian for all cases together, so a copy changes nothing), a shorter run with
# more steps on its last sample, whose records are dropped (not steps of zero length:
# the FADEC differentiates the HP speed over the sample).
CASE_BATCH = 3
CHUNK_STEPS = 2048
# Hundreds of cases (a fleet, a Monte Carlo) are cheaper per case-step in a wider program
# of their own, which a caller asks for (run_cases(lanes=WIDE_BATCH)): each kernel's launch
# is paid once for more lanes (benchmarks/bench_step_cost.py, cost per lane-step against the
# width). It is one more program to compile, so the studies' few cases keep CASE_BATCH.
WIDE_BATCH = 16


# A step whose inputs equal the last step's, taken from a state that the last step did not
# move (every controller and plant state within QUIET_RTOL of itself), would only
# reproduce that state: it is held instead (state and records repeated, no plant
# evaluated). Taxi, cruise and every settled stretch of a run are such steps; in the
# mission, about half of the flight. A state that still creeps (slower than QUIET_RTOL
# per step) is stepped until it stops.
QUIET_RTOL = 1e-9
QUIET_ATOL = 1e-9


def _settled(old: LoopState, new: LoopState):
    pick = lambda st: jax.tree_util.tree_leaves(  # noqa: E731
        (st.plant.s, st.plant.x, st.fadecs, st.tailfan, st.measured_gtf, st.measured_tailfan))
    def still(a, b):
        a, b = jnp.asarray(a, float), jnp.asarray(b, float)
        return jnp.all(jnp.abs(b - a) <= QUIET_RTOL * jnp.abs(a) + QUIET_ATOL)

    return jnp.all(jnp.stack([still(a, b) for a, b in zip(pick(old), pick(new), strict=True)]))


def _holding_quiet_steps(step, state0: LoopState, row0: dict, batch_axis=None):
    """step(state, row) -> (state, out) made to hold quiet steps (notes above); returns the
    held step over the carry (state, last row, last out, settled) and that carry's start.
    With cases side by side (batch_axis), a step is held only when every case holds, so
    the branch is taken for all of them or none (a branch on a batched flag would run
    both)."""
    out_shape = jax.eval_shape(step, state0, row0)[1]
    out0 = jax.tree_util.tree_map(lambda v: jnp.zeros(v.shape, v.dtype), out_shape)

    def held_step(carry, row):
        state, last_row, last_out, settled = carry
        same = jnp.all(jnp.stack([jnp.all(a == b) for a, b in zip(jax.tree_util.tree_leaves(row),
                                                                  jax.tree_util.tree_leaves(last_row), strict=True)]))
        hold = settled & same
        if batch_axis is not None:
            hold = jax.lax.psum(hold.astype(jnp.int32), batch_axis) == jax.lax.psum(1, batch_axis)

        def skip():
            return state, {**last_out, "iterations": jnp.zeros_like(last_out["iterations"]),
                           "jacobians": jnp.zeros_like(last_out["jacobians"])}

        new, out = jax.lax.cond(hold, skip, lambda: step(state, row))
        return (new, row, out, hold | _settled(state, new)), out

    return held_step, (state0, row0, out0, jnp.asarray(False))


def _run_chunk(system: STARCDesign, ctrl: ControllerDesign, states: LoopState, bases: STARCInputs, rows: dict,
               method: str = "euler"):
    def one(state0, base, r):
        step = make_loop_step(system, ctrl, base, DT, method=method, batch_axis="case")
        held, carry0 = _holding_quiet_steps(step, state0, jax.tree_util.tree_map(lambda v: v[0], r), "case")
        (state, *_), rec = packed_scan(held, carry0, r)
        # the recorded signals at each step's solved state (run_closed_loop's notes)
        rec["gtf"], rec["tailfan"] = jax.vmap(partial(_recorded_at, system, base))(
            rec.pop("x"), rec["t_states"], rec["commands"], r)
        return state, rec

    return jax.vmap(one, axis_name="case")(states, bases, rows)


_chunk = kept(jax.jit(_run_chunk, static_argnames=("method",)))


def _lane_rows(profile: Profile, n_pad: int) -> dict:
    """A case's profile rows as the compiled loop takes them: strong float64, every sample's
    length given, n_pad long (the last row repeated)."""
    row = _row(profile)
    n = int(profile.pla_deg.shape[0])
    row["dt_s"] = np.full(n, DT) if profile.dt_s is None else profile.dt_s
    return {k: pad_last(np.asarray(v, float), n_pad) for k, v in row.items()}


def run_cases(system: STARCDesign, ctrl: ControllerDesign, states0: list, bases: list, profiles: list,
              method: str = "euler", progress=None, lanes: int = CASE_BATCH) -> list[ClosedLoopResult]:
    """Fly each (trimmed state, base inputs, profile) in the compiled closed loop of
    `lanes` cases by CHUNK_STEPS steps (notes above: CASE_BATCH, or WIDE_BATCH for many
    cases); profiles of one call may differ in length. Eager. progress(done, total) is told
    after every call. Returns a ClosedLoopResult per case, records as numpy arrays."""
    if isinstance(lanes, bool) or not isinstance(lanes, (int, np.integer)) or lanes < 1:
        raise InputError(f"lanes {lanes!r} is not a whole number of cases side by side (1 or more)")
    width = int(lanes)
    groups = [list(range(g, min(g + width, len(profiles)))) for g in range(0, len(profiles), width)]
    length = [int(p.pla_deg.shape[0]) for p in profiles]
    # each group flies its longest profile in whole chunks, every lane of it
    pads = [-(-max(length[i] for i in group) // CHUNK_STEPS) * CHUNK_STEPS for group in groups]
    total, before = width * sum(pads), 0
    results = []
    for group, n_pad in zip(groups, pads, strict=True):
        picked = group + [group[-1]] * (width - len(group))
        rows = stack([_lane_rows(profiles[i], n_pad) for i in picked])
        state = stack([states0[i] for i in picked])
        base = stack([bases[i] for i in picked])
        chunks = []
        for k in range(0, n_pad, CHUNK_STEPS):
            part = jax.tree_util.tree_map(lambda v, k=k: v[:, k:k + CHUNK_STEPS], rows)
            state, rec = _chunk(system, ctrl, state, base, part, method=method)
            chunks.append(jax.tree_util.tree_map(np.asarray, rec))
            if progress is not None:
                # lane-steps flown so far, of all the groups' (padded lanes included)
                progress(before + (k + CHUNK_STEPS) * width, total)
        before += width * n_pad
        rec = jax.tree_util.tree_map(lambda *v: np.concatenate(v, axis=1), *chunks)
        for j, i in enumerate(group):
            n = length[i]
            r = jax.tree_util.tree_map(lambda v, j=j, n=n: v[j, :n], rec)
            h = np.asarray(rows["dt_s"][j, :n])
            t = np.concatenate([[0.0], np.cumsum(h)])
            bad = ~r["converged"].astype(bool)
            failed = bool(bad.any())
            k = int(np.argmax(bad))
            results.append(ClosedLoopResult(t=t[:n], records=r, failed=np.asarray(failed),
                                            fail_time=np.asarray(t[k] if failed else t[n]),
                                            fail_residual=np.asarray(r["worst_residual"][k] if failed else 0.0)))
    return results


def check_closed_loop(result: ClosedLoopResult) -> None:
    if bool(result.failed):
        raise ClosedLoopError(
            f"closed-loop run stopped at t = {float(result.fail_time):.3f} s: the flow balance did not converge "
            f"(residual {float(result.fail_residual):.3e}); the operating point may have left the maps")


def simulate_cases(system: STARCDesign, ctrl: ControllerDesign, profiles: list, healths: list,
                   method: str = "euler", check: bool = True, lanes: int = CASE_BATCH) -> list[ClosedLoopResult]:
    """Trim each case at its first sample and fly them together (`run_cases`, `lanes` side
    by side); health a (GTF1, GTF2) pair per case. Inputs are checked eagerly."""
    from turboelectric.control.power_management import check_pla  # noqa: PLC0415

    for p in profiles:
        check_pla(p.pla_deg)
    trims = [trim(system, ctrl, p, h)[:2] for p, h in zip(profiles, healths, strict=True)]
    results = run_cases(system, ctrl, [s for s, _ in trims], [b for _, b in trims], profiles, method=method,
                        lanes=lanes)
    if check:
        for r in results:
            check_closed_loop(r)
    return results


def simulate_closed_loop(system: STARCDesign, ctrl: ControllerDesign, profile: Profile,
                         health=(NEW_ENGINE, NEW_ENGINE), dt: float = DT, method: str = "euler",
                         check: bool = True) -> ClosedLoopResult:
    """Trim at the first sample, then fly the profile (one case of `simulate_cases`).
    Inputs are checked eagerly. dt is the controller's sample time DT (a profile with
    its own dt_s sets the length of each sample)."""
    if dt != DT:
        raise InputError(f"the closed loop runs at the controller's sample time {DT} s, not dt = {dt}; give the "
                         "profile a dt_s to take other step lengths")
    return simulate_cases(system, ctrl, [profile], [health], method=method, check=check)[0]


LIMIT_TOLERANCE = 0.005  # the Min/Max regulators hold a limit by feedback: 0.5 % transient overshoot allowed


def limit_violations(result: ClosedLoopResult, ctrl: ControllerDesign, *, tol: float = LIMIT_TOLERANCE,
                     engines=("GTF1", "GTF2")) -> list[dict]:
    """Every limit the run exceeded (an empty list: flown within limits), each as
    {"engine", "quantity", "limit", "worst", "first_t_s", "duration_s"}. Checked: the
    limits the FADEC protects (N_L, N_H, Ps3, EGT maxima, the ratio unit Wf/Ps3 both
    ways) and the tail fan's speed and motor power, each with `tol` of overshoot; and
    surge itself (a stall margin of a compressor or fan at or below zero), with none.
    One result, not a batch (index a batched result first)."""

    t = np.asarray(result.t)
    h = np.diff(np.append(t, 2 * t[-1] - t[-2])) if t.size > 1 else np.ones_like(t)
    g = np.asarray(result.records["gtf"])
    tf = np.asarray(result.records["tailfan"])
    col = {k: i for i, k in enumerate(RECORDED)}
    tcol = {k: i for i, k in enumerate(TAILFAN_RECORDED)}
    found = []

    def check(engine, quantity, value, limit, upper, allowed):
        # upper: a maximum (value above `allowed` is a violation), else a minimum
        bad = value > allowed if upper else value < allowed
        if bad.any():
            k = int(np.flatnonzero(bad)[0])
            found.append({"engine": engine, "quantity": quantity, "limit": float(limit),
                          "worst": float(value.max() if upper else value.min()), "first_t_s": float(t[k]),
                          "duration_s": float(np.sum(h[bad]))})

    L = jax.tree_util.tree_map(np.asarray, ctrl.gtf_limits)
    for i, e in enumerate(engines):
        v = lambda k: g[:, i, col[k]]  # noqa: E731
        for q, lim in (("N_L", L.N_L_max[i]), ("N_H", L.N_H_max[i]), ("Ps3", L.Ps3_max[i]), ("EGT", L.EGT_max[i])):
            check(e, f"{q} max", v(q), lim, True, lim * (1 + tol))
        ru = v("Wf") / v("Ps3")
        check(e, "Wf/Ps3 max", ru, L.RU_max[i], True, L.RU_max[i] * (1 + tol))
        check(e, "Wf/Ps3 min", ru, L.RU_min[i], False, L.RU_min[i] * (1 - tol))
        for q in ("SM_LPC", "SM_HPC", "SM_fan"):
            check(e, f"{q} (surge)", v(q), 0.0, False, 1e-12)
    T = jax.tree_util.tree_map(np.asarray, ctrl.tailfan_limits)
    check("tail fan", "N max", tf[:, tcol["N"]], T.N_max, True, T.N_max * (1 + tol))
    check("tail fan", "motor power max", tf[:, tcol["P_motors"]], T.P_max, True, T.P_max * (1 + tol))
    check("tail fan", "SM_fan (surge)", tf[:, tcol["SM_fan"]], 0.0, False, 1e-12)
    return found
