"""Power-split study at cruise (paper §V.C, Fig. 14): how the split of thrust between the
GTFs and the electric tail fan moves the fuel burn.

At each cruise condition the baseline is the scheduled split: both levers at the cruise
PLA (`CRUISE_PLA_DEG`, *assumed*: the paper does not give its cruise lever; 72° commands
about 89 % Nfc at 35,000 ft, Mach 0.78). The tail fan's lever then sweeps from flight idle
to maximum (its Nc command from the power management, the extraction following from the
network), and at each step the GTFs' corrected fan speed is re-trimmed until the total net
thrust equals the baseline's again: one Newton on the whole STARC-ABL steady state with
the GTF Nfc an unknown and the thrust an equation, started from the neighbouring lever's
solution. TSFC = fuel of both GTFs / total net thrust.

Cases: nominal (new engines, Table 2 strings), end of life (both GTFs), and machine
efficiencies 0.98 (generator and motor, the paper's better-machine case). Each case's
optimum is reported against its own baseline and every TSFC against the nominal baseline.
A lever setting that would need the GTFs above their maximum Nfc, or whose steady state
does not converge, is infeasible and left out.

Beyond the paper, `gradient_optimum` finds each optimum with a gradient-based optimizer
(L-BFGS-B on the tail-fan lever, bounded to the lever's travel) through the
differentiable model. The sweep's Newton carries the lever and TSFC as two more unknowns
(equations: lever = its setting, TSFC = the model's), so at its root the exact Jacobian J
of the augmented system G(z; PLA) = 0 gives the derivative by the implicit function
theorem: dz/dPLA = −J⁻¹ ∂G/∂PLA, one linear solve, no finite differences and no second
pass of the model; the sweep and the optimizer share that one compiled solve. The
schedules and the power management interpolate linearly, so the derivative jumps at their
grid nodes; the optimizer is handed the one-sided derivative the interpolation gives, and
stops where the projected gradient vanishes or its step stalls.
"""

from __future__ import annotations

import csv
import dataclasses
from functools import partial

import jax
import jax.numpy as jnp
import numpy as np
from scipy.optimize import minimize

from turboelectric.control.power_management import PLA_IDLE_DEG, PLA_MAX_DEG, gtf_nfc_command, tailfan_nc_command
from turboelectric.control.schedules import scheduled_starc_inputs
from turboelectric.electrical.network import StringParams
from turboelectric.report.figures import save, subplots
from turboelectric.report.html import write_report
from turboelectric.report.writer import atomic_folder, write_json
from turboelectric.solvers.kept import SHORT_RUN
from turboelectric.solvers.newton import NewtonStatus, newton_solve
from turboelectric.solvers.starc_steady import STARCSteadyError, solve_starc_steady, system_residual_and_state
from turboelectric.studies.runner import study_setup
from turboelectric.studies.summary_types_cruise import (
    GradientOptimum,
    PowersplitPaper,
    PowersplitSummary,
    SplitAtCondition,
    SweepOptimum,
    SweepPoint,
)
from turboelectric.units import FT, HP

CRUISE_PLA_DEG = 72.0
CRUISE_CONDITIONS = ((35000 * FT, 0.72), (35000 * FT, 0.75), (35000 * FT, 0.78), (35000 * FT, 0.80))
SWEEP_STEP_DEG = 1.0


def case_setups(system):
    """name -> (system, health of both GTFs): the system's own healths; the Table 2 strings
    with both machines at 0.98, at the system's motor rating and bus voltage."""
    s = system.string
    better = dataclasses.replace(system, string=StringParams.starc_abl(
        eff_machine=0.98, P_motor_rated_W=s.motor.P_rated_W, V_nominal=s.bus.V_nominal))
    h = system.health
    return {"nominal": (system, h.new), "end_of_life": (system, h.eol), "machines_0.98": (better, h.new)}


