"""Batched steady state over the 726-point envelope, in one compiled call.

Each flight condition walks its power settings from maximum down to idle, each point
starting from the previous solution (lax.scan); the 66 flight conditions run side by
side (vmap). The walk keeps every Newton start close to its answer, which is what makes
the low-power points converge from a top-of-climb design guess.
"""

import dataclasses

import jax
import jax.numpy as jnp

from turboelectric.errors import InputError
from turboelectric.solvers.kept import kept
from turboelectric.solvers.steady import SteadyResult, check_converged, initial_guess, solve_point
from turboelectric.systems.envelope import POWER_SETTINGS_NFC_PCT, envelope_points
from turboelectric.systems.gtf import GTFDesign, GTFInputs, check_gtf_inputs, design_inputs_of
from turboelectric.systems.operating import baseline_inputs
from turboelectric.systems.parameters import NEW_ENGINE, GTFHealth


def _walk(design: GTFDesign, inputs: GTFInputs, nfc, x0):
    def step(x, point):
        inp, n = point
        res = solve_point(design, inp, n, x)
        ok = res.newton.status == 0
        return jnp.where(ok, res.newton.x, x), res

    _, results = jax.lax.scan(step, x0, (inputs, nfc))
    return results


@kept
@jax.jit
def _solve_grid(design, inputs, nfc):
    x0 = initial_guess(design, True)
    return jax.vmap(_walk, in_axes=(None, 0, 0, None))(design, inputs, nfc, x0)


def solve_envelope_grid(design: GTFDesign, inputs: GTFInputs, nfc_pct, *, check=True) -> SteadyResult:
    """Solve inputs shaped (flight conditions, power settings) with nfc_pct of the same shape,
    power settings ordered from high to low. Returns results of that shape."""
    res = _solve_grid(design, inputs, jnp.asarray(nfc_pct, float))
    if check:
        flat = jax.tree_util.tree_map(lambda v: v.reshape((-1,) + v.shape[2:]), res)
        check_converged(flat)
    return res


def solve_envelope(design: GTFDesign, health: GTFHealth = NEW_ENGINE, *, VBV=None, P_LP_ext=None, VAFN=None,
                   check=True) -> SteadyResult:
    """All 726 envelope points, flattened to shape (726,), on the baseline operating rules
    unless overridden (control.schedules passes its own):

    VBV       bleed fraction [-] per point, shape (726,) in `envelope_points` order
    P_LP_ext  generator power demand [W] per point, same shape; the baseline cap at
              `LP_extraction_ratio` of the LPT power still applies to it
    VAFN      bypass nozzle area ratio [-] per point, same shape
    """
    pts = envelope_points()
    n_ps = POWER_SETTINGS_NFC_PCT.size
    # the design's own extraction and HP offtake
    inputs = baseline_inputs(pts["alt_m"], pts["mach"], pts["nfc_pct"], health=health, p=design_inputs_of(design))
    overrides = {k: jnp.asarray(v, float) for k, v in (("VBV", VBV), ("P_LP_ext", P_LP_ext), ("VAFN", VAFN)) if v is not None}
    for k, v in overrides.items():
        if v.shape != (pts["nfc_pct"].size,):
            raise InputError(f"{k} override has shape {v.shape}; the envelope needs one value per point, "
                             f"shape ({pts['nfc_pct'].size},) in envelope_points order")
    inputs = dataclasses.replace(inputs, **overrides)
    check_gtf_inputs(inputs, fuel_given=False)
    grid = jax.tree_util.tree_map(lambda v: v.reshape((-1, n_ps) + v.shape[1:]), inputs)
    res = solve_envelope_grid(design, grid, pts["nfc_pct"].reshape(-1, n_ps), check=check)
    return jax.tree_util.tree_map(lambda v: v.reshape((-1,) + v.shape[2:]), res)
