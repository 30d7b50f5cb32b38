"""Piecewise linear model over the envelope (paper ref. 16: Lawrence & Rugh gain scheduling).

The 726 envelope equilibria are linearized in one batched call; between them the matrices
and equilibria are interpolated on altitude, Mach number and power level (corrected fan
speed). The grid is a stack of altitude rows, each with its own six Mach numbers, so a
query is linear in power within a row, linear in Mach within a row, and linear in altitude
between the two bracketing rows: eight grid points, weights summing to one.
"""

from __future__ import annotations

import dataclasses

from dataclasses import dataclass

import jax
import jax.numpy as jnp

from turboelectric.solvers.envelope import solve_envelope
from turboelectric.solvers.kept import SHORT_RUN
from turboelectric.solvers.linearize import LinearModel, linearize
from turboelectric.systems.envelope import corner_weights as envelope_corner_weights
from turboelectric.systems.envelope import grid_axes, to_grid
from turboelectric.systems.gtf import GTFDesign
from turboelectric.systems.gtf_dynamics import GTFPlant, gtf_linear_fn, input_vector, scaled_inertias
from turboelectric.systems.parameters import NEW_ENGINE, GTFHealth


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class PWLM:
    """models: LinearModel with leading axes (altitude, Mach, power); alt_m (n_alt,),
    mach (n_alt, n_mach), power_pct (n_power,) increasing."""

    models: LinearModel
    alt_m: jax.Array
    mach: jax.Array
    power_pct: jax.Array


def corner_weights(pwlm: PWLM, alt_m, mach, power_pct):
    """The eight (alt, Mach, power) grid indices around a query and their weights; outside
    the grid the nearest edge is held (no extrapolation)."""
    return envelope_corner_weights(pwlm.alt_m, pwlm.mach, pwlm.power_pct, alt_m, mach, power_pct)


def interpolate(pwlm: PWLM, alt_m, mach, power_pct) -> LinearModel:
    """The linear model at (alt_m [m], mach [-], power_pct [% Nfc])."""
    idx, w = corner_weights(pwlm, alt_m, mach, power_pct)
    return jax.tree_util.tree_map(
        lambda leaf: jnp.tensordot(w, leaf[idx[:, 0], idx[:, 1], idx[:, 2]], axes=1), pwlm.models)


def _linearize_point(plant: GTFPlant, result_point):
    res = result_point
    s = jnp.stack([res.outputs.N_L, res.outputs.N_H])
    # The extraction enters the dynamics as the generator's power demand, an input: the
    # steady-state cap at a fraction of LPT power is a scheduling rule, not plant physics.
    inputs = dataclasses.replace(res.inputs, P_LP_ext=res.outputs.P_LP_ext,
                                 LP_ext_max_fraction=jnp.ones_like(res.inputs.LP_ext_max_fraction))
    return linearize(gtf_linear_fn(plant, inputs), res.newton.x[:7], s, input_vector(inputs))


_linearize_batch = jax.jit(jax.vmap(_linearize_point, in_axes=(None, 0)), compiler_options=SHORT_RUN)


def build_pwlm(design: GTFDesign, health: GTFHealth = NEW_ENGINE, envelope=None) -> PWLM:
    """Solve the envelope (or take a solved one) and linearize all 726 points in one call."""
    env = solve_envelope(design, health) if envelope is None else envelope
    models = _linearize_batch(GTFPlant(design, scaled_inertias(design)), env)
    alts, mach, power = grid_axes()
    return PWLM(models=jax.tree_util.tree_map(to_grid, models), alt_m=jnp.asarray(alts),
                mach=jnp.asarray(mach), power_pct=jnp.asarray(power))
