"""Gradient tuning of the controller through the differentiable closed loop (issue 18).

What is tuned: the three factors of `control.tuning` (the acceleration schedule's scale and
the PI gains' scaling), on the FAA takeoff (sea-level static, PLA 51° → 80° at 1 s, 10 s),
flown by the new and the end-of-life engine pair, both at once in one objective.

Objective (smooth, so that its gradient means something): the thrust shortfall integral

    J = Σ_cases ∫_{t ≥ 1 s} max(0, 0.95 − Fn_total/Fn_rated) dt            [s]
        + w · Σ_cases ∫ Σ_margins max(0, 10 % − SM)² dt                     (penalty)
        + w · Σ_cases ∫ Σ_limits max(0, y/y_max − 1)² dt

With packs on the buses (studies.hybrid_split) the same objective adds the energy through
them, weighted by PACK_WEIGHT_S_PER_KWH, and z moves the EMS's ramp factors too
(`parameter_names`).

The first term is a surrogate of t95 (for a monotone rise from idle it is t95 times the
mean shortfall before it, and it falls whenever the rise gets faster); the margins are the
LPC, HPC and fan of both GTFs and the tail fan; the limits N_L, N_H, Ps3, EGT. The gradient
is jax.grad of the whole run: every step's solve differentiates by the implicit function
theorem (`solvers.chord.chord_solve_implicit`), the controller's logic (min/max selection,
clips) by its branches. The optimizer is scipy's L-BFGS-B on the factors' logarithms, inside
`control.tuning.FACTOR_RANGE`.

After tuning, both controllers (designed and tuned) fly the takeoff in the package's
compiled closed loop (`simulate_cases`, no derivatives) and t95 is measured as the
takeoff study measures it; the tuned gains' loops are rebuilt at all 726 PWLM nodes in
python-control for their margins (GM ≥ 6 dB, PM ≥ 60° is the requirement).

A check of the gradient itself rides along: at the designed controller, the derivative of
J along each factor is compared with a central difference of J (`gradient_check`).
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
from scipy.optimize import minimize

from turboelectric.control.closed_loop import (
    DT,
    RECORDED_COLUMN,
    TAILFAN_RECORDED_COLUMN,
    run_closed_loop,
    simulate_cases,
    trim,
)
from turboelectric.control.controller_tables import save_tables, system_fingerprint
from turboelectric.control.ems import RAMP_NFC_PCT
from turboelectric.control.gain_design import loop_report
from turboelectric.control.limits import SM_FLOOR_PCT
from turboelectric.control.tuning import FACTOR_RANGE, Tuning, tuned, write_controller_file
from turboelectric.errors import InputError, NonFiniteError
from turboelectric.report.html import write_report
from turboelectric.report.summary import Record, optional
from turboelectric.report.writer import atomic_folder, write_json
from turboelectric.studies.runner import study_setup
from turboelectric.studies.takeoff import EGT_RAISE, STEP_TIME_S, rated_args, rated_thrust, summarize, takeoff_profile
from turboelectric.studies.takeoff_metrics import T95

TUNED_CASES = ("new", "eol")
PENALTY_WEIGHT = 10.0
GM_MIN_DB, PM_MIN_DEG = 6.0, 60.0
LIMITED = ("N_L", "N_H", "Ps3", "EGT")
TUNING_NAMES = ("accel_scale", "Kp_scale", "Ki_scale")
# *Assumed*: with packs on the buses (control.ems) a kWh through them (either way, at
# their terminals) costs as much as 0.1 s of full thrust shortfall, so the optimized split
# (studies.hybrid_split) spends the packs' energy only where it buys thrust.
PACK_WEIGHT_S_PER_KWH = 0.1
_COL = RECORDED_COLUMN
_TF_SM, _TF_FN = TAILFAN_RECORDED_COLUMN["SM_fan"], TAILFAN_RECORDED_COLUMN["Fn"]


def _factors(z) -> Tuning:
    return Tuning(accel_scale=jnp.exp(z[0]), Kp_scale=jnp.exp(z[1]), Ki_scale=jnp.exp(z[2]))


def parameter_names(ctrl) -> tuple[str, ...]:
    """What the objective's z moves, in its order: the three tuning factors' logarithms,
    and with packs (ctrl.ems) the logarithms of the EMS's ramp factors at each knot."""
    packs = () if ctrl.ems is None else tuple(f"ramp_factor_{k:g}pct" for k in RAMP_NFC_PCT)
    return TUNING_NAMES + packs


def parameterized(ctrl, z):
    """The controller z (`parameter_names`) makes of ctrl. Traceable."""
    n = len(TUNING_NAMES)
    c = tuned(ctrl, _factors(z[:n]))
    if ctrl.ems is None:
        return c
    ems = dataclasses.replace(c.ems, ramp_factor=jnp.asarray(c.ems.ramp_factor) * jnp.exp(z[n:]))
    return dataclasses.replace(c, ems=ems)


