"""Open-loop transient of the STARC-ABL system from a table of inputs.

The table (CSV) has a time column `t_s` and any of the input columns below; a missing column
holds its default. Inputs are interpolated linearly onto the fixed step and held over each
step. The run starts from the steady state of the first row's inputs.
"""

from __future__ import annotations

import csv
import dataclasses
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from turboelectric.errors import InputError, LimitError
from turboelectric.gas.atmosphere import ALT_MAX, ALT_MIN
from turboelectric.report.writer import atomic_folder, check_output
from turboelectric.solvers.starc_steady import plant_unknowns, solve_starc_steady
from turboelectric.solvers.transient import check_transient, simulate
from turboelectric.studies.tables import read_table
from turboelectric.systems import tailfan_parameters
from turboelectric.systems.gtf import check_gtf_inputs
from turboelectric.systems.operating import baseline_starc_inputs
from turboelectric.systems.parameters import VAFN_RANGE, VBV_MAX
from turboelectric.systems.starc_abl import STATE_NAMES, STARCDesign, starc_plant
from turboelectric.units import FT, RAD_S_TO_RPM

COLUMNS = {  # name: (default, what it is)
    "alt_ft": (0.0, "pressure altitude [ft]"),
    "mach": (0.0, "flight Mach number [-]"),
    "dT_isa_K": (0.0, "ISA deviation [K]"),
    "GTF1_Wf_kg_s": (None, "GTF1 fuel flow [kg/s] (required)"),
    "GTF2_Wf_kg_s": (None, "GTF2 fuel flow [kg/s] (required)"),
    "GTF1_VBV": (0.0, "GTF1 VBV bleed fraction [-]"),
    "GTF2_VBV": (0.0, "GTF2 VBV bleed fraction [-]"),
    "GTF1_VAFN": (1.0, "GTF1 bypass nozzle area ratio [-]"),
    "GTF2_VAFN": (1.0, "GTF2 bypass nozzle area ratio [-]"),
    "tailfan_VAFN": (1.0, "tail-fan nozzle area ratio [-]"),
    "motor1_torque_Nm": (None, "tail-fan motor 1 torque [N·m] (required)"),
    "motor2_torque_Nm": (None, "tail-fan motor 2 torque [N·m] (required)"),
    "string1_connected": (1.0, "string 1 state: 1 healthy, 0 open"),
    "string2_connected": (1.0, "string 2 state: 1 healthy, 0 open"),
}


def _column_limits() -> dict:
    """Each column's accepted range (lo, hi, unit, why) in the table's own units, from the
    models' own input checks, so a bad value is named on its line before any solve; a
    None bound is open, and fuel flow must be above its 0."""
    fuel = (0.0, None, " kg/s", " (a burning engine)")
    return {"alt_ft": (ALT_MIN / FT, ALT_MAX / FT, " ft", " (the atmosphere model)"),
            "mach": (0.0, 1.0, "", " (the models are subsonic)"), "dT_isa_K": (-40.0, 40.0, " K", ""),
            "GTF1_Wf_kg_s": fuel, "GTF2_Wf_kg_s": fuel, "GTF1_VBV": (0.0, VBV_MAX, "", ""), "GTF2_VBV": (0.0, VBV_MAX, "", ""),
            "GTF1_VAFN": (*VAFN_RANGE, "", ""), "GTF2_VAFN": (*VAFN_RANGE, "", ""),
            "tailfan_VAFN": (*tailfan_parameters.VAFN_RANGE, "", " (the tail-fan nozzle actuator range)"),
            "string1_connected": (0.0, 1.0, "", " (1 healthy, 0 open)"), "string2_connected": (0.0, 1.0, "", " (1 healthy, 0 open)")}


def _check_value(table, row, name, x, limits) -> None:
    lo, hi, unit, why = limits
    if hi is None:
        if not x > lo:
            raise InputError(f"{table.where(row, name)}: {row.fields[name]}{unit} must be > {lo:g}{why}")
    elif not lo <= x <= hi:
        raise LimitError(f"{table.where(row, name)}: {row.fields[name]}{unit} is outside {lo:,.6g}..{hi:,.6g}{unit}"
                         f"{why}")


