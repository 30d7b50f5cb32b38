"""The energy balance of a closed-loop run with or without packs on its buses: what each
part of the electrical chain gave and took, integrated over the run, and how far each
balance is from closing. What each can show:

- pack (each bus), the one physical check: the chemical energy the cells gave up, from
  the path of their SOC (integrated by the pack's Runge-Kutta step) over the embedded OCV
  curve, against the energy at the terminals (V·I), the heat in R0 and in the RC pairs'
  resistors, and the energy the RC pairs' capacitors hold at the end over their start.
  It fails if the state's integration, the circuit's voltage or the heat's terms disagree;
- terminal (each bus): the terminal power V·I against the power the converter asked of
  the pack (`current_for_power` solves for the current): it fails where the demand was
  beyond what the circuit can give and was held at its limit;
- bus (each string): the generator's shaft power and the pack converter's power into the
  bus against the motor's shaft power and every loss between, each loss from its own
  component's efficiency (electrical.network). The string's bookkeeping, closed by its
  construction: it fails only if one of the chain's pieces stops agreeing with the others;
- shaft: the generator's shaft power against the LP extraction the GTF's own model took,
  which differ only where the GTF caps an extraction beyond its LPT's power;
- engine (each GTF, systems.gtf.GTFEnergyFlows): the fuel's chemical power and the
  captured stream's enthalpy flux against the nozzles' and the bleeds' enthalpy fluxes,
  the burner's unreleased share, the shafts' extraction, the gearbox's loss and the power
  accelerating the spools. Each component sets its own power as its stream's change of
  W·ht, so this holds if the assembly routes every stream and every shaft's power to one
  place: it fails where a bleed or cooling flow is lost or counted twice, a mix or duct
  does not keep W·ht, or a torque leaves a term out. It cannot tell whether a component's
  W·ht change is the right one (the maps and pyCycle's comparison say that).

Each residual is relative to the throughput of its balance (the integral of its largest
flows' magnitude). What this cannot show: the converter's loss, which is its efficiency's
definition rather than a second computation; the spools' kinetic energy over the run
(their acceleration power enters at each instant, not as the integrator's end state).
"""

from __future__ import annotations

import jax
import numpy as np

from turboelectric.control.closed_loop import RECORDED_COLUMN
from turboelectric.errors import InputError, NonFiniteError
from turboelectric.studies.hybrid_summary import Balance, RunBalances

__all__ = ["energy_balance"]


def _ocv_integral(soc_table, ocv_table, a, b):
    """∫ OCV(SOC) dSOC from a to b of the piecewise-linear table held at its ends, exact."""
    soc_table, ocv_table = np.asarray(soc_table, float), np.asarray(ocv_table, float)

    def F(x):
        x = np.asarray(x, float)
        # primitive of the interpolant: nodes, then the held ends
        nodes = np.concatenate([[0.0], np.cumsum(0.5 * (ocv_table[1:] + ocv_table[:-1]) * np.diff(soc_table))])
        xc = np.clip(x, soc_table[0], soc_table[-1])
        k = np.clip(np.searchsorted(soc_table, xc, side="right") - 1, 0, soc_table.size - 2)
        s0, v0 = soc_table[k], ocv_table[k]
        slope = (ocv_table[k + 1] - v0) / (soc_table[k + 1] - s0)
        inside = nodes[k] + v0 * (xc - s0) + 0.5 * slope * (xc - s0) ** 2
        return inside + ocv_table[0] * np.minimum(x - soc_table[0], 0.0) + ocv_table[-1] * np.maximum(
            x - soc_table[-1], 0.0)

    return F(b) - F(a)


