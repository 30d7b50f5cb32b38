"""Steady state of the whole STARC-ABL system in one Newton: both GTFs, both strings and the
tail fan, with the spool torque balances, and the power-management targets.

Unknowns (scaled): the 18 algebraic independents of `systems.starc_abl`, the five spool
speeds (as fractions of design, corrected to their inlet temperature), then per target:
each GTF's corrected fuel flow when its corrected fan speed is targeted, and the total
tail-fan motor torque when the tail fan's power or corrected speed is targeted. The torque
is shared between the motors of the connected strings.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from functools import partial

import jax
import jax.numpy as jnp
import numpy as np

from turboelectric.errors import ConvergenceError, InputError
from turboelectric.solvers.kept import kept
from turboelectric.solvers.newton import NewtonResult, NewtonStatus, newton_solve
from turboelectric.solvers.steady import solve_steady
from turboelectric.systems.gtf import inlet_state as gtf_inlet_state
from turboelectric.systems.gtf_design import design_guess as gtf_design_guess
from turboelectric.systems.starc_abl import N_UNKNOWNS, STARCDesign, STARCInputs, STARCOutputs, evaluate_starc
from turboelectric.systems.tailfan import inlet_state as tf_inlet_state
from turboelectric.systems.tailfan_design import design_guess as tf_design_guess

TAILFAN_TARGETS = ("power", "nc_pct")


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class STARCSteady:
    newton: NewtonResult
    inputs: STARCInputs
    states: jax.Array  # [rad/s]
    outputs: STARCOutputs


class STARCSteadyError(ConvergenceError):
    """The STARC-ABL steady state did not converge."""


def plant_unknowns(z):
    """The plant's algebraic independents x (`systems.starc_abl`'s N_UNKNOWNS) of the
    system Newton's unknowns z, which lead them (module notes)."""
    return z[:N_UNKNOWNS]


def system_unknowns(gtf_target: bool, tf_target) -> int:
    """How many unknowns z the system Newton solves for (`unpack_unknowns`' layout): the
    plant's, the five spool speeds, with gtf_target both fuel flows, with a tail-fan target
    its motors' torque."""
    return N_UNKNOWNS + 5 + (2 if gtf_target else 0) + (1 if tf_target is not None else 0)


def unpack_unknowns(design: STARCDesign, inputs: STARCInputs, z, gtf_target: bool, tf_target, share=None):
    """The system Newton's unknowns z as (inputs with the targeted fuel flows and motor
    torques filled in, the plant's algebraic independents x, the spool speeds s [rad/s])."""
    g, t = design.gtf, design.tailfan
    _, Tt2_1, Pt2_1 = gtf_inlet_state(g, inputs.gtf1)
    _, Tt2_2, Pt2_2 = gtf_inlet_state(g, inputs.gtf2)
    _, Tt2_t, _ = tf_inlet_state(t, inputs.tailfan)
    th1, th2 = jnp.sqrt(Tt2_1 / g.Tt2_des), jnp.sqrt(Tt2_2 / g.Tt2_des)
    n = N_UNKNOWNS
    x = plant_unknowns(z)
    s = jnp.stack([z[n] * g.N_L_des * th1, z[n + 1] * g.N_H_des * th1, z[n + 2] * g.N_L_des * th2,
                   z[n + 3] * g.N_H_des * th2, z[n + 4] * t.N_des * jnp.sqrt(Tt2_t / t.Tt2_des)])
    k = n + 5
    if gtf_target:
        wf1 = z[k] * g.Wf_des * (Pt2_1 / g.Pt2_des) * th1
        wf2 = z[k + 1] * g.Wf_des * (Pt2_2 / g.Pt2_des) * th2
        inputs = dataclasses.replace(inputs, gtf1=dataclasses.replace(inputs.gtf1, Wf=wf1),
                                     gtf2=dataclasses.replace(inputs.gtf2, Wf=wf2))
        k += 2
    if tf_target is not None:
        if share is None:
            share = inputs.connected / jnp.maximum(jnp.sum(inputs.connected), 1e-12)
        tau = z[k] * t.torque_des
        inputs = dataclasses.replace(inputs, tailfan=dataclasses.replace(
            inputs.tailfan, tau_motor_1=tau * share[0], tau_motor_2=tau * share[1]))
    return inputs, x, s


def system_residual(design, inputs, z, gtf_nfc, tf_target, tf_value, share):
    """The system Newton's residual (module notes); traceable, for callers that add
    equations of their own (the power split's thrust constraint)."""
    return system_residual_and_state(design, inputs, z, gtf_nfc, tf_target, tf_value, share)[0]


def system_residual_and_state(design, inputs, z, gtf_nfc, tf_target, tf_value, share):
    """The residual and, as an aux for the Newton, what a solution reports: (r, (inputs
    with the solved fuel flows and torques, spool speeds [rad/s], STARCOutputs))."""
    inputs, x, s = unpack_unknowns(design, inputs, z, gtf_nfc is not None, tf_target, share)
    r, ds, out = evaluate_starc(design, inputs, x, s)
    g, t, I = design.gtf, design.tailfan, design.inertias
    torques = jnp.stack([ds[0] * I.I_L / g.torque_L_des, ds[1] * I.I_H / g.torque_H_des,
                         ds[2] * I.I_L / g.torque_L_des, ds[3] * I.I_H / g.torque_H_des,
                         ds[4] * t.inertia / t.torque_des])
    parts = [r, torques]
    if gtf_nfc is not None:
        parts.append(jnp.stack([(out.gtf1.Nfc_pct - gtf_nfc[0]) / 100.0, (out.gtf2.Nfc_pct - gtf_nfc[1]) / 100.0]))
    if tf_target == "power":
        parts.append(jnp.atleast_1d((out.tailfan.P_motors - tf_value) / t.P_des))
    elif tf_target == "nc_pct":
        parts.append(jnp.atleast_1d((out.tailfan.Nc_pct - tf_value) / 100.0))
    return jnp.concatenate(parts), (inputs, s, out)


