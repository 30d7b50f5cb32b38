"""Electrical faults on the detailed model at cruise demand (the paper's stated purpose for
the detailed model, §V.B.2 and §VI).

The operating point: 35,000 ft, M 0.78, PLA 72° (the mission's cruise) on the designed
schedules, solved steady (studies.powersplit.ScheduledPoint); its low-spool speeds, the
tail fan's speed and its absorbed torque hold the detailed model (electrical.detailed),
which is settled there and then run through the event on string 1 at `at_s`:

- generator-trip: GTF1's generator bridge is blocked (`gen_on` 0);
- string-open: string 1's cable breaker opens (`connected` 0);
- dc-short-limited: a short from string 1's rectifier link to ground through a current
  limiter (SHORT_CURRENT_PU times the link's rated current at 1 kV), cleared after
  CLEARING_S by opening the string's breaker and blocking its generator.

The GTFs and the fan's inlet are held (open loop, as the comparison): this is the
electrical system's response, the first seconds before the engines' controllers react.

Reported: the healthy string's DC-link excursions (both ends, % of 1 kV), the motor torque
dip (the least total motor torque after the event against before), the fan's power and
speed after the event against before, the share of the motors' shaft power the healthy
string carries, and the recovery time (after the event, the last time the fan's speed or
the healthy link's voltage was more than RECOVERY_BAND away from its value at the end of
the run, the new steady state: one string alone may not hold the fan's speed, and a
derating drive holds its link a few percent under 1 kV).
"""

from __future__ import annotations

import csv
import dataclasses
from dataclasses import dataclass
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from turboelectric.control.power_management import gtf_nfc_demand, tailfan_nc_command
from turboelectric.electrical import battery
from turboelectric.electrical.detailed import DetailedInputs, settle, simulate
from turboelectric.errors import InputError, NonFiniteError
from turboelectric.report.figures import save, subplots
from turboelectric.report.html import write_report
from turboelectric.report.summary import Record, optional
from turboelectric.report.writer import atomic_folder, write_json
from turboelectric.studies.electrical_compare import detailed_system
from turboelectric.studies.powersplit import ScheduledPoint
from turboelectric.studies.runner import study_setup
from turboelectric.units import FT, RPM

KINDS = ("generator-trip", "string-open", "dc-short-limited")
SAMPLE_S = 1e-3
# the event's time: the summary compares the response with the settled cruise before it,
# so a few samples of that must come first
AT_S_MIN = 10 * SAMPLE_S
AT_S_MAX = 10.0
# fault.csv: the detailed model's records per string, then the tail-fan shaft
_PER_STRING = (("V_r", "string{}_V_rectifier_V"), ("V_i", "string{}_V_inverter_V"), ("T_m", "motor{}_torque_Nm"),
               ("P_gen_shaft", "generator{}_P_shaft_W"), ("P_motor_shaft", "motor{}_P_shaft_W"))
CSV_COLUMNS = (["t_s"] + [name.format(i + 1) for _, name in _PER_STRING for i in range(2)]
               + ["tailfan_N_rpm", "tailfan_P_shaft_W"])
AFTER_S = 6.0
CLEARING_S = 5e-3
SHORT_CURRENT_PU = 2.0
RECOVERY_BAND = 0.01
CRUISE = {"alt_ft": 35000.0, "mach": 0.78, "pla_deg": 72.0}


def cruise_inputs(system, ctrl) -> DetailedInputs:
    """The detailed model's drive at the cruise point (module notes), constant."""
    alt, mach, pla = CRUISE["alt_ft"] * FT, CRUISE["mach"], CRUISE["pla_deg"]
    nfc = float(gtf_nfc_demand(ctrl.power, pla, alt, mach))
    nc = float(tailfan_nc_command(ctrl.power, ctrl.schedules, pla, alt, mach))
    o = ScheduledPoint(system, ctrl, alt, mach, system.health.new)(nfc, nc).outputs
    N_tf = float(o.tailfan.N)
    return DetailedInputs(omega_gen=jnp.asarray([float(o.gtf1.N_L), float(o.gtf2.N_L)]), omega_cmd=jnp.asarray(N_tf),
                          omega_load=jnp.asarray(N_tf), T_load=jnp.asarray(float(o.tailfan.P_motors) / N_tf),
                          gen_on=jnp.ones(2), connected=jnp.ones(2), fault_G=jnp.zeros(2))


