"""The two electrical models on the FAA takeoff transient (paper §V.B.2, Fig. 13).

The closed-loop propulsion system flies the takeoff (sea level static, PLA 51° → 80° at
t = 1 s, both GTFs new) on the power-flow strings; its low-spool speeds and tail-fan speed
then drive the detailed model (electrical.detailed) open loop, as the paper drives its
Simscape model with T-MATS outputs. The detailed tail-fan shaft is loaded by the fan
itself: its map's torque at the detailed shaft's own speed (`fan_map_table`: the tail
fan's steady solve over a range of speeds at each sample's flight condition and nozzle
area), so that shaft's speed is its own, J dω/dt = T_motors − Q_fan(ω), its speed loop
following the transient's tail-fan speed (`speed_command_of`; "controller" puts it on the
tail-fan controller's own corrected-speed command instead). Compared at every sample of
the transient, as percent difference of the detailed model to the power flow:

- generator power: the shaft power each generator takes from its GTF (power flow: the
  GTF's P_LP_ext);
- tail-fan required power: the power the fan absorbs (power flow: the motors' shaft
  power less the shaft's acceleration power, `fan_torque_of`);
- motor power: the electrical power into one motor (power flow: its shaft power over the
  motor efficiency of Table 2);
- tail-fan speed (`SPEED`).

`max_transient_diff_pct` is the largest |difference| from the lever step to the end,
`steady_diff_pct` the mean difference over the last STEADY_WINDOW_S (paper: within 3 % and
1 %). `fan_map_vs_powerflow_torque` compares the map's torque at the transient's own speed
with the power flow's shaft balance, which is what the tail-fan power differs by at equal
speeds. Why they differ (the summary's `differences`): the detailed model's efficiencies
follow from its losses (copper loss with the square of current, switching and conduction
loss with current, friction with speed), so they are Table 2's only near rating; its power
lags the power flow's by the loops' dynamics (speed loop, DC-link voltage loop); and the
power flow's shaft acceleration is a difference quotient of its controller steps where the
detailed shaft's is continuous.
"""

from __future__ import annotations

import csv
import dataclasses
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from turboelectric.control.closed_loop import (
    DT,
    RECORDED_COLUMN,
    TAILFAN_RECORDED_COLUMN,
    Command,
    simulate_closed_loop,
)
from turboelectric.electrical.detailed import (
    DT_S,
    DetailedInputs,
    DetailedSystem,
    LinkSizing,
    settle,
    simulate,
    starc_abl_detailed,
)
from turboelectric.errors import InputError, NonFiniteError
from turboelectric.report.figures import save, subplots
from turboelectric.report.html import write_report
from turboelectric.report.writer import atomic_folder, write_json
from turboelectric.solvers.tailfan_steady import solve_tailfan
from turboelectric.studies.runner import study_setup
from turboelectric.studies.summary_types import DiffBounds, DiffStats, ElectricalCompareSummary
from turboelectric.studies.takeoff import STEP_TIME_S, takeoff_profile
from turboelectric.systems.gtf import design_inputs_of
from turboelectric.systems.tailfan import TailFanInputs
from turboelectric.units import RPM

GENERATOR_RATED_W = 1.44e6  # [SPEC §1.1]: each GTF supplies up to 1.44 MW to its generator
STEADY_WINDOW_S = 1.0
# the fan map's table: its points, and its speeds' span about the transient's lowest and
# highest tail-fan speed (room for the detailed shaft's own excursions)
FAN_TABLE_POINTS = 129
FAN_TABLE_SPAN = (0.8, 1.15)
QUANTITIES = ("generator_power", "tailfan_required_power", "motor_power")
SPEED = "tailfan_speed"
SPEED_COMMANDS = ("transient", "controller")