def read_inputs(path: Path, design: STARCDesign | None = None) -> dict[str, np.ndarray]:
    """The input table as arrays (studies.tables: UTF-8 with or without a byte-order mark,
    spaces after commas, '#' comments). A missing required column, an unknown one, a
    non-number, a value outside what the model accepts (with `design`, also the motors'
    torque limit) or a time column that does not increase is an error naming the file,
    the line and the value written there."""
    table = read_table(path, "input table")
    header = set(table.columns)
    unknown = header - set(COLUMNS) - {"t_s"}
    if unknown:
        raise InputError(f"input table {table.path}: unknown column(s) {sorted(unknown)}; known: t_s, "
                         f"{', '.join(COLUMNS)}")
    if "t_s" not in header:
        raise InputError(f"input table {table.path}: the time column t_s is missing")
    if not table.rows:
        raise InputError(f"input table {table.path}: no rows")
    limits = _column_limits()
    if design is not None:
        tau = float(design.tailfan.torque_motor_max)
        for k in (1, 2):
            limits[f"motor{k}_torque_Nm"] = (-tau, tau, " N·m", " (the motor's torque limit)")
    out = {}
    for name in ["t_s", *COLUMNS]:
        default = COLUMNS.get(name, (None,))[0]
        if name not in header:
            if default is None:
                raise InputError(f"input table {table.path}: required column {name} ({COLUMNS[name][1]}) is missing")
            out[name] = np.full(len(table.rows), default)
            continue
        vals = []
        for row in table.rows:
            x = table.number(row, name)
            if name in limits:
                _check_value(table, row, name, x, limits[name])
            vals.append(x)
        out[name] = np.asarray(vals)
    t = out["t_s"]
    back = np.flatnonzero(np.diff(t) <= 0)
    if back.size:
        row = table.rows[int(back[0]) + 1]
        raise InputError(f"{table.where(row, 't_s')}: {row.fields['t_s']} s does not increase on the line before "
                         f"({table.rows[int(back[0])].fields['t_s']} s)")
    return out


def _inputs_at(table: dict[str, np.ndarray], t: np.ndarray, design: STARCDesign):
    """The table's inputs at the times t, both GTFs at the system's new health."""
    v = {k: np.interp(t, table["t_s"], table[k]) for k in COLUMNS}
    new = design.health.new
    base = baseline_starc_inputs(v["alt_ft"] * FT, v["mach"], np.full(t.shape, 100.0), v["dT_isa_K"], health1=new,
                                 health2=new, p=design.gtf.inputs)

    def gtf(u, i):
        return dataclasses.replace(u, Wf=jnp.asarray(v[f"GTF{i}_Wf_kg_s"]), VBV=jnp.asarray(v[f"GTF{i}_VBV"]),
                                   VAFN=jnp.asarray(v[f"GTF{i}_VAFN"]))

    tf = dataclasses.replace(base.tailfan, VAFN=jnp.asarray(v["tailfan_VAFN"]),
                             tau_motor_1=jnp.asarray(v["motor1_torque_Nm"]), tau_motor_2=jnp.asarray(v["motor2_torque_Nm"]))
    u = dataclasses.replace(base, gtf1=gtf(base.gtf1, 1), gtf2=gtf(base.gtf2, 2), tailfan=tf,
                            connected=jnp.stack([jnp.asarray(v["string1_connected"]), jnp.asarray(v["string2_connected"])], -1),
                            P_battery_W=jnp.zeros(t.shape + (2,)))
    # scan needs every leaf on the time axis, constants (health scalars) included
    return jax.tree_util.tree_map(lambda a: jnp.broadcast_to(a, t.shape) if jnp.ndim(a) == 0 else jnp.asarray(a), u)


_simulate = jax.jit(lambda d, s0, x0, U, dt: simulate(starc_plant, d, s0, x0, U, dt), static_argnums=4)


