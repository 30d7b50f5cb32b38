"""Envelope study (paper §V.A, Fig. 10 and 11): a 10 % PLA step at every one of the 726
operating points, on the piecewise linear model with the designed FADEC.

At each point the GTF starts in equilibrium at the point's power (its PLA is the lever
position whose Nfc command is the point's Nfc) — or at the altitude idle, where the point
lies below it: the closed loop never commands less (`control.power_management`), so no
step starts where the engine cannot idle — and the lever steps by +10 % of its value,
capped at 80°. The 66 points already at 80° have no room up; they step down by the same
10 % instead (*assumed*: the paper does not say what its capped points do), so every point
has a response.

The plant is the PWLM itself, not one linear model per point: at each instant the model is
interpolated at the current corrected fan speed (and the point's altitude and Mach), so a
step that crosses power settings runs through the models it crosses (Lawrence & Rugh
scheduling, the paper's ref. 16). The FADEC is the one of the closed loop
(`control.fadec.fadec_step`: the PI, every limiter, the lags and the sample time); VBV,
VAFN and extraction follow their schedules on the sensed Nfc. The plant is advanced by
forward Euler at dt/3 inside each 0.015 s sample (the fastest spool pole is far inside
its stability bound there).

Reported per point: rise time (10 % to 90 % of the Nfc change, interpolated between
samples; inf if the response never reaches 90 %), the minimum HPC and LPC stall margins
of the response, its overshoot, and whether a limiter took control. The tail fan's rise
times are those of its designed linear loops (`gain_design`, one per tail-fan node).
A sample of points is rerun on the nonlinear closed-loop STARC-ABL to show how far the
PWLM is from it.
"""

from __future__ import annotations

import csv
import dataclasses
from dataclasses import dataclass

import jax
import jax.numpy as jnp
import numpy as np

from turboelectric.control import fadec
from turboelectric.control.accel_schedule import scheduled_limits
from turboelectric.control.closed_loop import (
    DT,
    RECORDED_COLUMN,
    ControllerDesign,
    air_data_delta,
    constant_profile,
    scheduled_loop_gains,
    simulate_cases,
)
from turboelectric.control.power_management import PLA_IDLE_DEG, PLA_MAX_DEG, gtf_nfc_command, gtf_nfc_demand
from turboelectric.control.schedules import schedule_at
from turboelectric.errors import ConvergenceError
from turboelectric.report.figures import new_figure, save, subplots
from turboelectric.report.html import write_report
from turboelectric.report.writer import atomic_folder, write_json
from turboelectric.solvers.pwlm import interpolate
from turboelectric.studies.runner import study_setup
from turboelectric.studies.summary_types import EnvelopePaper, EnvelopeSummary, LimiterUse, RiseTimes, TailfanRiseTimes
from turboelectric.systems.envelope import envelope_points
from turboelectric.systems.gtf_dynamics import LINEAR_OUTPUTS
from turboelectric.units import FT

STEP_FRACTION = 0.10
DURATION_S = 15.0
SUBSTEPS = 3
_Y = {k: i for i, k in enumerate(LINEAR_OUTPUTS)}


def point_pla(ctrl: ControllerDesign, alt_m, mach, nfc_pct):
    """The lever angle [deg] whose GTF command is nfc_pct at (alt, Mach): the power
    management's linear map inverted. Traceable."""
    idle = gtf_nfc_command(ctrl.power, PLA_IDLE_DEG, alt_m, mach)
    top = gtf_nfc_command(ctrl.power, PLA_MAX_DEG, alt_m, mach)
    return PLA_IDLE_DEG + (nfc_pct - idle) / (top - idle) * (PLA_MAX_DEG - PLA_IDLE_DEG)


def stepped_pla(pla0):
    """The step's target: +STEP_FRACTION of the PLA, capped at 80°; from 80° itself, down
    by the same fraction (module notes)."""
    up = jnp.minimum(pla0 * (1.0 + STEP_FRACTION), PLA_MAX_DEG)
    return jnp.where(pla0 >= PLA_MAX_DEG - 1e-9, pla0 / (1.0 + STEP_FRACTION), up)


