"""Which health scalar drives a case's stall margins and response time, from the derivatives
of the differentiable closed loop.

A case's figures are functions of its two GTFs' twenty health multipliers (flow and
efficiency of fan, LPC, HPC, HPT and LPT, each engine's own) through two solves:

- the trim at idle: the steady start moves with the health. Its derivative comes from the
  implicit function theorem, as one Newton correction taken at the solved start with the
  Jacobian held constant (z* − J⁻¹ r(z*, m): the value is the root's, the derivative
  −J⁻¹ ∂r/∂m);
- the flight: every step's flow balance differentiated by the implicit function theorem
  (`run_closed_loop(differentiable=True)`), the controller's selections and clips by the
  branch each step took.

Forward mode, one tangent per multiplier carried along the flight (twenty tangents; a
reverse pass per figure would store the whole trajectory's intermediates).

What is differentiated:

- t95 is the first sample at or above 95 % of rated thrust: a step function of the inputs,
  whose derivative is zero almost everywhere. Its derivative here is that of the crossing
  time of the thrust interpolated linearly between the two samples around the crossing
  (the implicit function theorem at the crossing: dt95/dm = −(∂F/∂m)/(dF/dt)). The rated
  thrust is the all-new system's and does not move with the case's health.
- the minimum stall margins: the derivative of the margin at the sample (and engine) of the
  minimum (Danskin's theorem; exact except where two minima tie).

The per-case derivatives are averaged over the cases and chain-ruled to the study's
independent inputs (`FleetSamples.regression_inputs`: a multiplier is 1 + wear·(worn − 1)
+ scatter, so ∂/∂scatter = ∂/∂m and ∂/∂wear = Σ ∂/∂m·(worn − 1)), and standardized as the
regression is (times the input's standard deviation, over the figure's). The two answer
different questions: the mean gradient is the average local slope, the regression the
association over the sampled ranges (it sees the nonlinearity, a limiter taking control
on part of the cases, and the noise of few samples); where both agree, the ranking of
the drivers is not an artefact of either.
"""

from __future__ import annotations

from functools import partial

import jax
import jax.numpy as jnp
import numpy as np

from turboelectric.control.closed_loop import DT, RECORDED_COLUMN, TAILFAN_RECORDED_COLUMN, Profile, run_closed_loop
from turboelectric.control.closed_loop_runs import steady_loop_state
from turboelectric.control.closed_loop_trims import nfc_demand, trim_batch, trim_residual
from turboelectric.control.power_management import PLA_IDLE_DEG, PLA_MAX_DEG
from turboelectric.errors import InputError
from turboelectric.solvers.kept import kept
from turboelectric.studies.montecarlo_fleet import BLOCK, N_STEPS, Nominal, stand_ins
from turboelectric.studies.montecarlo_inputs import COMPONENTS, ENGINES, SCALARS, FleetSamples, wear_slope
from turboelectric.studies.montecarlo_summary import GradientSensitivity, SensitivityFigures, Unavailable
from turboelectric.studies.takeoff import STEP_TIME_S
from turboelectric.systems.parameters import GTFHealth, HealthSets, TurbomachineHealth

__all__ = ["GRADIENT_FIGURES", "GRADIENT_LANES", "MULTIPLIERS", "CaseGradients", "case_gradients",
           "mean_sensitivities"]

GRADIENT_FIGURES = ("t95_s", "SM_LPC_min_pct", "SM_HPC_min_pct")
# the multipliers a case's figures are differentiated by, in the tangents' order
MULTIPLIERS = tuple(f"{e}_{s}" for e in ENGINES for s in SCALARS)
# cases differentiated side by side in one program (each carries twenty tangents)
GRADIENT_LANES = 4


def _health_pair(m) -> tuple[GTFHealth, GTFHealth]:
    k = len(SCALARS)
    at = {s: j for j, s in enumerate(SCALARS)}
    return tuple(GTFHealth(**{c: TurbomachineHealth(flow=m[e * k + at[f"{c}_flow"]], eff=m[e * k + at[f"{c}_eff"]])
                              for c in COMPONENTS}) for e in range(len(ENGINES)))


