"""The split between the packs and the generators over the takeoff, optimized by gradient
through the differentiable closed loop (issue 22, item 3; the method of studies.tune).

What moves: the EMS's ramp factors (control.ems: the generators' share rises at
ramp_W_per_s times a factor scheduled on each GTF's sensed corrected fan speed, knots
RAMP_NFC_PCT from idle to takeoff), so the split is a law of the engine's state that flies
any transient, not a time history fitted to one. A lower factor at a speed leaves more of
the tail fan's rise to the packs while the GTF passes that speed.

Objective, summed over the new and the end-of-life pair on the FAA takeoff: the tuning's
(studies.tune.objective_terms: the thrust shortfall integral after the lever's step, a
smooth surrogate of t95, and the penalties on every stall margin below the system's design
floor (10 % embedded; `STARCDesign.design_options`) and every limit
above its maximum) plus PACK_WEIGHT_S_PER_KWH (*assumed*) times the energy through both
packs, so that the packs give only where it buys thrust. The battery's limits are the
rule's own (control.ems.pack_limits: converter rating, cells' current, SOC fade): a split
cannot ask a pack for more than it may give, so the optimum holds them by construction,
and the flown figures report what the packs did. L-BFGS-B on the factors' logarithms
within SPLIT_RANGE.

What it can show: the best ramp schedule of this rule for this objective on this model,
and what it buys against the rule as designed (all factors one). What it cannot: a rule of
another form (a predictive one, say), the objective's weights' own choice, the mission.
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np
from scipy.optimize import minimize

from turboelectric.control.closed_loop import trim
from turboelectric.control.ems import RAMP_NFC_PCT
from turboelectric.errors import ConvergenceError, InputError, NonFiniteError
from turboelectric.studies.hybrid_summary import DirectionCheck, HybridSummary, SplitEvaluation, SplitRecord
from turboelectric.studies.takeoff import STEP_TIME_S, rated_thrust, takeoff_profile
from turboelectric.studies.tune import (
    PACK_WEIGHT_S_PER_KWH,
    TUNING_NAMES,
    make_objective,
    parameter_names,
    summed_over_cases,
)

__all__ = ["SPLIT_RANGE", "SPLIT_CASES", "SPLIT_ITERATIONS", "check_iterations", "split_objective",
           "optimize_split", "with_split", "split_section"]

SPLIT_RANGE = (0.05, 20.0)  # each ramp factor's range [-]: from nearly all to none of the rise on the packs
SPLIT_CASES = ("new", "eol")
SPLIT_ITERATIONS = 25  # L-BFGS-B iterations: each costs a differentiable takeoff pair or a few
FAILED_OBJECTIVE_FACTOR = 10.0  # a failed takeoff's objective, on the start's
_N_TUNING = len(TUNING_NAMES)  # the tuning factors lead the objective's parameters; held at one


def check_iterations(iterations) -> None:
    """InputError unless `iterations` is a whole number of L-BFGS-B iterations, 1 or more."""
    if isinstance(iterations, bool) or not isinstance(iterations, int) or iterations < 1:
        raise InputError(f"split_iterations = {iterations!r}: the split's optimization needs a whole number of "
                         "iterations, 1 or more")


def with_split(ctrl, ramp_factor):
    """The controller with its EMS's ramp factors set."""
    return dataclasses.replace(ctrl, ems=dataclasses.replace(ctrl.ems, ramp_factor=np.asarray(ramp_factor, float)))


def split_objective(system, ctrl, profile, rated_total_N, step_time_s=STEP_TIME_S,
                    pack_weight=PACK_WEIGHT_S_PER_KWH):
    """value_and_grad(z, state0, base) of one case's objective (module notes) in all of
    `tune.parameter_names(ctrl)`'s logarithms (the tuning factors lead), jitted."""
    if ctrl.ems is None:
        raise InputError("the split between packs and generators needs packs on the buses (ControllerDesign.ems)")
    return make_objective(system, ctrl, profile, rated_total_N, step_time_s, pack_weight=pack_weight)


