"""The notebook-level API the command line is built on: the embedded STARC-ABL GTF, one call
per question. Everything here is also reachable through the layers it composes."""

from __future__ import annotations

import dataclasses
from functools import lru_cache

import jax.numpy as jnp

from turboelectric.control.limits import egt_limit
from turboelectric.control.schedule_points import motor_power_for_extraction
from turboelectric.control.schedules import T4_MAX_K
from turboelectric.errors import InputError
from turboelectric.report.records import gtf_point_record
from turboelectric.solvers.starc_steady import solve_starc_steady
from turboelectric.solvers.steady import solve_steady
from turboelectric.studies.design_point import design_point  # noqa: F401  (re-exported)
from turboelectric.systems.defaults import build_system, default_design, default_system  # noqa: F401  (re-exported)
from turboelectric.systems.envelope import outside_envelope
from turboelectric.systems.gtf import GTFDesign
from turboelectric.systems.operating import baseline_inputs, baseline_starc_inputs
from turboelectric.systems.parameters import TABLE2_CHAIN_EFFICIENCY, GTFDesignInputs, health_named  # noqa: F401  (re-exported)
from turboelectric.systems.starc_abl import STARCDesign, check_starc_request
from turboelectric.systems.system_file import dump_system, read_system_file  # noqa: F401  (re-exported)
from turboelectric.units import RPM


def _gtf_of(system) -> GTFDesign:
    return default_design() if system is None else system.gtf


def _system_of(system) -> STARCDesign:
    return default_system() if system is None else system


def steady_point(alt_m, mach, *, nfc_pct=None, Wf=None, health="new", P_LP_ext=None, dT_isa=0.0,
                 VBV=None, VAFN=None, system=None) -> dict:
    """Solve one operating point of a GTF of `system` (default the embedded STARC-ABL; a
    STARCDesign, e.g. `build_system(read_system_file(path))`) on the baseline operating
    rules, overriding any of fuel flow, LP extraction, VBV and VAFN; returns its record
    (with stations)."""
    if (nfc_pct is None) == (Wf is None):
        raise InputError("give exactly one of nfc_pct (corrected fan speed target) or Wf (fuel flow)")
    design = _gtf_of(system)
    inputs = baseline_inputs(alt_m, mach, 100.0 if nfc_pct is None else nfc_pct, dT_isa,
                             _system_of(system).health.named(health), design.inputs)
    overrides = {k: jnp.asarray(v, float) for k, v in
                 {"Wf": Wf, "P_LP_ext": P_LP_ext, "VBV": VBV, "VAFN": VAFN}.items() if v is not None}
    if P_LP_ext is not None:
        overrides["LP_ext_max_fraction"] = jnp.asarray(1.0)
    inputs = dataclasses.replace(inputs, **overrides)
    res = solve_steady(design, inputs, nfc_target=nfc_pct)
    rec = {"alt_m": float(alt_m), "mach": float(mach), "dT_isa_K": float(dT_isa), "health": health,
           "VBV": float(res.inputs.VBV), "VAFN": float(res.inputs.VAFN)}
    rec.update(gtf_point_record(res.outputs))
    rec["residual_norm"] = float(res.newton.residual_norm)
    rec["iterations"] = int(res.newton.iterations)
    return rec


def _egt_limit_K(system=None) -> float:
    """The FADEC's EGT limit by its rule (control.limits.egt_limit) at the system's margin:
    the new engine's EGT at sea-level static, maximum power. One point of the speed-target
    solve steady compiles anyway."""
    if system is None:
        return _embedded_egt_limit_K()
    return float(egt_limit(steady_point(0.0, 0.0, nfc_pct=100.0, system=system)["EGT_K"],
                           EGT_margin=system.limits.EGT_margin))


@lru_cache(maxsize=1)
def _embedded_egt_limit_K() -> float:
    return _egt_limit_K(default_system())


def operability_warnings(alt_m, mach, nfc_pct=None, *, gtfs=(), tailfan=None, system=None) -> list[str]:
    """What is wrong with a solved steady point for an engine to run there, one line each:
    a stall margin below zero or below the floor the system's controller is designed to
    (`STARCDesign.design_options.SM_floor_pct`),
    T4 above the schedules' ceiling (control.schedules.T4_MAX_K), EGT above the FADEC's
    limit, negative net thrust, a flight condition or power setting outside the 726-point
    envelope. `gtfs`: (name, record) pairs of GTF records (report.records.gtf_point_record);
    `tailfan`: the tail fan's record (SM_fan_pct, Fn_N). Empty when nothing is wrong."""
    SM_floor = _system_of(system).design_options.SM_floor_pct
    notes = []
    where = outside_envelope(float(alt_m), float(mach), None if nfc_pct is None else float(nfc_pct))
    if where is not None:
        notes.append(f"outside the 726-point envelope the controller is designed on: {where}")

    def margins(name, rec, keys):
        for key, label in keys:
            sm = rec[key]
            if sm < 0.0:
                notes.append(f"{name} {label} stall margin {sm:.1f} % is below zero: the compressor is past its surge line")
            elif sm < SM_floor:
                notes.append(f"{name} {label} stall margin {sm:.1f} % is below the controller's {SM_floor:g} % floor")
        if rec["Fn_N"] < 0.0:
            notes.append(f"{name} net thrust {rec['Fn_N']:,.0f} N is negative: it drags more than it pushes")

    egt_max = None
    for name, rec in gtfs:
        margins(name, rec, (("SM_fan_pct", "fan"), ("SM_LPC_pct", "LPC"), ("SM_HPC_pct", "HPC")))
        if rec["T4_K"] > T4_MAX_K:
            notes.append(f"{name} T4 {rec['T4_K']:,.0f} K is above the schedules' ceiling {T4_MAX_K:,.0f} K")
        egt_max = _egt_limit_K(system) if egt_max is None else egt_max
        if rec["EGT_K"] > egt_max:
            notes.append(f"{name} EGT {rec['EGT_K']:,.0f} K is above the FADEC's limit {egt_max:,.0f} K")
    if tailfan is not None:
        margins("tail fan", tailfan, (("SM_fan_pct", "fan"),))
    return notes