class ScheduledPoint:
    """Solves STARC-ABL steady states at one flight condition on the schedules, warm-started."""

    def __init__(self, system, ctrl, alt_m, mach, health):
        self.system, self.ctrl, self.alt, self.mach, self.health = system, ctrl, alt_m, mach, health
        self.z = None

    def __call__(self, nfc, nc):
        base = _constrained_inputs(self.system, self.ctrl, self.alt, self.mach, self.health, nfc)
        res = solve_starc_steady(self.system, base, gtf_nfc_pct=[float(nfc), float(nfc)], tf_nc_pct=float(nc),
                                 z0=self.z)
        self.z = res.newton.x
        return res


def _record(o, pla_tf, nc, nfc, gtf_pla):
    """One sweep row from a steady state's STARCOutputs."""
    return {"tailfan_PLA_deg": float(pla_tf), "tailfan_Nc_pct": float(nc), "GTF_PLA_deg": float(gtf_pla),
            "GTF_Nfc_pct": float(nfc), "Fn_total_N": float(o.Fn_total), "Wf_total_kg_s": float(o.Wf_total),
            "TSFC_kg_per_N_s": float(o.TSFC), "GTF_P_LP_ext_W": float(o.gtf1.P_LP_ext),
            "GTF_SM_HPC_pct": float(o.gtf1.SM_HPC), "GTF_SM_LPC_pct": float(o.gtf1.SM_LPC), "GTF_T4_K": float(o.gtf1.T4),
            "tailfan_thrust_fraction": float(o.tailfan.Fn / o.Fn_total)}


def sweep(system, ctrl, alt_m, mach, health, *, pla_deg=CRUISE_PLA_DEG, step_deg=SWEEP_STEP_DEG):
    """The baseline record, the thrust-matched sweep (feasible points only) at one
    flight condition, and the baseline's Newton unknowns; the GTF lever of each point is
    the power management's inverse. Each point is one solve of the thrust-constrained
    system (`thrust_matched`), started from its neighbour's solution."""
    point = ScheduledPoint(system, ctrl, alt_m, mach, health)
    nfc0 = float(gtf_nfc_command(ctrl.power, pla_deg, alt_m, mach))
    nc0 = float(tailfan_nc_command(ctrl.power, ctrl.schedules, pla_deg, alt_m, mach))
    base = point(nfc0, nc0)
    baseline = _record(base.outputs, pla_deg, nc0, nfc0, pla_deg)
    idle = float(gtf_nfc_command(ctrl.power, PLA_IDLE_DEG, alt_m, mach))
    top = float(gtf_nfc_command(ctrl.power, PLA_MAX_DEG, alt_m, mach))
    rows = []
    # from the baseline outwards, so each solve starts next to the last one
    levers = np.arange(PLA_IDLE_DEG, PLA_MAX_DEG + 1e-9, step_deg)
    up, down = levers[levers >= pla_deg], levers[levers < pla_deg][::-1]
    for side in (up, down):
        w = jnp.concatenate([base.newton.x, jnp.atleast_1d(nfc0 / 100.0)])
        tsfc = baseline["TSFC_kg_per_N_s"]
        for pla_tf in side:
            found = thrust_matched(system, ctrl, alt_m, mach, health, baseline["Fn_total_N"], w, float(pla_tf), tsfc)
            if found is None:
                break
            w, tsfc, out = found["w"], found["TSFC"], found["outputs"]
            nfc = 100.0 * float(w[-1])
            if nfc > top + 1e-9:
                break  # the GTFs would need more than their maximum
            gtf_pla = PLA_IDLE_DEG + (nfc - idle) / (top - idle) * (PLA_MAX_DEG - PLA_IDLE_DEG)
            nc = float(tailfan_nc_command(ctrl.power, ctrl.schedules, pla_tf, alt_m, mach))
            rows.append(_record(out, pla_tf, nc, nfc, gtf_pla))
    rows.sort(key=lambda r: r["tailfan_PLA_deg"])
    return baseline, rows, base.newton.x