def _figures(system, ctrl, z_trim, alt, dT, nfc_idle, Fn_rated, m):
    """The case's GRADIENT_FIGURES at multipliers m (module notes); traceable, the trim's
    solved unknowns z_trim taken as the root."""
    h1, h2 = _health_pair(m)
    fn = trim_residual(system, ctrl, alt, 0.0, dT, nfc_idle, h1, h2)
    z0 = jax.lax.stop_gradient(z_trim)
    J = jax.lax.stop_gradient(jax.jacfwd(lambda z: fn(z)[0])(z0))
    z = z0 - jnp.linalg.solve(J, fn(z0)[0])
    _, (used, s, o) = fn(z)
    state0 = steady_loop_state(used, s, z, o)
    t = DT * jnp.arange(N_STEPS)
    full = lambda v: jnp.full(N_STEPS, v)  # noqa: E731
    profile = Profile(pla_deg=jnp.where(t >= STEP_TIME_S, PLA_MAX_DEG, PLA_IDLE_DEG), alt_m=full(alt),
                      mach=full(0.0), dT_isa=full(dT), pla_offset_gtf_deg=full(0.0),
                      pla_offset_tailfan_deg=full(0.0), connected=jnp.ones((N_STEPS, 2)))
    res = run_closed_loop(system, ctrl, state0, used, profile, batch_axis="case", differentiable=True)
    g, tf = res.records["gtf"], res.records["tailfan"]
    col = RECORDED_COLUMN
    total = g[:, 0, col["Fn"]] + g[:, 1, col["Fn"]] + tf[:, TAILFAN_RECORDED_COLUMN["Fn"]]
    after = t >= STEP_TIME_S
    target = 0.95 * Fn_rated
    hit = after & (jax.lax.stop_gradient(total) >= target)
    k = jnp.maximum(jnp.argmax(hit), 1)
    # the crossing of the thrust interpolated between the samples around it
    t95 = t[k - 1] + DT * (target - total[k - 1]) / (total[k] - total[k - 1]) - STEP_TIME_S
    t95 = jnp.where(jnp.any(hit), t95, jnp.nan)
    sm = lambda name: jnp.min(jnp.where(after[:, None], g[:, :, col[name]], jnp.inf))  # noqa: E731
    converged = jnp.all(res.records["converged"])
    out = jnp.stack([t95, sm("SM_LPC"), sm("SM_HPC")])
    return jnp.where(converged, out, jnp.nan)


def _value_and_jacobian(system, ctrl, z_trim, alt, dT, nfc_idle, Fn_rated, m):
    f = partial(_figures, system, ctrl, z_trim, alt, dT, nfc_idle, Fn_rated)
    basis = jnp.eye(m.shape[0])
    y, dy = jax.vmap(lambda v: jax.jvp(f, (m,), (v,)), out_axes=(None, 1))(basis)
    return y, dy


# XLA's default optimization: at kept.SHORT_RUN's lower level, which compiles faster, every
# derivative of this program came out NaN (cause not found; the notes of issue 21 say so)
_gradients = kept(jax.jit(jax.vmap(_value_and_jacobian, in_axes=(None, None, 0, 0, 0, 0, 0, 0), axis_name="case")))


class CaseGradients:
    """Per case: `cases` (their numbers), `figures` (cases, GRADIENT_FIGURES) as the
    differentiated program computes them (t95 interpolated at the crossing), and
    `jacobian` (cases, GRADIENT_FIGURES, MULTIPLIERS): each figure's derivative by each
    multiplier [figure's unit per unit multiplier]. NaN rows: a case whose trim or flight
    did not converge, or (t95) that never reached 95 % of rated."""

    def __init__(self, cases, figures, jacobian):
        self.cases, self.figures, self.jacobian = np.asarray(cases), np.asarray(figures), np.asarray(jacobian)