@kept
@partial(jax.jit, static_argnames=("gtf_target", "tf_target"))
def _solve(design, inputs, z0, gtf_nfc, tf_value, share, *, gtf_target, tf_target):
    nfc = gtf_nfc if gtf_target else None
    res = newton_solve(lambda z: system_residual_and_state(design, inputs, z, nfc, tf_target, tf_value, share), z0,
                       tol=1e-10, max_iter=80, has_aux=True)
    used, s, out = res.aux
    return STARCSteady(newton=dataclasses.replace(res, aux=None), inputs=used, states=s, outputs=out)


def initial_guess(design: STARCDesign, inputs: STARCInputs, gtf_nfc=None, gtf_target=True, tf_target="power"):
    """A start for the system Newton from the parts solved alone: each GTF on its inputs
    (at its speed target when given) and the tail fan at its design point."""
    parts = []
    speeds = []
    fuel = []
    for i, u in enumerate((inputs.gtf1, inputs.gtf2)):
        if gtf_nfc is not None:
            res = solve_steady(design.gtf, u, nfc_target=float(np.asarray(gtf_nfc)[i]), check=False)
        else:
            res = solve_steady(design.gtf, u, check=False)
        ok = int(res.newton.status) == NewtonStatus.CONVERGED
        # assembled in numpy: eager JAX operations would each compile
        xg = np.asarray(res.newton.x) if ok else np.concatenate([np.asarray(gtf_design_guess(design.gtf)), np.ones(1)])
        parts.append(xg[:7])
        speeds.extend([xg[7], xg[8]])
        fuel.append(xg[9] if (ok and gtf_nfc is not None) else 1.0)
    z = [*parts, np.asarray(tf_design_guess(design.tailfan)), np.ones(2), np.stack(speeds[:2] + speeds[2:] + [1.0])]
    if gtf_target:
        z.append(np.stack(fuel))
    if tf_target is not None:
        z.append(np.ones(1))
    return np.concatenate([np.atleast_1d(v) for v in z])


def solve_starc_steady(design: STARCDesign, inputs: STARCInputs, *, gtf_nfc_pct=None, tf_power_W=None,
                       tf_nc_pct=None, motor_share=None, z0=None, check=True) -> STARCSteady:
    """Solve the whole system at one operating point.

    gtf_nfc_pct  (2,) corrected fan speed targets of GTF1 and GTF2 [% of design]; when None
                 the GTFs run on the fuel flows in `inputs`
    tf_power_W   total motor shaft power delivered to the tail fan [W], or
    tf_nc_pct    tail-fan corrected speed target [% of design]; when both are None the motor
                 torques in `inputs.tailfan` are used
    motor_share  (2,) fractions of the targeted tail-fan torque given to motor 1 and 2 (they
                 need not sum to one only if the caller means it; an open string delivers
                 nothing whatever its share); by default the connected strings share equally.
                 The tail-fan controller's lever in a fault: with one GTF at idle it moves the
                 demand onto the other string.
    """
    if tf_power_W is not None and tf_nc_pct is not None:
        raise InputError("give at most one of tf_power_W and tf_nc_pct")
    tf_target = "power" if tf_power_W is not None else ("nc_pct" if tf_nc_pct is not None else None)
    tf_value = jnp.asarray(tf_power_W if tf_power_W is not None else (tf_nc_pct if tf_nc_pct is not None else 0.0), float)
    gtf_target = gtf_nfc_pct is not None
    nfc = jnp.asarray(gtf_nfc_pct if gtf_target else [0.0, 0.0], float)
    # strong float64 leaves: a weakly typed Python float would make a program of its own
    inputs = jax.tree_util.tree_map(lambda v: jnp.asarray(v, float), inputs)
    if z0 is None:
        z0 = initial_guess(design, inputs, gtf_nfc_pct, gtf_target, tf_target)
    z0 = jnp.asarray(z0, float)
    if motor_share is None:
        conn = jnp.asarray(inputs.connected, float)
        share = conn / jnp.maximum(jnp.sum(conn), 1e-12)
    else:
        share = jnp.asarray(motor_share, float)
        if share.shape != (2,) or not bool(jnp.all((share >= 0.0) & (share <= 1.0))):
            raise InputError(f"motor_share {np.asarray(share).tolist()} must be two fractions in 0..1")
    res = _solve(design, inputs, z0, nfc, tf_value, share, gtf_target=gtf_target, tf_target=tf_target)
    if check:
        n = float(res.newton.residual_norm)
        if int(res.newton.status) != NewtonStatus.CONVERGED or not n < 1e-8:
            raise STARCSteadyError(
                f"STARC-ABL steady state did not converge at alt {float(inputs.gtf1.alt_m):.0f} m, Mach "
                f"{float(inputs.gtf1.mach):.3f}: scaled residual norm {n:.3e} after "
                f"{int(res.newton.iterations)} iterations; Newton {NewtonStatus(int(res.newton.status)).message()}")
    return res