def detailed_system(system, ctrl) -> DetailedSystem:
    """The detailed system at the system's motor rating and bus voltage: generators rated at the low
    spool's design speed (the top-of-climb extraction point); motors rated at their base
    speed, which control.limits puts at the tail fan's speed at sea-level static maximum
    power (where the full 1.3 MW each is needed at the lowest speed; above it, at altitude,
    they run flux-weakened), so the comparison's takeoff ends at the motors' rating. The
    shaft is the plant's: the motors' rotors carry the tail-fan design's motor inertia, so
    both models accelerate the same inertia. The speed reference's slopes are what both
    motors' peak torque gives that shaft (the reference never outruns the drive)."""
    tf = system.tailfan
    lim = ctrl.tailfan_limits
    motor_rpm = float(lim.P_max / lim.torque_max) / RPM
    J_motor = 0.5 * float(tf.inertia_motors)
    J_fan = float(tf.inertia) - float(tf.inertia_motors)
    # the system's motor rating and bus voltage (a system file's, if it gives them)
    d = starc_abl_detailed(GENERATOR_RATED_W, design_inputs_of(system.gtf).N_L_rpm, float(system.string.motor.P_rated_W),
                           motor_rpm, J_fan, 1.0, 1.0, motor_J=J_motor,
                           links=LinkSizing(V_dc=float(system.string.bus.V_nominal)))
    m = d.strings.motor
    slope = float(jnp.sum(1.5 * m.pole_pairs * m.psi_pm * m.I_max)) / float(d.J_shaft)
    return dataclasses.replace(d, speed=dataclasses.replace(d.speed, accel_max=slope, decel_max=slope))


def fan_torque_of(system, result) -> np.ndarray:
    """The fan's absorbed (aerodynamic) torque along a closed-loop result [N·m]: the motors'
    torque less what accelerated the shaft, J·dN/dt (the plant's shaft equation)."""
    tf = np.asarray(result.records["tailfan"])
    tcol = TAILFAN_RECORDED_COLUMN
    N = tf[:, tcol["N"]]
    return tf[:, tcol["P_motors"]] / N - float(system.tailfan.inertia) * np.gradient(N, np.asarray(result.t))


def fan_map_table(system, result, profile, points: int = FAN_TABLE_POINTS):
    """The tail fan's absorbed torque against shaft speed at each sample's flight condition
    and tail-fan nozzle area: (N, Q), each (n, points) [rad/s, N·m], from the tail fan's
    steady solve at each speed (its flow balance at that speed, which is what the
    closed loop's plant solves at every step). One solve per distinct condition; the speeds
    span FAN_TABLE_SPAN of the transient's own tail-fan speeds, within the fan's limit."""
    tf = np.asarray(result.records["tailfan"])
    N_tf = tf[:, TAILFAN_RECORDED_COLUMN["N"]]
    n = N_tf.size
    VAFN_tailfan = Command.from_vector(np.asarray(result.records["commands"])).VAFN_tailfan
    cond = np.column_stack([np.broadcast_to(np.asarray(getattr(profile, k), float), (n,))
                            for k in ("alt_m", "mach", "dT_isa")] + [VAFN_tailfan])
    unique, which = np.unique(cond, axis=0, return_inverse=True)
    lo, hi = FAN_TABLE_SPAN
    N = np.linspace(lo * N_tf.min(), min(hi * N_tf.max(), float(system.tailfan.N_max)), points)
    k = unique.shape[0]
    rows = np.repeat(unique, points, axis=0)
    inputs = TailFanInputs(alt_m=rows[:, 0], mach=rows[:, 1], dT_isa=rows[:, 2], VAFN=rows[:, 3])
    P = np.asarray(solve_tailfan(system.tailfan, inputs, N=np.tile(N, k)).outputs.P_fan).reshape(k, points)
    return np.broadcast_to(N, (n, points)), (P / N)[np.ravel(which)]