def pack_throughput_kWh(records, dt=DT):
    """The energy through both packs' terminals over a run, either way [kWh]. Traceable."""
    return jnp.sum(jnp.abs(records["battery"].P_pack)) * dt / 3.6e6


def objective_terms(records, rated_total_N, limits, step_time_s=STEP_TIME_S, dt=DT, SM_floor_pct=SM_FLOOR_PCT):
    """(shortfall [s], penalty) of one run's records (module notes), the margins' penalty
    below SM_floor_pct [%] (a system's: `STARCDesign.design_options.SM_floor_pct`). Traceable."""
    gtf, tf = records["gtf"], records["tailfan"]
    total = gtf[:, 0, _COL["Fn"]] + gtf[:, 1, _COL["Fn"]] + tf[:, _TF_FN]
    t = dt * jnp.arange(total.shape[0])
    after = (t >= step_time_s).astype(float)
    shortfall = jnp.sum(after * jnp.maximum(0.0, 0.95 - total / rated_total_N)) * dt
    margins = jnp.concatenate([gtf[:, :, _COL[k]] for k in ("SM_LPC", "SM_HPC", "SM_fan")] + [tf[:, [_TF_SM]]], axis=1)
    penalty = jnp.sum(after[:, None] * jnp.maximum(0.0, SM_floor_pct - margins) ** 2) * dt
    for name in LIMITED:
        ratio = gtf[:, :, _COL[name]] / getattr(limits, f"{name}_max")[None, :]
        penalty = penalty + jnp.sum(jnp.maximum(0.0, ratio - 1.0) ** 2) * 100.0 * dt
    return shortfall, penalty


def make_objective(system, ctrl, profile, rated_total_N, step_time_s=STEP_TIME_S,
                   pack_weight=PACK_WEIGHT_S_PER_KWH):
    """J_case(z, state0, base) -> (J, (shortfall, penalty, pack throughput [kWh], whether a
    step's flow balance failed)) for one case, z the logarithms of `parameter_names(ctrl)`, the lever moved at step_time_s [s];
    with packs J adds pack_weight [s/kWh] times their throughput. Jitted with its gradient
    (one program serves every case: the trim enters as an argument)."""
    limits, floor = ctrl.gtf_limits, system.design_options.SM_floor_pct

    def J(z, state0, base):
        res = run_closed_loop(system, parameterized(ctrl, z), state0, base, profile, differentiable=True)
        shortfall, penalty = objective_terms(res.records, rated_total_N, limits, step_time_s, SM_floor_pct=floor)
        if ctrl.ems is None:
            return shortfall + PENALTY_WEIGHT * penalty, (shortfall, penalty, jnp.zeros(()), res.failed)
        throughput = pack_throughput_kWh(res.records)
        return (shortfall + PENALTY_WEIGHT * penalty + pack_weight * throughput,
                (shortfall, penalty, throughput, res.failed))

    return jax.jit(jax.value_and_grad(J, has_aux=True))


def summed_over_cases(value_and_grad, trims, z):
    """The objective (`make_objective`) at z summed over the cases' trims: (J, its gradient,
    its parts (shortfall, penalty, pack throughput), whether any case's run failed)."""
    total, grad, parts, failed = 0.0, 0.0, np.zeros(3), False
    for tr in trims:
        # z as the optimizers hand it (a JAX array): one compiled program for every caller
        (J, aux), g = value_and_grad(jnp.asarray(z), *tr)
        total += float(J)
        grad = grad + np.asarray(g)
        parts += np.asarray([float(a) for a in aux[:3]])
        failed |= bool(aux[3])
    return total, grad, parts, failed


def gradient_check(value_and_grad, trims, z, h=1e-3, names=None):
    """Each component of the gradient at z beside the central difference of J with step h
    (in the factors' logarithms): [{factor, grad, central_difference, rel_err}], the
    factors named by `names` (the tuning's three when not given). The differences take J
    from the same compiled program as the gradient (one compilation)."""
    J = lambda z: summed_over_cases(value_and_grad, trims, z)[0]  # noqa: E731
    g = summed_over_cases(value_and_grad, trims, z)[1]
    rows = []
    for k, f in enumerate(TUNING_NAMES if names is None else names):
        e = np.zeros_like(z)
        e[k] = h
        fd = (J(z + e) - J(z - e)) / (2 * h)
        rows.append({"factor": f, "grad": float(g[k]), "central_difference": fd,
                     "rel_err": abs(float(g[k]) - fd) / max(abs(fd), 1e-12)})
    return rows