def optimum(baseline, rows):
    """The lowest-TSFC sweep point and what it changes against the baseline."""
    best = min(rows, key=lambda r: r["TSFC_kg_per_N_s"])
    levers = [r["tailfan_PLA_deg"] for r in rows]
    return {"tailfan_PLA_deg": best["tailfan_PLA_deg"], "GTF_PLA_deg": best["GTF_PLA_deg"],
            "tailfan_offset_deg": best["tailfan_PLA_deg"] - baseline["tailfan_PLA_deg"],
            "GTF_offset_deg": best["GTF_PLA_deg"] - baseline["GTF_PLA_deg"],
            "TSFC_change_pct": 100.0 * (best["TSFC_kg_per_N_s"] / baseline["TSFC_kg_per_N_s"] - 1.0),
            "extraction_change_per_string_hp": (best["GTF_P_LP_ext_W"] - baseline["GTF_P_LP_ext_W"]) / HP,
            "interior": bool(min(levers) < best["tailfan_PLA_deg"] < max(levers))}


def _constrained_inputs(system, ctrl, alt_m, mach, health, nfc):
    """Both GTFs at Nfc on the schedules (VBV, VAFN, the tail-fan nozzle, the extraction
    as the network's first guess). Traceable."""
    return scheduled_starc_inputs(ctrl.schedules, alt_m, mach, nfc, health1=health, health2=health,
                                  p=system.gtf.inputs)


def _thrust_constrained(system, ctrl, alt_m, mach, health, Fn_target, w, pla_tf):
    """Residual and outputs of the system at tail-fan lever pla_tf with the GTF Nfc
    (w[-1] × 100 %) an unknown and the total thrust held at Fn_target."""
    nfc = 100.0 * w[-1]
    nc = tailfan_nc_command(ctrl.power, ctrl.schedules, pla_tf, alt_m, mach)
    inputs = _constrained_inputs(system, ctrl, alt_m, mach, health, nfc)
    share = inputs.connected / jnp.sum(inputs.connected)
    z = w[:-1]
    r, (_, _, out) = system_residual_and_state(system, inputs, z, jnp.stack([nfc, nfc]), "nc_pct", nc, share)
    return jnp.concatenate([r, jnp.atleast_1d(out.Fn_total / Fn_target - 1.0)]), out


# The augmented system's extra unknowns, scaled to order one like the rest: the tail-fan
# lever [deg] / 100 and TSFC [kg/(N·s)] / 1e-5.
_LEVER_SCALE = 100.0
_TSFC_SCALE = 1e-5


def _augmented(system, ctrl, alt_m, mach, health, Fn_target, pla_tf, z):
    """The thrust-constrained system with the lever and TSFC as unknowns of their own,
    z = [STARC unknowns, Nfc/100, lever/100, TSFC/1e-5], and the equations lever = pla_tf
    and TSFC = the model's. Solved, its Jacobian gives the TSFC's derivative with respect
    to pla_tf by one linear solve (module notes), so no second pass of the model is needed."""
    w, q, t = z[:-2], z[-2], z[-1]
    r, out = _thrust_constrained(system, ctrl, alt_m, mach, health, Fn_target, w, _LEVER_SCALE * q)
    return jnp.concatenate([r, jnp.stack([q - pla_tf / _LEVER_SCALE, t - out.TSFC / _TSFC_SCALE])]), out