def case_gradients(system, ctrl, nominal: Nominal, samples: FleetSamples, cases, Fn_rated_N,
                   multipliers=None) -> CaseGradients:
    """The derivatives (module notes) of the cases numbered `cases` of `samples`, whose rated
    thrust is Fn_rated_N (one per case, the fleet's column); multipliers: (len(cases), 20)
    to differentiate at instead of the drawn ones (a finite-difference check moves them),
    in MULTIPLIERS order. Flown GRADIENT_LANES side by side (the last lanes padded)."""
    cases = np.asarray(cases, int)
    if cases.ndim != 1 or cases.size == 0 or cases.min() < 0 or cases.max() >= samples.n:
        raise InputError(f"cases to differentiate must be case numbers in 0..{samples.n - 1}, got {cases.tolist()}")
    Fn = np.asarray(Fn_rated_N, float)
    if Fn.shape != cases.shape:
        raise InputError(f"Fn_rated_N has shape {Fn.shape}; one per case ({cases.size}) is needed")
    # padded to whole fleet blocks: the trims then run in the fleet's own program (one per
    # batch size), and the flights in whole programs of GRADIENT_LANES (BLOCK is a multiple)
    pad = -cases.size % BLOCK
    idx = np.concatenate([np.arange(cases.size), np.full(pad, cases.size - 1)])
    chosen = samples.take(cases[idx])
    alt, dT = chosen.elevation_m, chosen.dT_isa_K
    if multipliers is None:
        m = np.column_stack([chosen.multiplier(e, s, system.health) for e in range(len(ENGINES)) for s in SCALARS])
    else:
        m = np.asarray(multipliers, float)
        if m.shape != (cases.size, len(MULTIPLIERS)):
            raise InputError(f"multipliers has shape {m.shape}; ({cases.size}, {len(MULTIPLIERS)}) is needed")
        m = m[idx]
    z, nfc, trimmed = [], [], []
    for lo in range(0, idx.size, BLOCK):
        sl = slice(lo, lo + BLOCK)
        h1, h2 = _health_pair(m[sl].T)
        zeros = np.zeros(BLOCK)
        start = trim_batch(system, ctrl, nominal.z_idle, alt_m=alt[sl], mach=zeros, dT_isa=dT[sl],
                           pla_deg=np.full(BLOCK, PLA_IDLE_DEG), health1=h1, health2=h2)
        z.append(np.asarray(start.z))
        trimmed.append(np.asarray(start.converged))
        nfc.append(np.asarray(nfc_demand(ctrl, jnp.full(BLOCK, PLA_IDLE_DEG), jnp.asarray(alt[sl], float),
                                         jnp.asarray(zeros))))
    z, nfc, trimmed = np.concatenate(z), np.concatenate(nfc), np.concatenate(trimmed)
    flown = stand_ins(trimmed)  # a failed trim's lane flies a converged case (its row is NaN)
    figures, jac = [], []
    for lo in range(0, idx.size, GRADIENT_LANES):
        lanes = flown[lo:lo + GRADIENT_LANES]
        y, dy = _gradients(system, ctrl, jnp.asarray(z[lanes]), jnp.asarray(alt[lanes], float),
                           jnp.asarray(dT[lanes], float), jnp.asarray(nfc[lanes]), jnp.asarray(Fn[idx][lanes]),
                           jnp.asarray(m[lanes]))
        figures.append(np.asarray(y))
        jac.append(np.asarray(dy))
    y, dy = np.concatenate(figures)[:cases.size], np.concatenate(jac)[:cases.size]
    bad = ~trimmed[:cases.size]
    y[bad], dy[bad] = np.nan, np.nan
    dy[~np.isfinite(y)] = np.nan
    return CaseGradients(cases, y, dy)


def mean_sensitivities(grads: CaseGradients, samples: FleetSamples, fleet_figures: dict,
                       sets: HealthSets = HealthSets()) -> SensitivityFigures:
    """Per figure: the mean derivative over the differentiated cases by each independent
    input of `FleetSamples.regression_inputs` that health moves (wear and scatter; the day
    and field are not differentiated), chain-ruled from the multipliers (module notes),
    and standardized with the fleet's spreads (`fleet_figures`: the figure's column over
    every case, NaN where it failed) as the regression's coefficients are; `sets`: the
    system's healths, which the wear moves the multipliers between."""
    inputs = samples.regression_inputs()
    slope = {s: wear_slope(s, sets) for s in SCALARS}
    out = {}
    for i, figure in enumerate(GRADIENT_FIGURES):
        d = grads.jacobian[:, i, :]
        ok = np.all(np.isfinite(d), axis=1)
        # the spreads over the cases the regression fits: those with the figure finite
        keep = np.isfinite(np.asarray(fleet_figures[figure], float))
        y = np.asarray(fleet_figures[figure], float)[keep]
        if not ok.any() or y.size < 2 or np.std(y) == 0.0:
            out[figure] = Unavailable(error=f"{int(ok.sum())} differentiated cases with finite derivatives, {y.size} "
                                            "fleet cases with a finite figure: no standardized slope")
            continue
        mean = d[ok].mean(axis=0)
        by_input = {}
        for e, name in enumerate(ENGINES):
            block = mean[e * len(SCALARS):(e + 1) * len(SCALARS)]
            by_input[f"wear_{name}"] = float(sum(block[j] * slope[s] for j, s in enumerate(SCALARS)))
            by_input |= {f"{name}_{s}_scatter": float(block[j]) for j, s in enumerate(SCALARS)}
        standardized = {k: v * float(np.std(inputs[k][keep])) / float(np.std(y)) for k, v in by_input.items()}
        ranked = dict(sorted(standardized.items(), key=lambda kv: -abs(kv[1])))
        out[figure] = GradientSensitivity(
            method="mean derivative of the differentiable loop (forward mode, implicit function theorem)",
            cases=int(ok.sum()), cases_left_out=int((~ok).sum()), mean_derivative=by_input, coefficients=ranked)
    return SensitivityFigures(**out)
