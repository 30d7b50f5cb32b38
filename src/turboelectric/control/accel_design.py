"""The HP spool's acceleration budget from the stall margin (issue 18, item 2: designed
acceleration limits, as NASA's TTECTrA designs them for C-MAPSS40k, instead of one rate
scaled from sea level).

Method: the quasi-steady acceleration line. During an acceleration the fuel runs ahead of
the spools; at one instant the spool speeds are what they are and the extra fuel shows up
as an HP torque surplus, I_H·Ndot, with the flow path in balance around it (volume and
heat-soak dynamics are faster, or left out, as in the dynamic model itself). So at each
point of the steady operating line, holding both spool speeds (N_L, N_H) and every other
input (VBV, VAFN, extraction) at their steady values, we solve for the fuel flow and the
HP spool acceleration Ndot at which the HPC stall margin has come down to a floor:

    unknowns  the seven flow independents, Wf, Ndot
    equations the seven flow residuals, HP torque = I_H·Ndot, SM_HPC = floor

That Ndot is the most the HPC's margin allows at that speed; it is corrected, as the
FADEC holds it, by δ2 (control.fadec). What the same fuel does to the LPC, T4 and EGT is
reported beside it, so a design can take the smaller of this and the other limits'
rates. `linear_budget` is the same line to first order, read off the PWLM; the designed
controller's schedule (`design_accel_schedule`) is built on it: it costs no compilation,
and it lies on the safe side of the nonlinear line.

The LP spool is held at its steady speed: in a real acceleration it lags the HP spool (its inertia is larger), which lowers the LPC's operating line less than the steady
line assumes — the LPC column is therefore a bound to check on the closed loop, not a
result.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import jax
import jax.numpy as jnp
import numpy as np

from turboelectric.control.accel_schedule import AccelSchedule
from turboelectric.control.schedule_points import ScheduleSteady
from turboelectric.errors import ConvergenceError
from turboelectric.gas.atmosphere import T0
from turboelectric.solvers.newton import newton_solve
from turboelectric.solvers.steady import solve_steady
from turboelectric.systems.control_inputs import SM_FLOOR_PCT
from turboelectric.systems.envelope import envelope_points, grid_axes, to_grid
from turboelectric.systems.gtf import GTFInputs, evaluate, inlet_state
from turboelectric.systems.gtf_dynamics import LINEAR_OUTPUTS
from turboelectric.systems.starc_abl import STARCDesign

NDOT_SCALE = 1000.0  # [rad/s²] scales the Ndot unknown to order one


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class AccelBudget:
    """The acceleration line at steady points (each field one value per point).

    N_L, N_H: the frozen spool speeds [rad/s]; Ndot_max: the HP acceleration at which the
    HPC stall margin reaches the floor [rad/s²], Ndot_max_corrected that over δ2 [rad/s²];
    Wf_steady, Wf_accel: fuel flow on the steady and the acceleration line [kg/s];
    SM_HPC_steady, SM_LPC_steady, SM_LPC_accel [%]; T4_accel, EGT_accel [K] at the limit;
    status: the Newton status (0 converged)."""

    N_L: jax.Array
    N_H: jax.Array
    Ndot_max: jax.Array
    Ndot_max_corrected: jax.Array
    Wf_steady: jax.Array
    Wf_accel: jax.Array
    SM_HPC_steady: jax.Array
    SM_LPC_steady: jax.Array
    SM_LPC_accel: jax.Array
    T4_accel: jax.Array
    EGT_accel: jax.Array
    status: jax.Array


def acceleration_point(system: STARCDesign, inputs: GTFInputs, x_flow, N_L, N_H, SM_HPC_floor_pct):
    """The point of the acceleration line at frozen (N_L, N_H) where SM_HPC equals the floor
    [%], from a steady solution's flow independents `x_flow` and `inputs` (its Wf the
    steady one). Returns (Ndot [rad/s²], Wf [kg/s], outputs, Newton result). Traceable."""
    d, I_H = system.gtf, system.inertias.I_H
    Wf0 = inputs.Wf

    def residual(z):
        u = dataclasses.replace(inputs, Wf=z[7] * Wf0)
        r, torques, out = evaluate(d, u, z[:7], N_L, N_H)
        accel = (torques[1] - I_H * z[8] * NDOT_SCALE) / d.torque_H_des
        return jnp.concatenate([r, jnp.stack([accel, (out.SM_HPC - SM_HPC_floor_pct) / 100.0])])

    # from the steady point with a little extra fuel: the margin falls as fuel is added
    z0 = jnp.concatenate([x_flow, jnp.array([1.2, 0.2])])
    res = newton_solve(residual, z0, max_iter=80)
    # the outputs once more at the root, outside the iterations: carried through them, the
    # whole output tree made the compiled solve several times larger
    _, _, out = evaluate(d, dataclasses.replace(inputs, Wf=res.x[7] * Wf0), res.x[:7], N_L, N_H)
    return res.x[8] * NDOT_SCALE, res.x[7] * Wf0, out, res


def _budget(system, inputs, x_flow, N_L, N_H, floor):
    ndot, wf, out, res = acceleration_point(system, inputs, x_flow, N_L, N_H, floor)
    _, _, Pt2 = inlet_state(system.gtf, inputs)
    return ndot, ndot / (Pt2 / 101325.0), wf, out.SM_LPC, out.T4, out.EGT, res.status


_budget_batch = jax.jit(jax.vmap(_budget, in_axes=(None, 0, 0, 0, 0, None)))


def acceleration_budget(system: STARCDesign, inputs: GTFInputs, nfc_pct, SM_HPC_floor_pct: float = 10.0
                        ) -> AccelBudget:
    """The acceleration line over steady points: `inputs` batched (VBV, VAFN, extraction as
    the schedules give them), each solved at its corrected fan speed `nfc_pct` [%] first,
    then taken to the HPC floor (module notes)."""
    ss = solve_steady(system.gtf, inputs, nfc_target=nfc_pct)
    _, Tt2, _ = inlet_state(system.gtf, ss.inputs)
    theta = jnp.sqrt(Tt2 / system.gtf.Tt2_des)
    N_L = ss.newton.x[:, 7] * system.gtf.N_L_des * theta
    N_H = ss.newton.x[:, 8] * system.gtf.N_H_des * theta
    floor = jnp.asarray(SM_HPC_floor_pct, float)
    ndot, ndot_c, wf, sm_lpc, t4, egt, status = _budget_batch(system, ss.inputs, ss.newton.x[:, :7], N_L, N_H, floor)
    f = lambda v: jnp.asarray(np.asarray(v, float))  # noqa: E731
    return AccelBudget(N_L=f(N_L), N_H=f(N_H), Ndot_max=f(ndot), Ndot_max_corrected=f(ndot_c),
                       Wf_steady=f(ss.inputs.Wf), Wf_accel=f(wf), SM_HPC_steady=f(ss.outputs.SM_HPC),
                       SM_LPC_steady=f(ss.outputs.SM_LPC), SM_LPC_accel=f(sm_lpc), T4_accel=f(t4),
                       EGT_accel=f(egt), status=jnp.asarray(np.asarray(status)))


# *assumed*: the schedule allows half of the HPC budget. The budget is quasi-steady (the LP
# spool frozen, sensors and fuel valve instantaneous); the other half covers what it leaves
# out: the lagged Ndot the limiter acts on lets the rate overshoot its limit for a few
# samples, and an LP spool that lags the HP spool moves the HPC operating line.
BUDGET_FRACTION = 0.5
# A point whose steady HPC margin is already at or below the floor has no budget; it still
# gets this share of its flight condition's largest rate, so that the schedule never stops
# an engine from accelerating out of it. (The altitude idle keeps the loop above such points:
# `control.power_management.operable_idle`.)
NO_BUDGET_SHARE = 0.1


def linear_budget(pwlm, steady: ScheduleSteady, SM_floor_pct: float):
    """The acceleration line to first order, from the PWLM (no solve, nothing to compile):
    at frozen spool speeds a fuel step δWf moves the HP acceleration by B·δWf and the HPC
    margin by D·δWf (the linear model's immediate response), so the margin reaches the
    floor at Ndot = B·(SM_HPC − floor)/(−D). The margin falls faster than linearly as fuel
    is added, so this lies below the nonlinear line (`acceleration_budget`: a test measures
    by how much). `steady`: the ScheduleSteady of any health; its steady margins with the
    PWLM's (new engine's) sensitivities. Returns Ndot at each grid point (n_alt, n_mach,
    n_power) [rad/s²], uncorrected."""
    B = np.asarray(pwlm.models.B)[..., 1, 0]  # ∂(dN_H/dt)/∂Wf
    D = np.asarray(pwlm.models.D)[..., LINEAR_OUTPUTS.index("SM_HPC"), 0]  # ∂SM_HPC/∂Wf at once
    SM = np.asarray(to_grid(steady.gtf.outputs.SM_HPC))
    return B * (SM - SM_floor_pct) / np.where(D < 0.0, -D, np.inf)


def design_accel_schedule(system: STARCDesign, steady_sets, pwlm=None, *, SM_floor_pct: float = SM_FLOOR_PCT,
                          budget_fraction: float = BUDGET_FRACTION) -> AccelSchedule:
    """The acceleration schedule from the HPC stall-margin budget (module notes) of every
    engine in `steady_sets` (ScheduleSteady of each health, the 726 points each): at each
    flight condition the knots are the first set's corrected HP speeds at the envelope's
    power settings; the rate at a knot is `budget_fraction` × the smallest budget any set
    has at that corrected speed (interpolated between its own power settings). With a
    PWLM the budget is its first-order one (`linear_budget`); without, the nonlinear
    acceleration line (`acceleration_budget`, a Newton solve per point)."""
    nfc = jnp.asarray(envelope_points()["nfc_pct"])
    rates, speeds = [], []
    for st in steady_sets:
        _, Tt2, Pt2 = inlet_state(system.gtf, st.gtf.inputs)
        if pwlm is None:
            b = acceleration_budget(system, st.gtf.inputs, nfc, SM_floor_pct)
            bad = np.asarray(b.status) != 0
            if bad.any():
                raise ConvergenceError(f"the acceleration budget did not converge at {int(bad.sum())} envelope points")
            rates.append(np.asarray(to_grid(b.Ndot_max_corrected)))
        else:
            rates.append(linear_budget(pwlm, st, SM_floor_pct) / np.asarray(to_grid(Pt2 / 101325.0)))
        speeds.append(np.asarray(to_grid(st.gtf.outputs.N_H / jnp.sqrt(Tt2 / T0))))
    knots = speeds[0]
    order = np.argsort(knots, axis=-1)
    knots = np.take_along_axis(knots, order, axis=-1)
    allowed = np.take_along_axis(rates[0], order, axis=-1)
    for NHc, rate in zip(speeds[1:], rates[1:]):
        for ia, im in np.ndindex(knots.shape[:2]):
            o = np.argsort(NHc[ia, im])
            allowed[ia, im] = np.minimum(allowed[ia, im], np.interp(knots[ia, im], NHc[ia, im][o], rate[ia, im][o]))
    top = np.max(allowed, axis=-1, keepdims=True)
    allowed = budget_fraction * np.maximum(allowed, NO_BUDGET_SHARE * top)
    alts, mach, _ = grid_axes()
    f = lambda v: jnp.asarray(np.asarray(v, float))  # noqa: E731
    return AccelSchedule(alt_m=f(alts), mach=f(mach), NHc_knots=f(knots), Ndot_corrected=f(allowed), scale=f(1.0),
                         SM_floor_pct=f(SM_floor_pct), budget_fraction=f(budget_fraction))