def _sensed(y, s):
    return fadec.GTFSensed(Nfc_pct=y[_Y["Nfc_pct"]], N_L=s[0], N_H=s[1], Ps3=y[_Y["Ps3"]], EGT=y[_Y["EGT"]])


def pwlm_step_response(ctrl: ControllerDesign, limits: fadec.GTFLimits, alt_m, mach, nfc0_pct, pla1_deg,
                       n_samples: int, dt: float = DT, *, hold_model: bool = False):
    """One point's response on the PWLM: (Nfc, SM_HPC, SM_LPC, active) per sample, each
    (n_samples,), and the Nfc command. Traceable; vmap it over points. hold_model keeps
    the starting point's linear model throughout instead of scheduling it on Nfc (the
    single-model loop the gains were designed on; a check)."""
    lm0 = interpolate(ctrl.pwlm, alt_m, mach, nfc0_pct)
    delta = air_data_delta(alt_m, mach)
    nfc_cmd = gtf_nfc_demand(ctrl.power, pla1_deg, alt_m, mach)
    h = dt / SUBSTEPS

    def plant(s, u, nfc):
        lm = lm0 if hold_model else interpolate(ctrl.pwlm, alt_m, mach, nfc)
        ds = lm.A @ (s - lm.s_eq) + lm.B @ (u - lm.u_eq)
        y = lm.y_eq + lm.C @ (s - lm.s_eq) + lm.D @ (u - lm.u_eq)
        return ds, y

    def sample(carry, _):
        s, y, fs = carry
        gains = scheduled_loop_gains(ctrl, alt_m, mach, fs.sensed.Nfc_pct)
        lim = scheduled_limits(ctrl.accel, limits, alt_m, mach, 0.0, fs.sensed.N_H)
        fs, Wf, active, _ = fadec.fadec_step(fs, _sensed(y, s), nfc_cmd, gains, lim, delta, dt=dt,
                                             tau_sensor=ctrl.tau_sensor, tau_fuel=ctrl.tau_fuel,
                                             omega_accel=ctrl.omega_accel)
        sc = schedule_at(ctrl.schedules, alt_m, mach, fs.sensed.Nfc_pct)
        u = jnp.stack([Wf, sc.VBV, sc.VAFN, sc.P_LP_ext_W])

        def sub(c, _):
            s, y = c
            ds, _ = plant(s, u, y[_Y["Nfc_pct"]])
            s = s + h * ds
            return (s, plant(s, u, y[_Y["Nfc_pct"]])[1]), None

        (s, y), _ = jax.lax.scan(sub, (s, y), None, length=SUBSTEPS)
        return (s, y, fs), jnp.stack([y[_Y["Nfc_pct"]], y[_Y["SM_HPC"]], y[_Y["SM_LPC"]], active.astype(float)])

    fs0 = fadec.fadec_init(lm0.u_eq[0], _sensed(lm0.y_eq, lm0.s_eq))
    _, rec = jax.lax.scan(sample, (lm0.s_eq, lm0.y_eq, fs0), None, length=n_samples)
    return rec[:, 0], rec[:, 1], rec[:, 2], rec[:, 3].astype(int), nfc_cmd


def rise_time(t, y, y0, y1):
    """10–90 % rise time [s] of y from y0 towards y1 (either direction), crossings
    interpolated between samples; inf if 90 % is never reached. numpy, per response."""
    t, y = np.asarray(t), np.asarray(y)
    frac = (y - y0) / (y1 - y0)

    def first(level):
        k = np.nonzero(frac >= level)[0]
        if k.size == 0:
            return np.inf
        k = int(k[0])
        if k == 0:
            return float(t[0])
        return float(t[k - 1] + (level - frac[k - 1]) / (frac[k] - frac[k - 1]) * (t[k] - t[k - 1]))

    t90 = first(0.9)
    return t90 - first(0.1) if np.isfinite(t90) else np.inf