def speed_command_of(result, speed_command: str = "transient") -> np.ndarray:
    """The detailed speed loop's command along a closed-loop result [rad/s] (module notes):
    "transient" the transient's tail-fan speed, "controller" the tail-fan controller's own
    corrected-speed command as a shaft speed (at each sample's fan-face temperature, which
    the recorded speed over the recorded corrected speed carries)."""
    tf = np.asarray(result.records["tailfan"])
    N_tf = tf[:, TAILFAN_RECORDED_COLUMN["N"]]
    if speed_command == "transient":
        return N_tf
    if speed_command == "controller":
        return np.asarray(result.records["Nc_cmd"]) * N_tf / tf[:, TAILFAN_RECORDED_COLUMN["Nc_pct"]]
    raise InputError(f"speed command {speed_command!r} is not one of {', '.join(SPEED_COMMANDS)}")


def transient_inputs(system, result, table, speed_command: str = "transient") -> DetailedInputs:
    """The detailed model's drive from a closed-loop result (every sample): the generators
    at the transient's low-spool speeds, the tail-fan speed loop on `speed_command_of` and
    the shaft loaded by the fan's map `table` (`fan_map_table`) at the detailed shaft's own
    speed (omega_load and T_load, the transient's speed and load, ride along unused)."""
    g = np.asarray(result.records["gtf"])
    tf = np.asarray(result.records["tailfan"])
    col, tcol = RECORDED_COLUMN, TAILFAN_RECORDED_COLUMN
    n = g.shape[0]
    N_tf = tf[:, tcol["N"]]
    omega_cmd = speed_command_of(result, speed_command)
    return DetailedInputs(omega_gen=jnp.asarray(g[:, :, col["N_L"]]), omega_cmd=jnp.asarray(omega_cmd),
                          omega_load=jnp.asarray(N_tf), T_load=jnp.asarray(fan_torque_of(system, result)),
                          gen_on=jnp.ones((n, 2)), connected=jnp.ones((n, 2)), fault_G=jnp.zeros((n, 2)),
                          fan_N=jnp.asarray(table[0]), fan_Q=jnp.asarray(table[1]))


@jax.jit
def _run_detailed(dsys, u):
    x0 = settle(dsys, jax.tree_util.tree_map(lambda v: v[0], u))
    return simulate(dsys, x0, u, DT)


def _interp_rows(x, xp, fp):
    """np.interp of each x[i] on its own row (xp[i], fp[i]), inside the rows' ranges."""
    k = np.clip(np.sum(xp < x[:, None], axis=1), 1, xp.shape[1] - 1)
    r = np.arange(x.size)
    w = (x - xp[r, k - 1]) / (xp[r, k] - xp[r, k - 1])
    return fp[r, k - 1] + w * (fp[r, k] - fp[r, k - 1])


def _stats(t, d) -> DiffStats:
    after = t >= STEP_TIME_S
    last = t >= t[-1] - STEADY_WINDOW_S
    return DiffStats(max_transient_diff_pct=float(np.max(np.abs(d[after]))),
                     max_transient_diff_at_s=float(t[after][np.argmax(np.abs(d[after]))]),
                     steady_diff_pct=float(np.mean(d[last])), initial_diff_pct=float(d[0]))