@partial(jax.jit, compiler_options=SHORT_RUN)
def _tsfc_with_gradient(system, ctrl, alt_m, mach, health, Fn_target, w0, pla_tf, tsfc0):
    """(TSFC [kg/(N·s)], dTSFC/dPLA_tailfan [kg/(N·s)/deg], w (STARC unknowns and Nfc/100),
    the Newton result with the STARCOutputs as aux) of the thrust-matched steady state at
    tail-fan lever pla_tf; w0 and tsfc0 the start."""
    z0 = jnp.concatenate([w0, jnp.stack([pla_tf / _LEVER_SCALE, tsfc0 / _TSFC_SCALE])])
    res = newton_solve(lambda z: _augmented(system, ctrl, alt_m, mach, health, Fn_target, pla_tf, z), z0,
                       tol=1e-11, max_iter=60, has_aux=True)
    # G(z; p) = 0 with ∂G/∂p = −e_lever / 100, so dz/dp = J⁻¹ e_lever / 100
    e = jnp.zeros(z0.shape[0]).at[-2].set(1.0 / _LEVER_SCALE)
    dz_dp = jnp.linalg.solve(res.jacobian, e)
    return res.aux.TSFC, _TSFC_SCALE * dz_dp[-1], res.x[:-2], res


def thrust_matched(system, ctrl, alt_m, mach, health, Fn_target, w0, pla_tf, tsfc0):
    """The steady state with the tail fan at lever pla_tf [deg] and the GTF Nfc found so the
    total net thrust is Fn_target [N], from w0 (STARC unknowns, Nfc/100) and tsfc0: {"w",
    "TSFC", "dTSFC_dPLA", "outputs"}, or None when it does not converge."""
    T, g, w, res = _tsfc_with_gradient(system, ctrl, alt_m, mach, health, Fn_target, w0, pla_tf, tsfc0)
    if int(res.status) != NewtonStatus.CONVERGED:
        return None
    return {"w": w, "TSFC": float(T), "dTSFC_dPLA": float(g), "outputs": res.aux}


def gradient_optimum(system, ctrl, alt_m, mach, health, baseline, z_baseline, *, start_deg=None) -> dict:
    """The TSFC-optimal tail-fan lever at one condition by L-BFGS-B on the exact,
    implicit-function-theorem gradient (module notes), thrust held at the baseline's.
    z_baseline: the baseline steady state's Newton unknowns (the first start).
    Returns the optimum's lever, GTF Nfc, TSFC change against the baseline, the gradient
    there [1/deg, relative], iterations and model evaluations."""
    alt_m, mach = float(alt_m), float(mach)
    Fn_target = float(baseline["Fn_total_N"])
    T0 = float(baseline["TSFC_kg_per_N_s"])
    state = {"w": jnp.concatenate([jnp.asarray(z_baseline), jnp.atleast_1d(baseline["GTF_Nfc_pct"] / 100.0)]),
             "TSFC": T0, "evaluations": 0}

    def f(p):
        T, g, w, res = _tsfc_with_gradient(system, ctrl, alt_m, mach, health, Fn_target, state["w"], float(p[0]),
                                           state["TSFC"])
        state["evaluations"] += 1
        if int(res.status) != NewtonStatus.CONVERGED:
            raise STARCSteadyError(f"thrust-constrained steady state at tail-fan PLA {float(p[0]):.3f}° did not "
                                   f"converge (residual {float(res.residual_norm):.3e})")
        state["w"], state["TSFC"] = w, float(T)
        # relative TSFC so the optimizer's tolerances are of order one
        return float(T) / T0, np.array([float(g) / T0])

    x0 = baseline["tailfan_PLA_deg"] if start_deg is None else start_deg
    top = float(gtf_nfc_command(ctrl.power, PLA_MAX_DEG, alt_m, mach))
    r = minimize(f, np.array([x0]), jac=True, method="L-BFGS-B", bounds=[(PLA_IDLE_DEG, PLA_MAX_DEG)],
                 options={"ftol": 1e-12, "gtol": 1e-9, "maxiter": 50})
    T, g, w, _ = _tsfc_with_gradient(system, ctrl, alt_m, mach, health, Fn_target, state["w"], float(r.x[0]),
                                     state["TSFC"])
    nfc = 100.0 * float(w[-1])
    return {"tailfan_PLA_deg": float(r.x[0]), "tailfan_offset_deg": float(r.x[0]) - baseline["tailfan_PLA_deg"],
            "GTF_Nfc_pct": nfc, "TSFC_change_pct": 100.0 * (float(T) / T0 - 1.0),
            "gradient_per_deg": float(g) / T0, "iterations": int(r.nit), "evaluations": state["evaluations"],
            "optimizer_message": str(r.message), "GTF_within_max": bool(nfc <= top + 1e-9)}