def _with_tuning_held(s):
    """The objective's parameters with the tuning factors held at one and the ramp
    factors' logarithms s."""
    return np.concatenate([np.zeros(_N_TUNING), s])


def _direction_check(value_and_grad, trims, z, g, h=1e-3) -> DirectionCheck:
    """The gradient along its own direction against a central difference of the objective
    there (two evaluations a case, one compiled program); a zero gradient has no direction
    to check (rel_err None, zero_gradient True)."""
    if not np.any(g):
        return DirectionCheck(slope=0.0, central_difference=None, rel_err=None, h=h, zero_gradient=True)
    d = g / float(np.linalg.norm(g))
    J = lambda s: summed_over_cases(value_and_grad, trims, _with_tuning_held(s))[0]  # noqa: E731
    fd = (J(z + h * d) - J(z - h * d)) / (2 * h)
    slope = float(np.dot(g, d))
    return DirectionCheck(slope=slope, central_difference=fd, rel_err=abs(slope - fd) / max(abs(fd), 1e-12), h=h,
                          zero_gradient=False)


def optimize_split(system, ctrl, *, iterations: int = SPLIT_ITERATIONS, profile=None, step_time_s=STEP_TIME_S,
                   cases=SPLIT_CASES, rated=None, pack_weight=PACK_WEIGHT_S_PER_KWH, objective=None,
                   say=lambda s: None):
    """The ramp factors (module notes) that minimize the objective from those of ctrl.ems
    on `profile` (default the FAA takeoff, its lever moved at step_time_s [s]); returns
    (ramp_factor (len(RAMP_NFC_PCT),), record: the objective at the start and at the best
    point with their parts, the history, the gradient's check along its direction at the
    start, wall times). The start is kept where the optimizer finds nothing lower; a point
    whose takeoff did not converge is never the result.
    objective: `split_objective` of these arguments already compiled (it is built here
    when not given)."""
    if ctrl.ems is None:
        raise InputError("the split between packs and generators needs packs on the buses (ControllerDesign.ems)")
    check_iterations(iterations)
    start = np.asarray(ctrl.ems.ramp_factor, dtype=float)
    lo, hi = SPLIT_RANGE
    if not np.all((start >= lo) & (start <= hi)):
        raise InputError(f"the EMS's ramp_factor {start.tolist()!r} lies outside the split's range {lo:g}..{hi:g}")
    profile = takeoff_profile() if profile is None else profile
    rated = rated_thrust(system, ctrl) if rated is None else rated
    value_and_grad = (split_objective(system, ctrl, profile, rated[2], step_time_s, pack_weight)
                      if objective is None else objective)
    trims = [trim(system, ctrl, profile, system.health.pair(k))[:2] for k in cases]
    names = parameter_names(ctrl)[_N_TUNING:]
    history, seen = [], {}

    def fun(s):
        key = tuple(np.asarray(s, dtype=float))
        if key in seen:  # L-BFGS-B asks for its start again
            return seen[key]
        total, grad, parts, failed = summed_over_cases(value_and_grad, trims, _with_tuning_held(s))
        grad = grad[_N_TUNING:]
        if failed:
            # a takeoff that stopped carries no figures: far above any flown point, flat, so
            # that the line search steps back
            total, grad = FAILED_OBJECTIVE_FACTOR * (history[0]["objective"] if history else 1.0), np.zeros(len(s))
        elif not np.isfinite(total) or not np.all(np.isfinite(grad)):
            raise NonFiniteError(f"the split's objective is not finite at ramp factors {(start * np.exp(s)).tolist()}")
        history.append({"ramp_factor": (start * np.exp(s)).tolist(), "objective": total, "shortfall_s": parts[0],
                        "penalty": parts[1], "pack_throughput_kWh": parts[2], "failed": failed,
                        "gradient": grad.tolist()})
        say(f"split: evaluation {len(history)}, objective {total:.4f} (shortfall {parts[0]:.4f} s, "
            f"packs {parts[2]:.3f} kWh)" + (", a takeoff did not converge" if failed else ""))
        seen[key] = (total, grad)
        return total, grad

    t0 = time.perf_counter()
    say("split: compiling the differentiable takeoff with packs (minutes)")
    s0 = np.zeros(len(names))
    _, g0 = fun(s0)
    if history[0]["failed"]:
        raise ConvergenceError("the takeoff with packs does not converge under the EMS as given: the split has "
                               "nothing to optimize from")
    compile_s = time.perf_counter() - t0
    check = _direction_check(value_and_grad, trims, s0, g0)
    bounds = [(np.log(lo / f), np.log(hi / f)) for f in start]
    res = minimize(fun, s0, jac=True, method="L-BFGS-B", bounds=bounds, options={"maxiter": iterations})
    best = min((h for h in history if not h["failed"]), key=lambda h: h["objective"])
    evaluated = tuple(SplitEvaluation(**{**h, "ramp_factor": tuple(h["ramp_factor"]), "gradient": tuple(h["gradient"])})
                      for h in history)
    return np.asarray(best["ramp_factor"]), SplitRecord(
        knots_Nfc_pct=tuple(RAMP_NFC_PCT), names=tuple(names), cases=tuple(cases), pack_weight_s_per_kWh=pack_weight,
        start=evaluated[0], optimized=evaluated[history.index(best)], iterations=int(res.nit),
        evaluations=len(history), optimizer_message=str(res.message), gradient_check=check,
        compile_and_first_s=compile_s, wall_s=time.perf_counter() - t0, history=evaluated)