@dataclass(frozen=True)
class EnvelopeResponse:
    """Per point (726,), envelope order: alt_m, mach, nfc_point_pct the point's power
    setting, nfc0_pct where the step starts (the altitude idle where the point lies below
    it: `control.power_management`), pla0_deg, pla1_deg,
    nfc_cmd_pct; rise_time_s; SM_HPC_start_pct (steady, before the step), SM_HPC_min_pct,
    SM_LPC_min_pct; overshoot_pct (of the change); limiter_active (a limit regulator took
    control at some sample); and t [s] with the Nfc responses and the regulator in control
    (726, n) (indices into control.fadec.ACTIVE)."""

    alt_m: np.ndarray
    mach: np.ndarray
    nfc_point_pct: np.ndarray
    nfc0_pct: np.ndarray
    pla0_deg: np.ndarray
    pla1_deg: np.ndarray
    nfc_cmd_pct: np.ndarray
    rise_time_s: np.ndarray
    SM_HPC_start_pct: np.ndarray
    SM_HPC_min_pct: np.ndarray
    SM_LPC_min_pct: np.ndarray
    overshoot_pct: np.ndarray
    limiter_active: np.ndarray
    t: np.ndarray
    nfc: np.ndarray
    active: np.ndarray


def envelope_response(ctrl: ControllerDesign, duration_s: float = DURATION_S, dt: float = DT) -> EnvelopeResponse:
    """The 10 % PLA step at all 726 points on the PWLM (module notes), batched."""
    pts = envelope_points()
    alt, mach, nfc_point = (jnp.asarray(pts[k]) for k in ("alt_m", "mach", "nfc_pct"))
    # the closed loop never runs below the altitude idle: a point below it starts there
    idle = jax.vmap(lambda a, m: gtf_nfc_demand(ctrl.power, PLA_IDLE_DEG, a, m))(alt, mach)
    nfc0 = jnp.maximum(nfc_point, idle)
    pla0 = jax.vmap(lambda a, m, n: point_pla(ctrl, a, m, n))(alt, mach, nfc0)
    pla1 = stepped_pla(pla0)
    limits = jax.tree_util.tree_map(lambda v: v[0], ctrl.gtf_limits)
    n = int(round(duration_s / dt))
    run = jax.jit(jax.vmap(lambda c, a, m, q, p: pwlm_step_response(c, limits, a, m, q, p, n, dt),
                           in_axes=(None, 0, 0, 0, 0)))
    nfc, sm_hpc, sm_lpc, active, cmd = (np.asarray(v) for v in run(ctrl, alt, mach, nfc0, pla1))
    t = dt * np.arange(1, n + 1)
    nfc0_np, cmd_np = np.asarray(nfc0), np.asarray(cmd)
    rise = np.array([rise_time(t, nfc[i], nfc0_np[i], cmd_np[i]) for i in range(nfc.shape[0])])
    change = cmd_np - nfc0_np
    over = np.max((nfc - cmd_np[:, None]) * np.sign(change)[:, None], axis=1) / np.abs(change) * 100.0
    bad = ~np.isfinite(nfc).all(axis=1)
    if bad.any():
        i = int(np.argmax(bad))
        raise ConvergenceError(f"PWLM step response not finite at point {i} (alt {pts['alt_m'][i]:.0f} m, Mach "
                               f"{pts['mach'][i]:.2f}, Nfc {pts['nfc_pct'][i]:.0f} %)")
    return EnvelopeResponse(alt_m=pts["alt_m"], mach=pts["mach"], nfc_point_pct=pts["nfc_pct"], nfc0_pct=nfc0_np,
                            pla0_deg=np.asarray(pla0),
                            pla1_deg=np.asarray(pla1), nfc_cmd_pct=cmd_np, rise_time_s=rise,
                            SM_HPC_start_pct=sm_hpc[:, 0], SM_HPC_min_pct=np.min(sm_hpc, axis=1),
                            SM_LPC_min_pct=np.min(sm_lpc, axis=1), overshoot_pct=np.maximum(over, 0.0),
                            limiter_active=np.any(active != 0, axis=1), t=t, nfc=nfc, active=active)