def run_sweeps(system, ctrl, conditions=CRUISE_CONDITIONS, cases=None, say=lambda s: None, gradient=True) -> dict:
    """Every case at every condition: {case: {"alt_m, mach": {baseline, rows, optimum,
    baseline_TSFC_vs_nominal_pct, gradient_optimum (when `gradient`)}}}."""
    setups = case_setups(system)
    cases = list(setups) if cases is None else list(cases)
    out = {}
    nominal_tsfc = {}
    for case in ["nominal"] + [c for c in cases if c != "nominal"]:
        sysc, health = setups[case]
        out[case] = {}
        for alt, mach in conditions:
            key = f"{alt / FT:.0f} ft, M {mach:.2f}"
            say(f"power split, {case}, {key}")
            baseline, rows, z = sweep(sysc, ctrl, alt, mach, health)
            if case == "nominal":
                nominal_tsfc[key] = baseline["TSFC_kg_per_N_s"]
            entry = {"alt_m": alt, "mach": mach, "baseline": baseline, "baseline_z": np.asarray(z), "rows": rows,
                     "optimum": optimum(baseline, rows),
                     "baseline_TSFC_vs_nominal_pct": 100.0 * (baseline["TSFC_kg_per_N_s"] / nominal_tsfc[key] - 1.0)}
            if gradient:
                say(f"power split, {case}, {key}: gradient optimum")
                g = gradient_optimum(sysc, ctrl, alt, mach, health, baseline, z)
                g["offset_vs_sweep_deg"] = g["tailfan_PLA_deg"] - entry["optimum"]["tailfan_PLA_deg"]
                entry["gradient_optimum"] = g
            out[case][key] = entry
    return {c: out[c] for c in cases}


def _figures(folder, results):
    names = []
    fig, axes = subplots(1, 2, figsize=(11.0, 4.2))
    for case, by_cond in results.items():
        for key, e in by_cond.items():
            if not key.endswith(("0.75", "0.80")):
                continue
            x = [r["tailfan_PLA_deg"] - e["baseline"]["tailfan_PLA_deg"] for r in e["rows"]]
            y = [100.0 * (r["TSFC_kg_per_N_s"] / e["baseline"]["TSFC_kg_per_N_s"] - 1.0) for r in e["rows"]]
            ax = axes[0] if key.endswith("0.75") else axes[1]
            ax.plot(x, y, marker=".", label=case)
    for ax, m in zip(axes, ("0.75", "0.80"), strict=True):
        ax.axhline(0.0, color="0.5", lw=0.8)
        ax.set_xlabel("tail-fan PLA − baseline [deg]")
        ax.set_ylabel("TSFC change from the case's baseline [%]")
        ax.set_title(f"35,000 ft, M {m}, thrust held (Fig. 14a)")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.tight_layout()
    save(fig, folder / "powersplit_tsfc.png")
    names.append("powersplit_tsfc.png")
    nominal = results.get("nominal", {})
    key = next((k for k in nominal if k.endswith("0.80")), None)
    if key is not None:
        e = nominal[key]
        x = [r["tailfan_PLA_deg"] - e["baseline"]["tailfan_PLA_deg"] for r in e["rows"]]
        fig, axes = subplots(2, 2, figsize=(10.0, 6.4), sharex=True)
        for ax, (k, label) in zip(axes.flat, (("GTF_SM_HPC_pct", "HPC SM [%]"), ("GTF_SM_LPC_pct", "LPC SM [%]"),
                                              ("GTF_T4_K", "T4 [K]"), ("tailfan_thrust_fraction", "tail-fan thrust share [-]")),
                                  strict=True):
            ax.plot(x, [r[k] for r in e["rows"]], marker=".")
            ax.set_ylabel(label)
            ax.grid(alpha=0.3)
        for ax in axes[1]:
            ax.set_xlabel("tail-fan PLA − baseline [deg]")
        fig.suptitle(f"nominal, {key}: margins, T4 and thrust share along the sweep (Fig. 14b)")
        fig.tight_layout()
        save(fig, folder / "powersplit_margins.png")
        names.append("powersplit_margins.png")
    return names