def run_simulation(design: STARCDesign, table: dict[str, np.ndarray], dt: float = 0.015):
    """Simulate the table; returns (t [s], TransientResult)."""
    t_end = float(table["t_s"][-1] - table["t_s"][0])
    n = max(1, int(round(t_end / dt)))
    t = table["t_s"][0] + dt * np.arange(n)
    series = _inputs_at(table, t, design)
    first = jax.tree_util.tree_map(lambda a: a[0], series)

    check_gtf_inputs(series.gtf1)
    check_gtf_inputs(series.gtf2)
    ss = solve_starc_steady(design, first)
    res = _simulate(design, ss.states, plant_unknowns(ss.newton.x), series, dt)
    check_transient(res)
    return table["t_s"][0] + np.asarray(res.t), res


def timeseries_rows(t, res) -> list[dict]:
    o = res.outputs
    to_rpm = RAD_S_TO_RPM
    speed = {name: res.states[:, i] * to_rpm for i, name in enumerate(STATE_NAMES)}
    cols = {"t_s": t, "GTF1_N_L_rpm": speed["N_L1"], "GTF1_N_H_rpm": speed["N_H1"],
            "GTF2_N_L_rpm": speed["N_L2"], "GTF2_N_H_rpm": speed["N_H2"],
            "tailfan_N_rpm": speed["N_tail"], "Fn_total_N": o.Fn_total, "GTF1_Fn_N": o.gtf1.Fn,
            "GTF2_Fn_N": o.gtf2.Fn, "tailfan_Fn_N": o.tailfan.Fn, "Wf_total_kg_s": o.Wf_total,
            "TSFC_kg_per_N_s": o.TSFC, "GTF1_Nfc_pct": o.gtf1.Nfc_pct, "GTF2_Nfc_pct": o.gtf2.Nfc_pct,
            "tailfan_Nc_pct": o.tailfan.Nc_pct, "GTF1_SM_LPC_pct": o.gtf1.SM_LPC, "GTF1_SM_HPC_pct": o.gtf1.SM_HPC,
            "GTF2_SM_LPC_pct": o.gtf2.SM_LPC, "GTF2_SM_HPC_pct": o.gtf2.SM_HPC, "tailfan_SM_fan_pct": o.tailfan.SM_fan,
            "GTF1_EGT_K": o.gtf1.EGT, "GTF2_EGT_K": o.gtf2.EGT, "GTF1_T4_K": o.gtf1.T4, "GTF2_T4_K": o.gtf2.T4,
            "GTF1_Ps3_Pa": o.gtf1.Ps3, "GTF2_Ps3_Pa": o.gtf2.Ps3,
            "string1_P_generator_W": o.string1.P_generator_shaft, "string2_P_generator_W": o.string2.P_generator_shaft,
            "string1_P_motor_W": o.string1.P_motor_shaft, "string2_P_motor_W": o.string2.P_motor_shaft,
            "string1_P_loss_W": o.string1.P_loss_total, "string2_P_loss_W": o.string2.P_loss_total,
            "string1_V_bus_V": o.string1.V_recv, "string2_V_bus_V": o.string2.V_recv, "residual_norm": res.residual_norm}
    arrays = {k: np.asarray(v, float) for k, v in cols.items()}
    return [{k: float(a[i]) for k, a in arrays.items()} for i in range(len(t))]


def simulate_to_folder(design: STARCDesign, inputs_csv: Path, out: Path, dt: float = 0.015, *,
                       force: bool = False) -> Path:
    """Run the table and write out/timeseries.csv atomically; returns the CSV path."""
    out = check_output(out, force=force)
    table = read_inputs(inputs_csv, design)
    t, res = run_simulation(design, table, dt)
    rows = timeseries_rows(t, res)
    with atomic_folder(out, force=force) as folder:
        with (folder / "timeseries.csv").open("w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=list(rows[0]))
            w.writeheader()
            w.writerows(rows)
    return out / "timeseries.csv"