def loop_margins(ctrl, tuning: Tuning):
    """(min GM [dB], min PM [deg]) of the set-point loops at all PWLM nodes with the
    tuning's gains (python-control, `gain_design.loop_report`)."""
    g = ctrl.gtf_gains
    table = dataclasses.replace(g, Kp=np.asarray(g.Kp) * float(tuning.Kp_scale),
                                Ki=np.asarray(g.Ki) * float(tuning.Ki_scale))
    rep = loop_report(table, ctrl.pwlm)
    return float(np.min(rep.gm_db)), float(np.min(rep.pm_deg))


def _flown(system, ctrl, rated, tuning: Tuning):
    """The takeoff of both tuned cases in the compiled loop: summary per case."""
    c = tuned(ctrl, tuning)
    res = simulate_cases(system, c, [takeoff_profile()] * len(TUNED_CASES), [system.health.pair(k) for k in TUNED_CASES])
    return {k: summarize(r, *rated_args(rated), limits=c.gtf_limits) for k, r in zip(TUNED_CASES, res, strict=True)}


@dataclass(frozen=True)
class Factors(Record):
    """The tuning's three factors on the designed controller [-]."""

    accel_scale: float
    Kp_scale: float
    Ki_scale: float


@dataclass(frozen=True)
class FlownController(Record):
    """A controller flown through both tuned takeoffs: the mean and worst t95, the lowest
    margins, the peak use of any limit, the regulators that took control, its loops' least
    margins over the PWLM nodes and its factors; the objective where it was evaluated, and
    whether every constraint holds (`constraints_met`) once checked."""

    t95_s: float
    t95_by_case_s: dict[str, T95]
    t95_s_max: float
    SM_LPC_min_pct: float
    SM_HPC_min_pct: float
    SM_fan_min_pct: float
    limit_use_max_pct: float
    limits_active: tuple[str, ...]
    GM_dB_min: float
    PM_deg_min: float
    factors: Factors
    objective: float | None = optional()
    constraints_met: bool | None = optional()


@dataclass(frozen=True)
class TuneSummary(Record):
    """The tuning: both controllers flown, the backtracks the margins asked for, and the
    optimizer's record (`history`: each evaluation; `gradient_check`: each factor's
    gradient beside central differences, a table)."""

    designed: FlownController
    tuned: FlownController
    backtracks: int
    cases: tuple[str, ...]
    egt_raise: float
    iterations: int
    evaluations: int
    optimizer_message: str
    compile_and_first_s: float
    wall_s: float
    history: list[dict]
    gradient_check: list[dict]


def _record(flown, margins, tuning: Tuning, J=None) -> FlownController:
    worst = lambda q: min(v for s in flown.values() for v in getattr(s, q).values())  # noqa: E731
    return FlownController(
        t95_s=float(np.mean([s.t95_s.total for s in flown.values()])),
        t95_by_case_s={k: s.t95_s for k, s in flown.items()},
        t95_s_max=max(v for s in flown.values() for v in s.t95_s.values()),
        SM_LPC_min_pct=worst("SM_LPC_min_pct"), SM_HPC_min_pct=worst("SM_HPC_min_pct"),
        SM_fan_min_pct=worst("SM_fan_min_pct"),
        limit_use_max_pct=max(v for s in flown.values() for use in s.limit_use_pct.values() for v in use.values()),
        limits_active=tuple(sorted({sp.regulator for s in flown.values() for g in s.limits_active.values()
                                    for sp in g})),
        GM_dB_min=margins[0], PM_deg_min=margins[1],
        factors=Factors(**{f: float(getattr(tuning, f)) for f in ("accel_scale", "Kp_scale", "Ki_scale")}),
        objective=J)


def constraints_met(record: FlownController, SM_floor_pct=SM_FLOOR_PCT) -> bool:
    """Every margin and limit of a flown controller's record within its bound, the stall
    margins at SM_floor_pct [%] (a system's design floor)."""
    return bool(min(record.SM_LPC_min_pct, record.SM_HPC_min_pct, record.SM_fan_min_pct) >= SM_floor_pct
                and record.limit_use_max_pct <= 100.5 and record.GM_dB_min >= GM_MIN_DB
                and record.PM_deg_min >= PM_MIN_DEG)