def run_powersplit(out, *, system=None, ctrl=None, conditions=CRUISE_CONDITIONS, cases=None, progress=None,
                   force: bool = False) -> PowersplitSummary:
    """The study into `out` (atomically): figures, the sweeps as CSV, summary.json, index.html."""
    run = study_setup(out, system=system, ctrl=ctrl, progress=progress, force=force)
    out, system, ctrl, say = run.out, run.system, run.ctrl, run.say
    results = run_sweeps(system, ctrl, conditions, cases, say=say)
    summary = PowersplitSummary(
        cruise_pla_deg=CRUISE_PLA_DEG, sweep_step_deg=SWEEP_STEP_DEG,
        cases={c: {k: SplitAtCondition(optimum=SweepOptimum(**e["optimum"]),
                                       baseline_TSFC_vs_nominal_pct=e["baseline_TSFC_vs_nominal_pct"],
                                       baseline=SweepPoint(**e["baseline"]), feasible_points=len(e["rows"]),
                                       gradient_optimum=(GradientOptimum(**e["gradient_optimum"])
                                                         if "gradient_optimum" in e else None))
                   for k, e in by.items()} for c, by in results.items()},
        paper=PowersplitPaper(optimum="about -0.5 % TSFC with about 200 hp less per string",
                              machines_098="about 2 % better", end_of_life="about 5 % worse"))
    with atomic_folder(out, force=force) as tmp:
        figs = _figures(tmp, results)
        with open(tmp / "powersplit_sweeps.csv", "w", newline="") as f:
            w = None
            for case, by in results.items():
                for key, e in by.items():
                    for r in e["rows"]:
                        row = {"case": case, "condition": key, **r}
                        if w is None:
                            w = csv.DictWriter(f, fieldnames=list(row))
                            w.writeheader()
                        w.writerow(row)
        table = [{"case": c, "condition": k, "optimum tail-fan offset [deg]": v.optimum.tailfan_offset_deg,
                  "TSFC change at optimum [%]": v.optimum.TSFC_change_pct,
                  "extraction change per string [hp]": v.optimum.extraction_change_per_string_hp,
                  "baseline TSFC vs nominal [%]": v.baseline_TSFC_vs_nominal_pct,
                  "gradient optimum tail-fan offset [deg]": g.tailfan_offset_deg if (g := v.gradient_optimum) else None,
                  "gradient optimum TSFC change [%]": g.TSFC_change_pct if g else None}
                 for c, by in summary.cases.items() for k, v in by.items()]
        write_report(tmp, "Power split at cruise (paper Fig. 14)", [
            {"title": "Thrust-matched sweep of the tail-fan lever",
             "text": "Where ours can differ from the paper's Fig. 14, and why. The baseline is our schedule (the "
                     "extraction schedule fitted to our cycle and the assumed cruise lever of 72°), not the NPSS "
                     "design schedule the paper starts from, so how far the baseline sits from the optimum (the "
                     "TSFC gained there and the extraction given up) is a property of our schedules; the sweep "
                     "moves in whole degrees of tail-fan lever, the gradient optimum between them. The end-of-life "
                     "penalty follows from our assumed health scalars, which the paper does not publish. The better "
                     "machines change only the strings' losses (0.98 for generator and motor instead of 0.96), so "
                     "the gain is the fuel of the power no longer lost on its way to the tail fan.",
             "figures": figs, "tables": [table]}])
        write_json(tmp / "summary.json", summary)
    return summary