def compare(system, ctrl, result, dsys: DetailedSystem | None = None, *, profile=None,
            speed_command: str = "transient") -> dict:
    """Both models' three quantities and the tail-fan speed on the transient `result` (flown
    on `profile`, default the takeoff), their percent differences and the summary figures
    of the module notes; speed_command as `speed_command_of`."""
    speed_command_of(result, speed_command)  # a bad name fails before the fan's solve
    dsys = detailed_system(system, ctrl) if dsys is None else dsys
    table = fan_map_table(system, result, takeoff_profile() if profile is None else profile)
    u = transient_inputs(system, result, table, speed_command)
    t0 = time.perf_counter()
    _, rec = jax.block_until_ready(_run_detailed(dsys, u))
    wall = time.perf_counter() - t0
    g = np.asarray(result.records["gtf"])[1:]
    tf = np.asarray(result.records["tailfan"])[1:]
    col, tcol = RECORDED_COLUMN, TAILFAN_RECORDED_COLUMN
    eta_motor = float(system.string.motor.eff)
    t = np.asarray(result.t)[1:]
    N_tf = tf[:, tcol["N"]]
    Q_flow = np.asarray(u.T_load)[1:]
    flow = {"generator_power": g[:, 0, col["P_LP_ext"]], "tailfan_required_power": Q_flow * N_tf,
            "motor_power": 0.5 * tf[:, tcol["P_motors"]] / eta_motor, SPEED: N_tf}
    detail = {"generator_power": np.asarray(rec["P_gen_shaft"])[:, 0], "tailfan_required_power": np.asarray(rec["P_fan"]),
              "motor_power": np.asarray(rec["P_motor_elec"])[:, 0], SPEED: np.asarray(rec["omega"])}
    for q, v in detail.items():
        if not np.all(np.isfinite(v)):
            raise NonFiniteError(f"electrical comparison: the detailed model's {q} is not finite "
                                   f"(first at t = {t[~np.isfinite(v)][0]:.3f} s)")
    diff = {q: 100.0 * (detail[q] / flow[q] - 1.0) for q in (*QUANTITIES, SPEED)}
    # the fan's map at the transient's own speed against the power flow's shaft balance: what
    # the tail-fan power would differ by at equal speeds
    Q_map = _interp_rows(N_tf, table[0][1:], table[1][1:])
    summary = ElectricalCompareSummary(
        **{q: _stats(t, diff[q]) for q in (*QUANTITIES, SPEED)},
        fan_map_vs_powerflow_torque=_stats(t, 100.0 * (Q_map / Q_flow - 1.0)), speed_command=speed_command,
        detailed_wall_with_compile_s=wall, simulated_s=float(t[-1] - t[0] + DT), integrator_step_s=DT_S,
        DC_link_range_V=(float(np.min(rec["V_r"])), float(np.max(rec["V_r"]))),
        paper=DiffBounds(max_transient_diff_pct=3.0, steady_diff_pct=1.0), differences=DIFFERENCES)
    return {"t": t, "flow": flow, "detailed": detail, "diff": diff, "summary": summary}


def _figure(folder: Path, c: dict) -> str:
    labels = {"generator_power": "generator power (GTF1)", "tailfan_required_power": "tail-fan required power",
              "motor_power": "motor power (motor 1)", SPEED: "tail-fan speed"}
    fig, axes = subplots(len(QUANTITIES) + 1, 1, figsize=(8.0, 9.5), sharex=True)
    for ax, q in zip(axes, (*QUANTITIES, SPEED), strict=True):
        ax.plot(c["t"], c["diff"][q], "k-", lw=1.0)
        ax.axhline(0.0, color="0.6", lw=0.6)
        # the paper's bounds are on the powers
        for lim, style in (((3.0, ":"), (1.0, "--")) if q != SPEED else ()):
            ax.axhline(lim, color="tab:red", ls=style, lw=0.7)
            ax.axhline(-lim, color="tab:red", ls=style, lw=0.7)
        ax.set_ylabel(f"{labels[q]}\ndetailed vs power flow [%]", fontsize=8)
        ax.grid(alpha=0.3)
    axes[-1].set_xlabel("time [s]")
    fig.suptitle("Detailed electrical model against the power flow, FAA takeoff (Fig. 13)\n"
                 "dotted: the paper's 3 % transient, dashed: its 1 % steady agreement")
    fig.tight_layout()
    save(fig, folder / "electrical_compare.png")
    return "electrical_compare.png"


