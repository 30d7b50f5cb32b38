"""The pack's Thevenin circuit (electrical.battery) against PyBaMM's own equivalent-circuit
model (`pybamm.equivalent_circuit.Thevenin`, two RC pairs) with the same parameters, on
one cell: pulses at the cell's discharge and charge ratings and the rests between, every
sample compared. PyBaMM is an optional dependency (the test extra): `theirs` and
`compare_with_pybamm` import it, and raise ImportError without it.

The two solve the same equations, so the comparison shows integration error and any
difference of modelling; it cannot show whether the circuit's (assumed) parameters fit
the real cell. The heat each books differs by design: PyBaMM books i·v_k for an RC pair,
the resistor's v_k²/R_k plus the rise of the capacitor's stored energy ½·C·v_k², ours the
resistor's dissipation alone; `compare_with_pybamm` compares PyBaMM's with that term
exchanged. The cell temperatures then differ by the stored energy's rate through a
passive thermal path: at most the largest stored energy over the cell's thermal mass.
"""

from __future__ import annotations

import os
from functools import partial

import jax
import numpy as np

from turboelectric.electrical import battery
from turboelectric.errors import ConvergenceError

__all__ = ["CELL", "ONE_CELL", "T0", "PULSES", "DT", "ours", "theirs", "compare_with_pybamm"]

CELL = battery.Cell.samsung_inr18650_30q()
ONE_CELL = battery.Pack(cell=CELL, n_series=1.0, n_parallel=1.0)
T0 = 298.15
# (current [A], duration [s]): discharge pulses at and below the 15 A rating, a charge at
# the 4 A rating, rests between (each sampled every DT)
PULSES = ((12.0, 120.0), (0.0, 60.0), (-4.0, 120.0), (0.0, 60.0), (15.0, 60.0), (0.0, 120.0))
DT = 0.5


def ours(pack, SOC0, pulses=PULSES, dt=DT):
    """Each pulse's samples from its start to its end: time, voltage, SOC, cell T."""

    @partial(jax.jit, static_argnums=2)
    def fly(state, I, n_steps):
        def one(s, _):
            s2 = battery.step(pack, s, I, T0, dt)
            return s2, (battery.terminal_voltage(pack, s2, I), s2.SOC, s2.T_cell_K, s2.v_rc)

        return jax.lax.scan(one, state, None, length=n_steps)

    state = battery.rested(pack, SOC0, T0)
    t0, rows = 0.0, []
    for I, duration in pulses:
        n = round(duration / dt)
        first = (battery.terminal_voltage(pack, state, I), state.SOC, state.T_cell_K, state.v_rc)
        state, (v, soc, T, v_rc) = fly(state, I, n)
        t = t0 + dt * np.arange(n + 1)
        rows.append((t, np.r_[first[0], v], np.r_[first[1], soc], np.r_[first[2], T],
                     np.concatenate([np.asarray(first[3])[None], np.asarray(v_rc)])))
        t0 += duration
    return rows