def summarize(resp: EnvelopeResponse, tailfan_rise_s, nonlinear: list[dict] | None = None) -> EnvelopeSummary:
    """The study's summary of the PWLM responses `resp`, the tail fan's designed rise times
    and, where run, the nonlinear reruns' table."""
    r = resp.rise_time_s
    finite = r[np.isfinite(r)]
    tf = np.asarray(tailfan_rise_s).reshape(-1)
    return EnvelopeSummary(
        points=int(r.size),
        rise_time_s=RiseTimes(median=float(np.median(r)), p95=float(np.percentile(r, 95)), max=float(np.max(r)),
                              min=float(np.min(finite)) if finite.size else float("inf")),
        count_rise_over_3s=int(np.sum(r > 3.0)),
        count_rise_over_5s=int(np.sum(r > 5.0)),
        count_SM_HPC_below_10pct=int(np.sum(resp.SM_HPC_min_pct < 10.0)),
        count_SM_HPC_below_10pct_at_start=int(np.sum(resp.SM_HPC_start_pct < 10.0)),
        count_never_rising=int(np.sum(~np.isfinite(r))),
        count_started_at_altitude_idle=int(np.sum(resp.nfc0_pct > resp.nfc_point_pct + 1e-9)),
        SM_HPC_min_pct=float(np.min(resp.SM_HPC_min_pct)),
        SM_LPC_min_pct=float(np.min(resp.SM_LPC_min_pct)),
        overshoot_max_pct=float(np.max(resp.overshoot_pct)),
        count_limiter_active=int(np.sum(resp.limiter_active)),
        limiters={name: LimiterUse(points=int(np.sum(np.any(resp.active == k, axis=1))),
                                   share_of_samples=float(np.mean(resp.active == k)))
                  for k, name in enumerate(fadec.ACTIVE) if k > 0 and np.any(resp.active == k)},
        tailfan_rise_time_s=TailfanRiseTimes(median=float(np.median(tf)), p95=float(np.percentile(tf, 95)),
                                             max=float(np.max(tf)), nodes=int(tf.size)),
        paper=EnvelopePaper(rise_time="most <= 3 s, all <= 5 s, longest at high altitude",
                            count_SM_HPC_below_10pct="about 5 of 726", tailfan="shorter than the GTFs'"),
        nonlinear_comparison=nonlinear)


# Points rerun on the nonlinear closed loop: sea level, mid altitude and cruise, at low,
# mid and high power (envelope indices are found by nearest match).
NONLINEAR_SAMPLE = ((0.0, 0.0, 70.0), (0.0, 0.0, 88.0), (4572.0, 0.5, 72.0), (7620.0, 0.65, 84.0),
                    (10668.0, 0.78, 76.0), (10668.0, 0.78, 92.0))


def _nearest_point(resp: EnvelopeResponse, alt_m, mach, nfc_pct):
    d = (np.abs(resp.alt_m - alt_m) / 1000.0 + np.abs(resp.mach - mach) * 10.0 + np.abs(resp.nfc0_pct - nfc_pct))
    return int(np.argmin(d))