def tune(system, ctrl, *, iterations: int = 8, rated=None, say=lambda s: None):
    """Tune the factors (module notes); rated: `takeoff.rated_thrust` of this controller
    when the caller has it. Returns (Tuning, record of the optimization)."""
    if ctrl.ems is not None:
        raise InputError("the tuning moves the controller's three factors on the STARC-ABL without packs; "
                         "a controller with packs (ControllerDesign.ems) has its split optimized by "
                         "studies.hybrid_split")
    profile = takeoff_profile()
    rated = rated_thrust(system, ctrl) if rated is None else rated
    trims = [trim(system, ctrl, profile, system.health.pair(k))[:2] for k in TUNED_CASES]
    value_and_grad = make_objective(system, ctrl, profile, rated[2])
    history = []

    def fun(z):
        total, grad, parts, _ = summed_over_cases(value_and_grad, trims, z)
        if not np.isfinite(total) or not np.all(np.isfinite(grad)):
            raise NonFiniteError(f"the tuning objective is not finite at factors {np.exp(z).tolist()}")
        history.append({"factors": np.exp(z).tolist(), "objective": total, "shortfall_s": float(parts[0]),
                        "penalty": float(parts[1])})
        say(f"tuning: evaluation {len(history)}, objective {total:.4f} (shortfall {parts[0]:.4f} s)")
        return total, grad

    t0 = time.perf_counter()
    z0 = np.zeros(3)
    say("tuning: compiling the differentiable takeoff (minutes)")
    fun(z0)
    compile_s = time.perf_counter() - t0
    check = gradient_check(value_and_grad, trims, z0)
    bounds = [tuple(np.log(FACTOR_RANGE))] * 3
    res = minimize(fun, z0, jac=True, method="L-BFGS-B", bounds=bounds, options={"maxiter": iterations})
    z = res.x if res.fun <= history[0]["objective"] else z0
    return _factors(jnp.asarray(z)), {"iterations": int(res.nit), "evaluations": len(history),
                                      "optimizer_message": str(res.message), "compile_and_first_s": compile_s,
                                      "wall_s": time.perf_counter() - t0, "history": history,
                                      "gradient_check": check}


def run_tune(out: Path, *, system=None, ctrl=None, iterations: int = 8, egt_raise: float = EGT_RAISE,
             progress=None, force: bool = False) -> TuneSummary:
    """Tune, fly both controllers, write summary.json, controller.toml with its tables
    controller.npz (the tuned controller, for `--controller`) and a page into `out`
    (atomically)."""
    run = study_setup(out, system=system, ctrl=ctrl, egt_raise=egt_raise, progress=progress, force=force)
    out, system, ctrl, say = run.out, run.system, run.ctrl, run.say
    rated = rated_thrust(system, ctrl)
    tuning, record = tune(system, ctrl, iterations=iterations, rated=rated, say=say)
    say("flying the designed and the tuned controller")
    designed = Tuning()
    base = _record(_flown(system, ctrl, rated, designed), loop_margins(ctrl, designed), designed,
                   record["history"][0]["objective"])
    # The optimizer sees the takeoff only; the linear margins at the 726 design points (and
    # the flown margins, which the penalty only approximates) are checked here. Where they
    # fail, the factors are pulled back toward the designed ones, halving their logarithms.
    z = np.log([float(tuning.accel_scale), float(tuning.Kp_scale), float(tuning.Ki_scale)])
    for backtracks in range(6):
        candidate = _factors(jnp.asarray(z))
        best = _record(_flown(system, ctrl, rated, candidate), loop_margins(ctrl, candidate), candidate)
        if constraints_met(best, system.design_options.SM_floor_pct):
            tuning = candidate
            break
        z = 0.5 * z
    else:
        tuning, best, backtracks = designed, base, 6
    checked = {k: dataclasses.replace(r, constraints_met=constraints_met(r, system.design_options.SM_floor_pct))
               for k, r in (("designed", base), ("tuned", best))}
    summary = TuneSummary(**checked, backtracks=backtracks, cases=tuple(TUNED_CASES), egt_raise=egt_raise, **record)
    with atomic_folder(out, force=force) as tmp:
        # the designed tables beside the factors, so that --controller flies it without designing again
        fingerprint = system_fingerprint(system)
        save_tables(tmp / "controller.npz", ctrl, fingerprint, egt_raise)
        write_controller_file(tmp / "controller.toml", tuning, egt_raise=egt_raise, tables="controller.npz",
                              system=fingerprint,
                              note="tuned by turboelectric tune on the FAA takeoff (new and end-of-life engines)")
        rows = [{"quantity": q, "designed": getattr(summary.designed, k), "tuned": getattr(summary.tuned, k)}
                for q, k in (("mean t95 of the total thrust, new and end of life [s]", "t95_s"),
                             ("worst t95 [s]", "t95_s_max"), ("min LPC SM [%]", "SM_LPC_min_pct"),
                             ("min HPC SM [%]", "SM_HPC_min_pct"), ("min fan SM [%]", "SM_fan_min_pct"),
                             ("min GM [dB]", "GM_dB_min"), ("min PM [deg]", "PM_deg_min"),
                             ("peak limit use [%]", "limit_use_max_pct"))]
        write_report(tmp, "Controller tuned by gradient through the closed loop", [
            {"title": "Designed and tuned", "text": [__doc__.split("\n\n")[1]],
             "tables": [rows, summary.gradient_check]}])
        write_json(tmp / "summary.json", summary)
    return summary