def split_section(s: HybridSummary) -> dict:
    """The optimized split's page section of the hybrid study (its summary `s`): what
    moved, what the objective and the flown takeoffs say against the rule as designed."""
    r, rule, opt = s.split, s.takeoff.with_battery, s.takeoff.optimized_split
    a, b = r.start, r.optimized
    pulled = ("" if r.backtracks == 0 else
              " The rule as designed is kept: no pull-back of the optimum held the stall-margin floor flown."
              if r.kept_rule else
              f" Flown, the optimum's margins fell below {r.SM_floor_flown_pct:.1f} %: its factors' logarithms "
              f"were halved {r.backtracks} time(s), to {', '.join(f'{f:.2f}' for f in r.ramp_factor)}.")
    text = (f"The ramp factors at Nfc {', '.join(f'{k:g}' for k in r.knots_Nfc_pct)} % went from "
            f"{', '.join(f'{f:.2f}' for f in a.ramp_factor)} to {', '.join(f'{f:.2f}' for f in b.ramp_factor)} "
            f"({r.evaluations} evaluations of the objective and its gradient, {r.wall_s:.0f} s): objective "
            f"{a.objective:.4f} → {b.objective:.4f}, thrust shortfall {a.shortfall_s:.4f} → "
            f"{b.shortfall_s:.4f} s, packs' throughput {a.pack_throughput_kWh:.3f} → "
            f"{b.pack_throughput_kWh:.3f} kWh. Flown in the compiled loop, worst case: t95 {rule.t95_s:.3f} → "
            f"{opt.t95_s:.3f} s, lowest LPC SM {rule.SM_LPC_min_pct:.1f} → {opt.SM_LPC_min_pct:.1f} %. "
            + ("The gradient is zero at the start." if r.gradient_check.zero_gradient else
               f"The gradient along its own direction against a central difference: relative error "
               f"{r.gradient_check.rel_err:.1e}.") + pulled)
    rows = [{"Nfc [%]": k, "ramp factor as designed": f0, "optimum": f1, "flown": f2}
            for k, f0, f1, f2 in zip(r.knots_Nfc_pct, a.ramp_factor, b.ramp_factor, r.ramp_factor, strict=True)]
    return {"title": "The split between packs and generators, optimized by gradient",
            "text": [__doc__.split("\n\n")[2], text], "tables": [rows]}