def fault_inputs(u: DetailedInputs, kind: str, at_s: float, dsys, duration_s: float):
    """Time series of the drive on the SAMPLE_S grid with the event on string 1 at at_s."""
    if kind not in KINDS:
        raise InputError(f"fault kind {kind!r} is not one of {', '.join(KINDS)}")
    if not (0.0 < at_s < duration_s):
        raise InputError(f"fault time {at_s:g} s is not inside the run's 0..{duration_s:g} s")
    t = np.arange(int(round(duration_s / SAMPLE_S)) + 1) * SAMPLE_S
    n = t.size
    series = jax.tree_util.tree_map(lambda v: jnp.broadcast_to(v, (n,) + jnp.shape(v)), u)
    hit = t >= at_s - 1e-12
    cleared = t >= at_s + CLEARING_S - 1e-12
    gen_on = np.ones((n, 2))
    connected = np.ones((n, 2))
    fault_G = np.zeros((n, 2))
    if kind == "generator-trip":
        gen_on[hit, 0] = 0.0
    elif kind == "string-open":
        connected[hit, 0] = 0.0
    else:
        V = float(dsys.strings.voltage.V_ref[0])
        I_rated = float(dsys.strings.motor.P_rated_W[0]) / V
        fault_G[hit, 0] = SHORT_CURRENT_PU * I_rated / V
        connected[cleared, 0] = 0.0
        gen_on[cleared, 0] = 0.0
    return t, DetailedInputs(omega_gen=series.omega_gen, omega_cmd=series.omega_cmd, omega_load=series.omega_load,
                             T_load=series.T_load, gen_on=jnp.asarray(gen_on), connected=jnp.asarray(connected),
                             fault_G=jnp.asarray(fault_G))


@jax.jit
def _run(dsys, u0, series):
    x0 = settle(dsys, u0)
    return simulate(dsys, x0, series, SAMPLE_S)


@dataclass(frozen=True)
class RideThrough(Record):
    """How the packs carry the event (`ride_through`), each figure per string's pack."""

    battery_P_end_W: tuple[float, float]
    battery_P_pack_end_W: tuple[float, float]
    battery_SOC_end: tuple[float, float]
    battery_ride_through_s: tuple[float, float]
    battery_ride_through_limit: tuple[str, str]


@dataclass(frozen=True)
class FaultSummary(Record):
    """One event on string 1 against the settled cruise before it (module notes); the
    packs' figures where the run had packs on the links."""

    kind: str
    at_s: float
    string: int
    healthy_bus_V_min: float
    healthy_bus_V_max: float
    healthy_bus_excursion_pct: tuple[float, float]
    motor_torque_dip_pct: float
    fan_power_kept_pct: float
    fan_speed_kept_pct: float
    healthy_string_share_pct: float
    recovery_s: float
    fan_power_before_W: float
    healthy_bus_final_V: float
    battery_P_end_W: tuple[float, float] | None = optional()
    battery_P_pack_end_W: tuple[float, float] | None = optional()
    battery_SOC_end: tuple[float, float] | None = optional()
    battery_ride_through_s: tuple[float, float] | None = optional()
    battery_ride_through_limit: tuple[str, str] | None = optional()


@dataclass(frozen=True)
class FaultRun:
    """An event's response: the sample times [s], the detailed model's records by signal
    (electrical.detailed.simulate's) and the summary."""

    t: np.ndarray
    records: dict[str, np.ndarray]
    summary: FaultSummary


