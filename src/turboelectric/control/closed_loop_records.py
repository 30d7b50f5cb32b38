"""What a closed-loop run records and how it is read: the GTFs' and the tail fan's
recorded signals (RECORDED, TAILFAN_RECORDED, read by name through RECORDED_COLUMN and
TAILFAN_RECORDED_COLUMN), the result of a run (ClosedLoopResult), its convergence check
and the limits it exceeded.

The recorded signals are not computed inside the loop: `recorded_at` evaluates the plant
once more at a step's solved state and inputs (`run_closed_loop`'s notes), each
string's power flows (StringFlows) and each GTF's energy flows (GTFEnergyFlows) among
them, for the run's energy balance.
"""

from __future__ import annotations

from dataclasses import dataclass
from types import MappingProxyType

import jax
import jax.numpy as jnp
import numpy as np

from turboelectric.control.closed_loop_step import Command, ControllerDesign, plant_inputs
from turboelectric.errors import ConvergenceError
from turboelectric.systems.gtf import energy_flows
from turboelectric.systems.starc_abl import STARCDesign, STARCInputs, starc_plant

__all__ = [
    "RECORDED",
    "TAILFAN_RECORDED",
    "RECORDED_COLUMN",
    "TAILFAN_RECORDED_COLUMN",
    "StringFlows",
    "recorded_at",
    "ClosedLoopResult",
    "ClosedLoopError",
    "check_closed_loop",
    "LIMIT_TOLERANCE",
    "LimitViolation",
    "limit_violations",
]

RECORDED = ("Nfc_pct", "N_L", "N_H", "Ps3", "EGT", "T4", "SM_LPC", "SM_HPC", "SM_fan", "Fn", "Wf", "P_LP_ext")
TAILFAN_RECORDED = ("Nc_pct", "N", "P_motors", "SM_fan", "Fn")
# The records' last axis, by signal name: records["gtf"][..., RECORDED_COLUMN["Fn"]] is each
# GTF's net thrust, records["tailfan"][..., TAILFAN_RECORDED_COLUMN["N"]] the tail fan's speed.
RECORDED_COLUMN = MappingProxyType({k: i for i, k in enumerate(RECORDED)})
TAILFAN_RECORDED_COLUMN = MappingProxyType({k: i for i, k in enumerate(TAILFAN_RECORDED)})


def _recorded(y):
    g = jnp.stack([jnp.stack([getattr(o, k) for k in RECORDED]) for o in (y.gtf1, y.gtf2)])
    return g, jnp.stack([getattr(y.tailfan, k) for k in TAILFAN_RECORDED])


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class StringFlows:
    """Each string's powers at one step, each (2,) [W]: the generator's shaft power, the
    pack converter's power into the bus, the motor's shaft power, every loss between them
    (network.StringState's fields of those names)."""

    P_generator_shaft: jax.Array
    P_battery_bus: jax.Array
    P_motor_shaft: jax.Array
    P_loss_total: jax.Array


def recorded_at(system: STARCDesign, base: STARCInputs, x, s, cmd, row, flows: bool = False):
    """The RECORDED (2, ·) and TAILFAN_RECORDED signals of one step from its solved state;
    cmd the step's command as the records keep it (`Command.to_vector`). flows: also the
    strings' StringFlows and both GTFs' energy flows (systems.gtf.GTFEnergyFlows, each
    field (2,)), from the same evaluation."""
    y = starc_plant(system, x, s, plant_inputs(base, row, Command.from_vector(cmd)))[2]
    g, tf = _recorded(y)
    if not flows:
        return g, tf
    pick = lambda k: jnp.stack([getattr(y.string1, k), getattr(y.string2, k)])  # noqa: E731
    strings = StringFlows(**{k: pick(k) for k in ("P_generator_shaft", "P_battery_bus", "P_motor_shaft",
                                                     "P_loss_total")})
    engines = jax.tree_util.tree_map(lambda a, b: jnp.stack([a, b]), energy_flows(system.gtf, y.gtf1),
                                     energy_flows(system.gtf, y.gtf2))
    return g, tf, strings, engines


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class ClosedLoopResult:
    """t [s] of each step's start, where its record is taken; records (dict of arrays with a
    leading time axis: plant states, the GTFs' RECORDED signals (n, 2, ·), the tail fan's
    TAILFAN_RECORDED, fuel flows, commands (`Command.from_vector` names them), VBV, the
    regulator in control); failed flag, fail_time [s] and fail_residual of the first step
    whose flow balance did not converge."""

    t: jax.Array
    records: dict
    failed: jax.Array
    fail_time: jax.Array
    fail_residual: jax.Array


class ClosedLoopError(ConvergenceError):
    """The closed-loop run stopped: a step's flow balance did not converge."""


def check_closed_loop(result: ClosedLoopResult) -> None:
    if bool(result.failed):
        raise ClosedLoopError(
            f"closed-loop run stopped at t = {float(result.fail_time):.3f} s: the flow balance did not converge "
            f"(residual {float(result.fail_residual):.3e}); the operating point may have left the maps")


LIMIT_TOLERANCE = 0.005  # the Min/Max regulators hold a limit by feedback: 0.5 % transient overshoot allowed


@dataclass(frozen=True)
class LimitViolation:
    """A limit a run exceeded: the engine, the quantity and its limit, the worst value, when
    it first crossed [s] and for how long in all [s]."""

    engine: str
    quantity: str
    limit: float
    worst: float
    first_t_s: float
    duration_s: float


def limit_violations(result: ClosedLoopResult, ctrl: ControllerDesign, *, tol: float = LIMIT_TOLERANCE,
                     engines=("GTF1", "GTF2")) -> list[LimitViolation]:
    """Every limit the run exceeded (an empty list: flown within limits). Checked: the
    limits the FADEC protects (N_L, N_H, Ps3, EGT maxima, the ratio unit Wf/Ps3 both
    ways) and the tail fan's speed and motor power, each with `tol` of overshoot; and
    surge itself (a stall margin of a compressor or fan at or below zero), with none.
    One result, not a batch (index a batched result first)."""

    t = np.asarray(result.t)
    h = np.diff(np.append(t, 2 * t[-1] - t[-2])) if t.size > 1 else np.ones_like(t)
    g = np.asarray(result.records["gtf"])
    tf = np.asarray(result.records["tailfan"])
    col, tcol = RECORDED_COLUMN, TAILFAN_RECORDED_COLUMN
    found = []

    def check(engine, quantity, value, limit, upper, allowed):
        # upper: a maximum (value above `allowed` is a violation), else a minimum
        bad = value > allowed if upper else value < allowed
        if bad.any():
            k = int(np.flatnonzero(bad)[0])
            found.append(LimitViolation(engine=engine, quantity=quantity, limit=float(limit),
                                        worst=float(value.max() if upper else value.min()), first_t_s=float(t[k]),
                                        duration_s=float(np.sum(h[bad]))))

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