def nonlinear_comparison(system, ctrl: ControllerDesign, resp: EnvelopeResponse, sample=NONLINEAR_SAMPLE,
                         step_time_s: float = 1.0, duration_s: float = 10.0, say=lambda s: None) -> list[dict]:
    """The same step on the nonlinear closed-loop STARC-ABL (both GTFs new) at a few points:
    rise time and minimum HPC SM of GTF1 beside the PWLM's, the points flown side by side
    in the package's one compiled closed loop (control.closed_loop.run_cases)."""
    col = RECORDED_COLUMN
    n = int(round(duration_s / DT))
    t = DT * np.arange(n)
    after = t >= step_time_s
    picked = [_nearest_point(resp, alt, mach, nfc) for alt, mach, nfc in sample]
    profiles = []
    for i in picked:
        p = constant_profile(n, alt_m=float(resp.alt_m[i]), mach=float(resp.mach[i]), pla_deg=float(resp.pla0_deg[i]))
        profiles.append(dataclasses.replace(p, pla_deg=jnp.where(jnp.asarray(t) >= step_time_s, float(resp.pla1_deg[i]),
                                                                 float(resp.pla0_deg[i]))))
    say(f"nonlinear steps at {len(picked)} points, side by side")
    flown = simulate_cases(system, ctrl, profiles, [system.health.pair("new")] * len(picked))
    rows = []
    for i, res in zip(picked, flown, strict=True):
        g = np.asarray(res.records["gtf"])[:, 0]
        nfc_nl = g[:, col["Nfc_pct"]]
        rt = rise_time(t[after] - step_time_s, nfc_nl[after], nfc_nl[0], float(resp.nfc_cmd_pct[i]))
        rows.append({"alt_m": float(resp.alt_m[i]), "mach": float(resp.mach[i]), "Nfc_start_pct": float(resp.nfc0_pct[i]),
                     "PLA_start_deg": float(resp.pla0_deg[i]), "PLA_end_deg": float(resp.pla1_deg[i]),
                     "rise_time_pwlm_s": float(resp.rise_time_s[i]), "rise_time_nonlinear_s": rt,
                     "SM_HPC_min_pwlm_pct": float(resp.SM_HPC_min_pct[i]),
                     "SM_HPC_min_nonlinear_pct": float(g[after, col["SM_HPC"]].min())})
    return rows


def _figures(folder, resp: EnvelopeResponse, tailfan_rise_s):
    names = []
    r = resp.rise_time_s
    finite = np.isfinite(r)
    fig, ax = subplots(figsize=(6.4, 4.2))
    ax.hist(r[finite], bins=30, color="tab:blue", alpha=0.8, label="GTF (PWLM + FADEC)")
    ax.hist(tailfan_rise_s[np.isfinite(tailfan_rise_s)], bins=30, color="tab:orange", alpha=0.6,
            label="tail fan (designed linear loops)")
    for x in (3.0, 5.0):
        ax.axvline(x, color="0.3", ls=":", lw=1)
    ax.set_xlabel("rise time 10–90 % [s]")
    ax.set_ylabel("operating points")
    ax.set_title(f"10 % PLA step at {r.size} points (Fig. 10a); never rising: {int((~finite).sum())}")
    ax.legend(fontsize=8)
    fig.tight_layout()
    save(fig, folder / "envelope_rise_time_hist.png")
    names.append("envelope_rise_time_hist.png")
    fig = new_figure(figsize=(7.0, 5.2))
    ax = fig.add_subplot(projection="3d")
    sc = ax.scatter(resp.mach[finite], resp.alt_m[finite] / FT / 1000.0, resp.nfc0_pct[finite], c=r[finite],
                    cmap="viridis", s=10)
    ax.set_xlabel("Mach [-]")
    ax.set_ylabel("altitude [kft]")
    ax.set_zlabel("Nfc [%]")
    fig.colorbar(sc, ax=ax, label="rise time [s]", shrink=0.7)
    ax.set_title("rise time over the envelope (Fig. 10b)")
    fig.tight_layout()
    save(fig, folder / "envelope_rise_time_3d.png")
    names.append("envelope_rise_time_3d.png")
    fig, ax = subplots(figsize=(6.4, 4.2))
    ax.hist(resp.SM_HPC_min_pct, bins=40, color="tab:green")
    ax.axvline(10.0, color="tab:red", ls=":", lw=1, label="10 %")
    ax.set_xlabel("minimum HPC stall margin in the response [%]")
    ax.set_ylabel("operating points")
    ax.set_title(f"minimum HPC SM (Fig. 11): {int(np.sum(resp.SM_HPC_min_pct < 10.0))} below 10 %")
    ax.legend(fontsize=8)
    fig.tight_layout()
    save(fig, folder / "envelope_SM_HPC_hist.png")
    names.append("envelope_SM_HPC_hist.png")
    return names