def run_fault(system, ctrl, kind: str, at_s: float = 0.5, *, dsys=None, duration_s: float | None = None,
              battery=None) -> FaultRun:
    """The event's response, with the summary of the module notes;
    battery a pack on each rectifier link (electrical.detailed_battery.DetailedBattery),
    whose power, SOC and ride-through the summary then gives too (`ride_through`)."""
    dsys = detailed_system(system, ctrl) if dsys is None else dsys
    if battery is not None:
        dsys = dataclasses.replace(dsys, battery=battery)
    duration_s = at_s + AFTER_S if duration_s is None else duration_s
    u = cruise_inputs(system, ctrl)
    t, series = fault_inputs(u, kind, at_s, dsys, duration_s)
    x_end, rec = _run(dsys, u, series)
    rec = {k: np.asarray(v) for k, v in rec.items()}
    t = t[1:]
    bad = [k for k, v in rec.items() if not np.all(np.isfinite(v))]
    if bad:
        raise NonFiniteError(f"fault {kind} at {at_s:g} s: the detailed model's {', '.join(bad)} went non-finite")
    before = t < at_s
    after = t >= at_s
    tail = t >= t[-1] - 0.25
    V_nom = float(dsys.strings.voltage.V_ref[1])
    healthy_V = np.concatenate([rec["V_r"][after, 1], rec["V_i"][after, 1]])
    T_total = rec["T_m"].sum(axis=1)
    P_shaft = rec["P_motor_shaft"]
    w_end = float(np.mean(rec["omega"][tail]))
    V_end = float(np.mean(rec["V_i"][tail, 1]))
    off = (np.abs(rec["omega"] - w_end) > RECOVERY_BAND * w_end) | (np.abs(rec["V_i"][:, 1] - V_end) > RECOVERY_BAND * V_end)
    late = np.flatnonzero(off & after)
    packs = {} if battery is None else dict(ride_through(battery, x_end.battery.pack, rec, tail).items())
    summary = FaultSummary(
        kind=kind, at_s=at_s, string=1,
        healthy_bus_V_min=float(healthy_V.min()), healthy_bus_V_max=float(healthy_V.max()),
        healthy_bus_excursion_pct=(100.0 * (float(healthy_V.min()) / V_nom - 1.0),
                                   100.0 * (float(healthy_V.max()) / V_nom - 1.0)),
        motor_torque_dip_pct=100.0 * (float(T_total[after].min()) / float(np.mean(T_total[before])) - 1.0),
        fan_power_kept_pct=100.0 * float(np.mean(rec["P_fan"][tail])) / float(np.mean(rec["P_fan"][before])),
        fan_speed_kept_pct=100.0 * w_end / float(np.mean(rec["omega"][before])),
        healthy_string_share_pct=100.0 * float(np.mean(P_shaft[tail, 1])) / float(np.mean(P_shaft[tail].sum(axis=1))),
        recovery_s=float(t[late[-1]] - at_s + SAMPLE_S) if late.size else 0.0,
        fan_power_before_W=float(np.mean(rec["P_fan"][before])), healthy_bus_final_V=V_end, **packs)
    return FaultRun(t=t, records=rec, summary=summary)


RIDE_STEP_S = 1.0  # the held power's extrapolation: its step [s] and its horizon
RIDE_HORIZON_S = 7200.0
_PACK_LIMITS = ("SOC_low", "V_low", "I_discharge", "T_cell")


@jax.jit
def _held(pack, state, P_W, T_coolant_K):
    """Each pack (leading axis 2) held at terminal power P_W (2,) from `state`, its coolant
    at T_coolant_K: whether each limit still holds at each RIDE_STEP_S step of RIDE_HORIZON_S."""
    def one(s0, P):
        def step(s, _):
            I = battery.current_for_power(pack, s, P)
            m = battery.margins(pack, s, I)
            inside = jnp.stack([getattr(m, k) > 0.0 for k in _PACK_LIMITS])
            return battery.step(pack, s, I, T_coolant_K, RIDE_STEP_S), inside

        return jax.lax.scan(step, s0, None, length=int(RIDE_HORIZON_S / RIDE_STEP_S))[1]

    return jax.vmap(one)(state, P_W)


