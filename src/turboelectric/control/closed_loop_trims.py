"""Many trims in one program: the closed loop's steady start for a batch of cases that differ
in ambient (altitude, ISA deviation) and in each GTF's health, as a fleet study asks for
thousands of them.

`closed_loop_runs.trim` trims one case eagerly: a parts-alone first guess, the system
Newton, a march from another power setting when that fails. A fleet's cases are small
perturbations of one nominal case, so here every case starts from the nominal case's
solution (scaled unknowns, which corrected speeds and flows keep of order one whatever the
day) and one vmapped Newton solves them all. A case whose Newton does not converge is
not dropped and not retried here: its status comes back with it, for the study to count.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import partial

import jax
import jax.numpy as jnp
import numpy as np

from turboelectric.control.closed_loop_runs import steady_loop_state
from turboelectric.control.closed_loop_step import ControllerDesign, LoopState
from turboelectric.control.power_management import gtf_nfc_demand
from turboelectric.control.schedules import schedule_at, scheduled_starc_inputs
from turboelectric.errors import InputError
from turboelectric.gas.atmosphere import check_flight_condition
from turboelectric.solvers.kept import kept
from turboelectric.solvers.newton import newton_solve
from turboelectric.solvers.starc_steady import system_residual_and_state, system_unknowns
from turboelectric.status import SolverStatus
from turboelectric.systems.parameters import GTFHealth
from turboelectric.systems.starc_abl import STARCDesign, STARCInputs, STARCOutputs

__all__ = ["TRIM_TOL", "TrimBatch", "nfc_demand", "prepare_trims", "trim_batch", "trim_batch_shapes", "trim_residual"]

# The system Newton's tolerance on its scaled residuals, as the eager trim solves it.
TRIM_TOL = 1e-10


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class TrimBatch:
    """Trimmed starts of a batch of cases, every leaf with a leading case axis: the loop's
    state, the base inputs (fuel flows and motor torques of the trim filled in), the steady
    outputs, the Newton's unknowns, its status (`SolverStatus` codes) and the 2-norm of its
    scaled residual."""

    state: LoopState
    base: STARCInputs
    outputs: STARCOutputs
    z: jax.Array
    status: jax.Array
    residual_norm: jax.Array

    @property
    def converged(self):
        return self.status == int(SolverStatus.CONVERGED)


def trim_residual(system: STARCDesign, ctrl: ControllerDesign, alt_m, mach, dT_isa, nfc, health1, health2):
    """The system Newton's residual of one case's trim (z -> (r, (inputs used, spool
    speeds, STARCOutputs))): the trim of closed_loop_runs.trim at the GTFs' corrected fan
    speed nfc [%], both strings connected, no PLA offsets. Traceable in every argument."""
    nc = schedule_at(ctrl.schedules, alt_m, mach, nfc).tailfan_nc_pct
    base = scheduled_starc_inputs(ctrl.schedules, alt_m, mach, nfc, dT_isa, health1=health1, health2=health2,
                                  connected=(1.0, 1.0), p=system.gtf.inputs)
    base = jax.tree_util.tree_map(lambda v: jnp.asarray(v, float), base)
    share = jnp.full(2, 0.5)
    return lambda z: system_residual_and_state(system, base, z, jnp.stack([nfc, nfc]), "nc_pct", nc, share)


def _trim_one(system: STARCDesign, ctrl: ControllerDesign, z0, alt_m, mach, dT_isa, nfc, health1, health2):
    res = newton_solve(trim_residual(system, ctrl, alt_m, mach, dT_isa, nfc, health1, health2), z0, tol=TRIM_TOL,
                       max_iter=80, has_aux=True)
    used, s, o = res.aux
    return TrimBatch(state=steady_loop_state(used, s, res.x, o), base=used, outputs=o, z=res.x, status=res.status,
                     residual_norm=res.residual_norm)


@kept
@jax.jit
def _trims(system, ctrl, z0, alt_m, mach, dT_isa, nfc, health1, health2):
    return jax.vmap(partial(_trim_one, system, ctrl))(z0, alt_m, mach, dT_isa, nfc, health1, health2)


@kept
@jax.jit
def nfc_demand(ctrl, pla_deg, alt_m, mach):
    """Each case's corrected fan speed command [%] at its lever, altitude and Mach (the
    power management's, as the loop commands it); one value per case each."""
    return jax.vmap(gtf_nfc_demand, in_axes=(None, 0, 0, 0))(ctrl.power, pla_deg, alt_m, mach)


def trim_batch(system: STARCDesign, ctrl: ControllerDesign, z0, *, alt_m, mach, dT_isa, health1: GTFHealth,
               health2: GTFHealth, pla_deg=None, nfc_pct=None) -> TrimBatch:
    """Trim every case (module notes) from the system Newton's unknowns z0: a nominal
    trim's (`closed_loop_runs.trim(...)[2].newton.x`) for every case, or one per case. alt_m [m], mach [-], dT_isa [K] and
    either pla_deg [deg] (the lever, through the power management, as the closed loop
    commands it) or nfc_pct [%] (both GTFs' corrected fan speed): one value per case;
    health1/health2: GTFHealth with one value per case in every leaf. One program per
    batch size, whichever is given. An ambient outside the models' range (the atmosphere's,
    the gas properties' 200 K floor) is a LimitError naming the first such case."""
    if (pla_deg is None) == (nfc_pct is None):
        raise InputError("trim_batch takes either pla_deg or nfc_pct")
    # the eager trim's range check, for every case at once: the vmapped solve would compute
    # an ambient beyond the gas properties silently
    check_flight_condition(np.asarray(alt_m, float), np.asarray(mach, float), np.asarray(dT_isa, float))
    f = lambda v: jnp.asarray(v, float)  # noqa: E731  (strong float64: one program whatever the caller passed)
    h1, h2 = jax.tree_util.tree_map(f, health1), jax.tree_util.tree_map(f, health2)
    nfc = f(nfc_pct) if pla_deg is None else nfc_demand(ctrl, f(pla_deg), f(alt_m), f(mach))
    z0 = jnp.broadcast_to(f(z0), nfc.shape + jnp.shape(z0)[-1:])
    return _trims(system, ctrl, z0, f(alt_m), f(mach), f(dT_isa), nfc, h1, h2)


def _case_shapes(system: STARCDesign, cases: int):
    """The shapes trim_batch hands its programs for `cases` cases: the unknowns, one value
    per case, each engine's health."""
    v = jax.ShapeDtypeStruct((cases,), jnp.float64)
    health = jax.tree_util.tree_map(lambda _: v, system.health.new)
    return jax.ShapeDtypeStruct((cases, system_unknowns(True, "nc_pct")), jnp.float64), v, health


def prepare_trims(system: STARCDesign, ctrl: ControllerDesign, cases: int) -> None:
    """Compile, without running, trim_batch's programs for `cases` cases (kept.prepare)."""
    z0, v, health = _case_shapes(system, cases)
    nfc_demand.prepare(ctrl, v, v, v)
    _trims.prepare(system, ctrl, z0, v, v, v, v, health, health)


def trim_batch_shapes(system: STARCDesign, ctrl: ControllerDesign, cases: int) -> TrimBatch:
    """The shapes and dtypes of a TrimBatch of `cases` cases (jax.ShapeDtypeStruct
    leaves), without solving one: what a program flown from it is compiled for."""
    z0, v, health = _case_shapes(system, cases)
    return jax.eval_shape(_trims.__wrapped__, system, ctrl, z0, v, v, v, v, health, health)