RATED_CHAIN_EFFICIENCY = TABLE2_CHAIN_EFFICIENCY  # generator shaft → motor shaft


def _string_record(st) -> dict:
    return {"P_generator_W": float(st.P_generator_shaft), "P_generator_elec_W": float(st.P_generator_elec),
            "P_motor_W": float(st.P_motor_shaft), "P_loss_W": float(st.P_loss_total),
            "P_cable_loss_W": float(st.P_cable_loss), "V_bus_V": float(st.V_recv), "V_send_V": float(st.V_send),
            "I_cable_A": float(st.I_cable)}


def starc_steady_point(alt_m, mach, nfc_pct, *, tailfan_power_W=None, tailfan_nc_pct=None, health1="new",
                       health2="new", string_open=None, dT_isa=0.0, system=None) -> dict:
    """Solve the whole STARC-ABL system at one point: both GTFs at corrected fan speed
    nfc_pct [%], the tail fan at a motor power [W] or corrected speed [%] (default: the
    baseline rule, the GTF's baseline extraction carried through the rated chain), one
    string open on request (1 or 2: the other motor carries the demand up to its rating)."""
    motor_rated_W = float(_system_of(system).string.motor.P_rated_W)
    check_starc_request(nfc_pct, tailfan_power_W, tailfan_nc_pct, string_open, motor_rated_W)
    connected = [1.0, 1.0]
    if string_open is not None:
        connected[int(string_open) - 1] = 0.0
    if tailfan_power_W is None and tailfan_nc_pct is None:
        baseline = steady_point(alt_m, mach, nfc_pct=nfc_pct, health=health1, dT_isa=dT_isa, system=system)
        if system is None or system.string == default_system().string:
            tailfan_power_W = 2.0 * baseline["LP_extraction_W"] * RATED_CHAIN_EFFICIENCY
        else:  # a system file's strings: their own chain, as the schedules carry it

            tailfan_power_W = 2.0 * float(motor_power_for_extraction(system.string, baseline["LP_extraction_W"]))
    if tailfan_power_W is not None:
        tailfan_power_W = min(float(tailfan_power_W), motor_rated_W * sum(connected))
    guess = (tailfan_power_W or 2.0e6) / 2.0 / RATED_CHAIN_EFFICIENCY
    system = _system_of(system)
    inputs = baseline_starc_inputs(alt_m, mach, nfc_pct, dT_isa, system.health.named(health1),
                                   system.health.named(health2),
                                   connected=connected, P_LP_ext_guess=guess, p=system.gtf.inputs)
    res = solve_starc_steady(system, inputs, gtf_nfc_pct=[nfc_pct, nfc_pct], tf_power_W=tailfan_power_W,
                             tf_nc_pct=tailfan_nc_pct)
    o = res.outputs
    tf = o.tailfan
    return {
        "alt_m": float(alt_m), "mach": float(mach), "Nfc_pct": float(nfc_pct), "health": [health1, health2],
        "connected": connected, "Fn_total_N": float(o.Fn_total), "Wf_total_kg_s": float(o.Wf_total),
        "TSFC_kg_per_N_s": float(o.TSFC), "residual_norm": float(res.newton.residual_norm),
        "GTF1": {**gtf_point_record(o.gtf1, stations=False), "VBV": float(res.inputs.gtf1.VBV),
                 "VAFN": float(res.inputs.gtf1.VAFN)},
        "GTF2": {**gtf_point_record(o.gtf2, stations=False), "VBV": float(res.inputs.gtf2.VBV),
                 "VAFN": float(res.inputs.gtf2.VAFN)},
        "tailfan": {"Fn_N": float(tf.Fn), "P_shaft_W": float(tf.P_motors), "N_rpm": float(tf.N) / RPM,
                    "Nc_pct": float(tf.Nc_pct), "PR_fan": float(tf.PR_fan), "SM_fan_pct": float(tf.SM_fan),
                    "W_kg_s": float(tf.W), "recovery": float(tf.recovery),
                    "motor1_torque_Nm": float(res.inputs.tailfan.tau_motor_1),
                    "motor2_torque_Nm": float(res.inputs.tailfan.tau_motor_2)},
        "network": {"string1": _string_record(o.string1), "string2": _string_record(o.string2)},
    }