def run_envelope_study(out, *, system=None, ctrl=None, nonlinear=True, progress=None,
                       force: bool = False) -> EnvelopeSummary:
    """The study into `out` (atomically): figures, per-point CSV, summary.json, index.html."""
    run = study_setup(out, system=system, ctrl=ctrl, progress=progress, force=force)
    out, system, ctrl, say = run.out, run.system, run.ctrl, run.say
    say("10 % PLA steps at 726 points on the PWLM")
    resp = envelope_response(ctrl)
    tf_rise = np.asarray(ctrl.tailfan_gains.gains.rise_time_s).reshape(-1)
    summary = summarize(resp, tf_rise, nonlinear_comparison(system, ctrl, resp, say=say) if nonlinear else None)
    with atomic_folder(out, force=force) as tmp:
        figs = _figures(tmp, resp, tf_rise)
        fields = {"alt_m": "alt_m", "mach": "mach", "Nfc_start_pct": "nfc0_pct", "PLA_start_deg": "pla0_deg",
                  "PLA_end_deg": "pla1_deg", "Nfc_cmd_pct": "nfc_cmd_pct", "rise_time_s": "rise_time_s",
                  "SM_HPC_min_pct": "SM_HPC_min_pct", "SM_LPC_min_pct": "SM_LPC_min_pct",
                  "overshoot_pct": "overshoot_pct", "limiter_active": "limiter_active"}
        with open(tmp / "envelope_steps.csv", "w", newline="") as f:
            w = csv.writer(f)
            w.writerow(list(fields))
            for i in range(resp.rise_time_s.size):
                w.writerow([getattr(resp, k)[i] for k in fields.values()])
        r = summary.rise_time_s
        rows = [{"finding": "rise time median / p95 / max [s]", "ours": f"{r.median:.2f} / {r.p95:.2f} / {r.max:.2f}",
                 "paper": "most <= 3 s, all <= 5 s"},
                {"finding": "points rising in more than 3 s / 5 s", "ours":
                 f"{summary.count_rise_over_3s} / {summary.count_rise_over_5s}", "paper": "few / 0"},
                {"finding": "points with minimum HPC SM below 10 %", "ours":
                 f"{summary.count_SM_HPC_below_10pct} ({summary.count_SM_HPC_below_10pct_at_start} already "
                 "below in steady state)", "paper": "about 5"},
                {"finding": "tail-fan rise time median [s]", "ours": f"{summary.tailfan_rise_time_s.median:.2f}",
                 "paper": "shorter than the GTFs'"}]
        text = (f"{summary.count_never_rising} points never reach 90 % of their step: they start at idle at "
                "40,000 ft, where the steady EGT of the model is above the EGT limit, so the EGT regulator cuts fuel "
                "from the first sample, and there the EGT rises as fuel falls (its steady gain from fuel is "
                "negative at high altitude and low power). Most of the points below 10 % HPC stall margin are below "
                "it before the step (the steady envelope's high-altitude idle); the step itself costs little margin. "
                "The PWLM is scheduled on the current Nfc, so a response runs through the models it crosses; the "
                "nonlinear reruns show how close that is to the full model.")
        sections = [{"title": "10 % PLA step at every envelope point (paper Fig. 10, 11)", "text": text,
                     "figures": figs, "tables": [rows] + ([summary.nonlinear_comparison] if nonlinear else [])}]
        write_report(tmp, "Envelope study: PWLM step responses", sections)
        write_json(tmp / "summary.json", summary)
    return summary