def theirs(SOC0):
    """PyBaMM's solution of the same pulses: per pulse (time, voltage, SOC, cell T, RC stored energy, heat)."""
    os.environ.setdefault("PYBAMM_DISABLE_TELEMETRY", "true")
    import pybamm  # noqa: PLC0415 (optional dependency)

    model = pybamm.equivalent_circuit.Thevenin(options={"number of rc elements": 2})
    values = pybamm.ParameterValues("ECM_Example")

    def ocv(sto):
        return pybamm.Interpolant(np.asarray(CELL.SOC_table), np.asarray(CELL.OCV_table_V), sto,
                                  name="ocv", interpolator="linear")

    def constant(value):
        return lambda *args: pybamm.Scalar(value)

    values.update({
        "Cell capacity [A.h]": CELL.capacity_Ah, "Nominal cell capacity [A.h]": CELL.capacity_Ah,
        "Initial SoC": SOC0, "Initial temperature [K]": T0, "Ambient temperature [K]": T0,
        "Open-circuit voltage [V]": ocv, "Entropic change [V/K]": constant(CELL.dOCV_dT),
        "R0 [Ohm]": constant(CELL.R0_ohm),
        "R1 [Ohm]": constant(float(CELL.R_rc_ohm[0])), "C1 [F]": constant(float(CELL.C_rc_F[0])),
        "R2 [Ohm]": constant(float(CELL.R_rc_ohm[1])), "C2 [F]": constant(float(CELL.C_rc_F[1])),
        "Element-2 initial overpotential [V]": 0.0,
        "Cell thermal mass [J/K]": CELL.heat_capacity_J_per_K,
        "Cell-jig heat transfer coefficient [W/K]": ONE_CELL.G_cell_structure,
        "Jig thermal mass [J/K]": ONE_CELL.structure_heat_capacity_J_per_K,
        "Jig-air heat transfer coefficient [W/K]": ONE_CELL.G_structure_coolant,
        "Upper voltage cut-off [V]": CELL.V_max + 0.5, "Lower voltage cut-off [V]": CELL.V_min - 0.5,
    })

    def words(I, duration):
        if I > 0:
            return f"Discharge at {I} A for {duration} seconds"
        if I < 0:
            return f"Charge at {-I} A for {duration} seconds"
        return f"Rest for {duration} seconds"

    experiment = pybamm.Experiment([words(I, d) for I, d in PULSES], period=f"{DT} seconds")
    solver = pybamm.IDAKLUSolver(rtol=1e-9, atol=1e-10)
    sim = pybamm.Simulation(model, parameter_values=values, experiment=experiment, solver=solver)
    solution = sim.solve()
    rows = []
    for step in solution.cycles:
        stored = sum(0.5 * float(C) * step[f"Element-{k + 1} overpotential [V]"].entries ** 2
                     for k, C in enumerate(CELL.C_rc_F))
        rows.append((step["Time [s]"].entries, step["Voltage [V]"].entries, step["SoC"].entries,
                     step["Cell temperature [K]"].entries, stored, step["Total heat generation [W]"].entries))
    return rows


def compare_with_pybamm(SOC0: float = 0.8) -> dict:
    """Largest differences over every sample: voltage [%], SOC [-], heat [W] (PyBaMM's
    booking, module notes) beside the largest heat, cell temperature [K] beside its bound,
    and the pulses' voltage span [V] and temperature rise [K] (a comparison of resting
    cells would show nothing)."""
    mine, pybamms = ours(ONE_CELL, SOC0), theirs(SOC0)
    worst_v = worst_soc = worst_dT = worst_q = 0.0
    most_stored = most_heat = 0.0
    for (I, _), (t, v, soc, T, v_rc), (t_b, v_b, soc_b, T_b, stored, heat_b) in zip(PULSES, mine, pybamms, strict=True):
        # PyBaMM samples each step on its own grid; compare ours at its times
        if not (np.isclose(t_b[0], t[0]) and np.isclose(t_b[-1], t[-1])):
            raise ConvergenceError(f"PyBaMM's pulse spans {t_b[0]:g}..{t_b[-1]:g} s, ours {t[0]:g}..{t[-1]:g} s")
        worst_v = max(worst_v, np.max(np.abs(np.interp(t_b, t, v) / v_b - 1.0)))
        worst_soc = max(worst_soc, np.max(np.abs(np.interp(t_b, t, soc) - soc_b)))
        worst_dT = max(worst_dT, np.max(np.abs(T_b - np.interp(t_b, t, T))))
        most_stored = max(most_stored, np.max(stored))
        state = battery.PackState(SOC=soc, v_rc=v_rc, T_cell_K=T, T_structure_K=T)
        booked_as_pybamm = (np.asarray(battery.heat_per_cell(ONE_CELL, state, I))
                            - np.sum(v_rc**2 / np.asarray(CELL.R_rc_ohm), axis=-1) + I * np.sum(v_rc, axis=-1))
        worst_q = max(worst_q, np.max(np.abs(np.interp(t_b, t, booked_as_pybamm) - heat_b)))
        most_heat = max(most_heat, np.max(np.abs(heat_b)))
    v_all = np.concatenate([r[1] for r in pybamms])
    return {"voltage_max_err_pct": float(100.0 * worst_v), "SOC_max_err": float(worst_soc),
            "heat_max_err_W": float(worst_q), "heat_max_W": float(most_heat), "T_cell_max_err_K": float(worst_dT),
            "T_cell_err_bound_K": float(most_stored / CELL.heat_capacity_J_per_K),
            "voltage_span_V": float(v_all.max() - v_all.min()), "T_cell_rise_K": float(pybamms[-1][3][-1] - T0),
            "pybamm_version": _pybamm_version()}


def _pybamm_version():
    import pybamm  # noqa: PLC0415 (optional dependency)

    return pybamm.__version__