DIFFERENCES = (
    "The detailed model's efficiencies come from its losses, so they equal Table 2's constants only near rating: "
    "copper loss goes with the square of current, bridge losses with current, friction with speed. At idle the "
    "fixed losses weigh more and the detailed chain is less efficient than the power flow's; near full power it is "
    "slightly more efficient (machines 0.960, bridges 0.982 at rating against 0.96 and 0.98). The generator's "
    "efficiency at a given power also rises with its speed (less current for the same power): its difference "
    "peaks where the tail fan reaches its torque limit (2.2 s) with the low spool still at 5,100 rpm, and falls "
    "to its steady value as the spool runs up to 7,300 rpm. "
    "The detailed tail-fan shaft carries the fan's own torque, from its map (the steady tail-fan solve over a range "
    "of speeds at the takeoff's flight condition and nozzle area) at the detailed shaft's own speed, and that speed "
    "comes from the shaft's own dynamics under the drive's speed loop, which follows the transient's tail-fan speed "
    "as the paper's Simscape model follows T-MATS. What this comparison can show: that the detailed drive, within "
    "its current limits and with its loops' lags, makes the power flow's tail-fan speed against the fan's map "
    "(the tail-fan speed row), and that the fan's map and the power flow's shaft balance (motor power less the "
    "acceleration power) agree (the last row). The tail-fan power then differs by what that balance differs from "
    "the map: just after the lever step, where the power flow's acceleration is a difference quotient of its 15 ms "
    "steps and the detailed shaft's is continuous; the same difference in load, and the loops' own lags (speed "
    "loop, DC-link voltage loops), are what the motor power differs by in the transient. What it cannot show: how "
    "the power flow's tail-fan controller (its Nc loop on the sensed speed, sensor and torque lags, torque and "
    "power limits) compares with the detailed drive's speed loop, since the detailed loop is handed the speed the "
    "power flow's controller achieved; run on that controller's own Nc command instead "
    "(compare(..., speed_command=\"controller\")) the detailed drive, with its faster loop and 30 % current "
    "margin, runs ahead of the power flow's tail-fan speed through the slam, and the comparison then measures the "
    "two speed controllers rather than the two electrical models.")


def run_electrical_compare(out: Path, *, system=None, ctrl=None, progress=None,
                           force: bool = False) -> ElectricalCompareSummary:
    """The study into `out` (atomically): figure, the time series (CSV), summary.json and
    index.html."""
    run = study_setup(out, system=system, ctrl=ctrl, progress=progress, force=force)
    out, system, ctrl, say = run.out, run.system, run.ctrl, run.say
    say("electrical comparison: the takeoff on the power-flow strings")
    result = simulate_closed_loop(system, ctrl, takeoff_profile())
    say("electrical comparison: the detailed model through it (RK4 at 20 µs)")
    c = compare(system, ctrl, result)
    summary = c["summary"]
    with atomic_folder(out, force=force) as tmp:
        fig = _figure(tmp, c)
        with open(tmp / "electrical_compare.csv", "w", newline="") as f:
            w = csv.writer(f)
            w.writerow(["t_s"] + [f"{m}_{q}_W" for m in ("powerflow", "detailed") for q in QUANTITIES]
                       + [f"{q}_diff_pct" for q in QUANTITIES]
                       + ["powerflow_tailfan_N_rpm", "detailed_tailfan_N_rpm", "tailfan_N_diff_pct"])
            w.writerows(np.column_stack([c["t"]] + [c[m][q] for m in ("flow", "detailed") for q in QUANTITIES]
                                        + [c["diff"][q] for q in QUANTITIES]
                                        + [c["flow"][SPEED] / RPM, c["detailed"][SPEED] / RPM,
                                           c["diff"][SPEED]]).tolist())
        rows = [{"quantity": q, "max transient diff [%]": getattr(summary, q).max_transient_diff_pct,
                 "steady diff [%]": getattr(summary, q).steady_diff_pct, "paper": "within 3 % / 1 %"}
                for q in QUANTITIES]
        rows += [{"quantity": SPEED, "max transient diff [%]": summary.tailfan_speed.max_transient_diff_pct,
                  "steady diff [%]": summary.tailfan_speed.steady_diff_pct, "paper": "-"},
                 {"quantity": "fan map vs power-flow shaft balance (torque)",
                  "max transient diff [%]": summary.fan_map_vs_powerflow_torque.max_transient_diff_pct,
                  "steady diff [%]": summary.fan_map_vs_powerflow_torque.steady_diff_pct, "paper": "-"}]
        write_report(tmp, "Detailed electrical model against the power flow (paper Fig. 13)", [
            {"title": "FAA takeoff", "text": DIFFERENCES, "figures": [fig], "tables": [rows]}])
        write_json(tmp / "summary.json", summary)
    return summary