def ride_through(bat, pack_state, rec, tail) -> RideThrough:
    """How the packs carry the event: each one's power into its link at the run's end and
    at its terminals [W], its SOC then, and how long it could go on at that terminal power
    from its state at the run's end [s], with the limit that ends it (SOC floor, cell
    voltage, cell current, cell temperature; "none" within RIDE_HORIZON_S, or for a pack
    that gives nothing). An extrapolation: the run itself lasts seconds, the fan's demand
    and the engines are taken as they are at its end."""
    P_end = rec["P_battery"][tail].mean(axis=0)
    P_pack = rec["P_pack"][tail].mean(axis=0)
    inside = np.asarray(_held(bat.pack, pack_state, jnp.asarray(P_pack), bat.T_coolant_K))  # (2, steps, limits)
    lasts, ended = [], []
    for i in range(2):
        bad = ~inside[i].all(axis=1)
        if P_pack[i] <= 1.0 or not bad.any():
            lasts.append(float("inf"))
            ended.append("none")
            continue
        k = int(np.argmax(bad))
        lasts.append(k * RIDE_STEP_S)
        ended.append(_PACK_LIMITS[int(np.argmax(~inside[i, k]))])
    return RideThrough(battery_P_end_W=tuple(P_end.tolist()), battery_P_pack_end_W=tuple(P_pack.tolist()),
                       battery_SOC_end=tuple(rec["SOC"][-1].tolist()), battery_ride_through_s=tuple(lasts),
                       battery_ride_through_limit=tuple(ended))


def _figure(folder: Path, r: FaultRun) -> str:
    t, rec, s = r.t, r.records, r.summary
    fig, axes = subplots(4, 1, figsize=(8.0, 8.5), sharex=True)
    for k, lab in ((0, "string 1"), (1, "string 2")):
        axes[0].plot(t, rec["V_r"][:, k], label=f"{lab}, rectifier end")
        axes[0].plot(t, rec["V_i"][:, k], "--", label=f"{lab}, inverter end")
        axes[1].plot(t, rec["T_m"][:, k], label=f"motor {k + 1}")
        axes[2].plot(t, rec["P_gen_shaft"][:, k] / 1e6, label=f"generator {k + 1}")
    axes[0].set_ylabel("DC link [V]")
    axes[1].set_ylabel("motor torque [N·m]")
    axes[2].set_ylabel("generator power [MW]")
    axes[3].plot(t, rec["P_fan"] / 1e6, "k-")
    axes[3].set_ylabel("fan power [MW]")
    for ax in axes:
        ax.axvline(s.at_s, color="tab:red", lw=0.7)
        ax.grid(alpha=0.3)
    for ax in axes[:3]:
        ax.legend(fontsize=7)
    axes[-1].set_xlabel("time [s]")
    fig.suptitle(f"{s.kind} on string 1 at {s.at_s:g} s, cruise demand")
    fig.tight_layout()
    save(fig, folder / "fault.png")
    return "fault.png"


def run_fault_study(out: Path, kind: str, at_s: float = 0.5, *, system=None, ctrl=None, progress=None,
                    force: bool = False) -> FaultSummary:
    """One event into `out` (atomically): figure, records (CSV), summary.json, index.html."""
    if kind not in KINDS:
        raise InputError(f"fault kind {kind!r} is not one of {', '.join(KINDS)}")
    if not AT_S_MIN <= at_s <= AT_S_MAX:
        raise InputError(f"fault time {at_s:g} s is outside {AT_S_MIN:g}..{AT_S_MAX:g} s (the response is measured "
                         "against the settled cruise before the event)")
    run = study_setup(out, system=system, ctrl=ctrl, progress=progress, force=force)
    out, system, ctrl, say = run.out, run.system, run.ctrl, run.say
    say(f"fault: {kind} at {at_s:g} s on the detailed model")
    r = run_fault(system, ctrl, kind, at_s)
    with atomic_folder(out, force=force) as tmp:
        fig = _figure(tmp, r)
        rec = r.records
        with open(tmp / "fault.csv", "w", newline="") as f:
            w = csv.writer(f)
            w.writerow(CSV_COLUMNS)
            cols = ([r.t] + [rec[k][:, i] for k, _ in _PER_STRING for i in range(2)]
                    + [rec["omega"] / RPM, rec["P_fan"]])
            w.writerows(np.column_stack(cols).tolist())
        rows = [{"quantity": k, "value": v} for k, v in r.summary.items() if not isinstance(v, tuple)]
        write_report(tmp, f"Electrical fault: {kind} (detailed model, cruise demand)",
                     [{"title": "Response", "figures": [fig], "tables": [rows]}])
        write_json(tmp / "summary.json", r.summary)
    return r.summary