def energy_balance(result, dt_s, ems=None) -> RunBalances:
    """The run's balances (module notes), `rel_err` the largest; `result` a ClosedLoopResult of the package's loop (its
    records hold the strings' and the GTFs' flows: control.closed_loop_records.StringFlows,
    systems.gtf.GTFEnergyFlows), dt_s the steps' lengths [s] (n,) or one length, ems the run's control.ems.EMS (None: no packs). The
    run's last step, whose end state is not recorded, is left out of the pack's balance."""
    rec = result.records
    if "strings" not in rec:
        raise InputError("the run's records hold no strings' power flows (records['strings']): fly it in the "
                         "package's closed loop (control.closed_loop.run_cases or run_closed_loop)")
    f = rec["strings"]
    n = np.asarray(f.P_generator_shaft).shape[0]
    h = np.broadcast_to(np.asarray(dt_s, float), (n,))[:, None]
    out = {}
    gen, bat = np.asarray(f.P_generator_shaft), np.asarray(f.P_battery_bus)
    motor, loss = np.asarray(f.P_motor_shaft), np.asarray(f.P_loss_total)
    for i in range(2):
        r = np.sum((gen + bat - motor - loss)[:, i] * h[:, 0])
        scale = np.sum((np.abs(gen) + np.abs(bat) + np.abs(motor))[:, i] * h[:, 0])
        out[f"bus{i + 1}"] = {"residual_J": float(r), "throughput_J": float(scale)}
    gtf_ext = np.asarray(rec["gtf"])[:, :, RECORDED_COLUMN["P_LP_ext"]]
    out["shaft"] = {"residual_J": float(np.sum(np.abs(gtf_ext - gen) * h)),
                    "throughput_J": float(np.sum(np.abs(gen) * h))}
    if "engines" not in rec:
        raise InputError("the run's records hold no GTFs' energy flows (records['engines']): fly it in the "
                         "package's closed loop (control.closed_loop.run_cases or run_closed_loop)")
    e = jax.tree_util.tree_map(np.asarray, rec["engines"])
    into = e.P_fuel_chemical + e.H_inlet
    out_of = (e.H_nozzles + e.H_bleeds + e.P_combustion_loss + e.P_extracted + e.P_gear_loss
              + e.P_spool_acceleration)
    size = e.P_fuel_chemical + np.abs(e.H_inlet) + np.abs(e.H_nozzles)
    for i in range(2):
        # the balance holds at every instant: its magnitude summed, so that errors of
        # either sign (a spool's acceleration and deceleration) cannot cancel
        out[f"engine{i + 1}"] = {"residual_J": float(np.sum(np.abs(into - out_of)[:, i] * h[:, 0])),
                                 "throughput_J": float(np.sum(size[:, i] * h[:, 0]))}
    if ems is not None:
        b = rec["battery"]
        pack, cell = ems.pack, ems.pack.cell
        cells = float(pack.n_series * pack.n_parallel)
        soc, v_rc = np.asarray(b.SOC), np.asarray(b.v_rc)  # (n, 2), (n, 2, n_rc)
        I, V, E = np.asarray(b.I_pack), np.asarray(b.V_pack), np.asarray(b.OCV_pack)
        R_rc, C_rc = np.asarray(cell.R_rc_ohm), np.asarray(cell.C_rc_F)
        i_cell = I / float(pack.n_parallel)
        k = slice(0, n - 1)  # steps whose end state is the next record
        hk = h[k]
        chemical = -3600.0 * float(cell.capacity_Ah) * cells * _ocv_integral(
            cell.SOC_table, cell.OCV_table_V, soc[:-1], soc[1:])
        # the current is held over a step while OCV and the RC drops move: V at the step's end
        # is the same current through the circuit at the next record's OCV and drops
        V_end = V[:-1] + (E[1:] - E[:-1]) - float(pack.n_series) * (np.sum(v_rc[1:], -1) - np.sum(v_rc[:-1], -1))
        terminal = 0.5 * (V[:-1] + V_end) * I[:-1] * hk
        r0_heat = cells * i_cell[:-1] ** 2 * float(cell.R0_ohm) * hk
        rc_heat = cells * 0.5 * np.sum((v_rc[:-1] ** 2 + v_rc[1:] ** 2) / R_rc, -1) * hk
        stored = cells * 0.5 * np.sum(C_rc * (v_rc[-1] ** 2 - v_rc[0] ** 2), -1)
        for i in range(2):
            r = np.sum(chemical[:, i]) - np.sum(terminal[:, i]) - np.sum(r0_heat[:, i]) - np.sum(rc_heat[:, i]) \
                - stored[i]
            scale = np.sum(np.abs(chemical[:, i])) + np.sum(np.abs(terminal[:, i]))
            out[f"pack{i + 1}"] = {"residual_J": float(r), "throughput_J": float(scale)}
            P_pack = np.asarray(b.P_pack)[:, i]
            out[f"terminal{i + 1}"] = {"residual_J": float(np.sum(np.abs(V[:, i] * I[:, i] - P_pack) * h[:, 0])),
                                       "throughput_J": float(np.sum(np.abs(P_pack) * h[:, 0]))}
    balances = {}
    for name, v in out.items():
        if not (np.isfinite(v["residual_J"]) and np.isfinite(v["throughput_J"])):
            raise NonFiniteError(f"the {name} energy balance is not finite (residual {v['residual_J']!r} J, "
                                 f"throughput {v['throughput_J']!r} J): the run carries a NaN or inf")
        balances[name] = Balance(**v, rel_err=abs(v["residual_J"]) / v["throughput_J"] if v["throughput_J"] > 0.0
                                 else 0.0)
    return RunBalances(**balances, rel_err=max(b.rel_err for b in balances.values()))

