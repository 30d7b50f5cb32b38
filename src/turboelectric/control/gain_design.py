"""Design of the scheduled PI gains of the paper's Fig. 8 set-point loop, for the GTF
(Nfc error [%] → fuel flow Wf [kg/s]) and the tail fan (Nc error [%] → total motor torque
[N·m]), at every node of the piecewise linear model.

The loop of one node (LoopSpec holds every number):

    Nfc_cmd →(+)→ PI → delay → actuator lag → plant (PWLM Wf → Nfc_pct) → Nfc
              (−)↑                                                        │
                 └──────────────────── sensor lag ────────────────────────┘

The delay is the discrete controller's: a zero-order hold (dt/2) plus one sample of
computation (the FADEC acts on the previous sample's measurement), 1.5·dt in all, as a
Padé approximant.

Design rule, the same at every node:
1. The plant is the node's linear model from the input to the controlled speed,
   G(s) = C[y] (sI − A)⁻¹ B[:, u] + D[y, u]; its poles are the spool (or shaft) modes.
2. The PI zero Ki/Kp sits on the slowest plant pole. The cancellation leaves a loop that
   falls as an integrator (−20 dB/decade, phase near −90°) through its crossover, so the
   closed loop is first-order-like and does not overshoot: the paper's "critically
   damped" response.
3. Kp puts the loop gain at 0 dB at the target crossover ωc.
4. If GM, PM, closed-loop stability or the step overshoot miss their requirement (with a
   small guard) at that ωc, ωc is lowered by bisection on log ωc until all of them hold.

Why the crossover is not 6 Hz: the paper's "bandwidth of the fuel pump actuator of 6 Hz"
is the actuator's, modelled here as its lag. A 6 Hz (38 rad/s) loop crossover is out of
reach of any phase margin: besides the integrator's 90°, the delay, actuator and sensor
take 49° + 45° + 37° there. The loop crossover is chosen from the response the paper
reports instead (LoopSpec.wc_target).

Margins are read from the loop's frequency response on a fixed log grid (linear
interpolation between grid points; the guards cover its error) and the overshoot from the
exact zero-order-hold step response of the closed loop. python-control is the checking
library: `loop_report` rebuilds every loop there.

The tail fan's plant comes from its own linearization (`build_tailfan_plant`) on the 66
flight conditions × shaft-power levels; its gains are looked up on the measured corrected
speed Nc, which is what the tail-fan controller has at run time.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from functools import partial

import jax
import jax.numpy as jnp
import numpy as np

from turboelectric.errors import ConvergenceError
from turboelectric.gas.station import T_STD
from turboelectric.solvers.linearize import LinearModel, linearize
from turboelectric.solvers.pwlm import PWLM, corner_weights
from turboelectric.solvers.tailfan_steady import solve_tailfan
from turboelectric.systems.envelope import bracket as _bracket
from turboelectric.systems.envelope import corner_weights as envelope_corner_weights
from turboelectric.systems.envelope import flight_conditions
from turboelectric.systems.tailfan import TailFanDesign, TailFanInputs, inlet_state, tailfan_plant


@dataclass(frozen=True)
class LoopSpec:
    """The loop around the plant and what it must achieve. Hashable: a static argument.

    dt            controller sample time [s]; T-MATS/AGTF30 habit (SPEC §2)
    tau_actuator  actuator first-order lag [s]
    tau_sensor    speed-sensor first-order lag [s]
    delay_samples zero-order hold (½) plus one sample of computation delay [samples]
    pade_order    order of the Padé approximant of the delay [-]
    gm_min_db     gain margin [dB]; pm_min_deg phase margin [deg] (paper §IV.B)
    overshoot_max_pct  closed-loop step overshoot [%] ("critically damped", paper §IV.B)
    wc_target     loop crossover aimed at [rad/s]; wc_min the lowest the bisection may go
    gm_guard_db, pm_guard_deg, overshoot_guard_pct  design-side guards over the requirements
        [dB], [deg], [%]: the grid-read margins must beat the requirement by this much
    """

    dt: float = 0.015
    # [P §IV.B] fuel-pump actuator bandwidth 6 Hz, as a first-order lag.
    tau_actuator: float = 1.0 / (2.0 * math.pi * 6.0)
    # *assumed*: a speed pick-up with its signal conditioning, an order faster than the loop.
    tau_sensor: float = 0.02
    delay_samples: float = 1.5
    pade_order: int = 3
    gm_min_db: float = 6.0
    pm_min_deg: float = 60.0
    overshoot_max_pct: float = 1.0
    # *assumed* GTF crossover: the cancelled loop is first-order-like, so a small step's
    # 10–90 % rise time is ln 9 / ωc ≈ 1.5 s at 1.5 rad/s — inside the paper's PWLM rise
    # times (most ≤ 3 s, all ≤ 5 s, Fig. 10), which include large steps and limiters. The
    # margins alone would allow 3–13 rad/s on this PWLM (the overshoot binds first); the
    # slower loop keeps the proportional fuel step on a 10 % Nfc error below 0.4 of the
    # flight condition's maximum-power fuel flow, leaving the acceleration limiter, not
    # the PI, to shape large transients.
    wc_target: float = 1.5
    wc_min: float = 0.05
    gm_guard_db: float = 0.5
    pm_guard_deg: float = 1.0
    overshoot_guard_pct: float = 0.2

    @property
    def delay(self) -> float:
        """Total loop delay [s]."""
        return self.delay_samples * self.dt


GTF_LOOP = LoopSpec()
# Tail fan: the actuator is the motor's torque loop, *assumed* a 5 ms lag (a field-oriented
# current loop of a few hundred hertz). *assumed* crossover 3 rad/s, twice the GTF's: the
# paper finds the electric tail fan faster (§V.A), and the proportional torque on a 10 %
# Nc step then stays inside the motors' overload torque (checked in the tests).
TAILFAN_LOOP = LoopSpec(tau_actuator=0.005, wc_target=3.0)

# frequency grid the margins are read on [rad/s]: ~670 points a decade
_W_GRID = np.logspace(-3.0, 3.0, 4001)
_BISECTIONS = 24
# step-response horizon and resolution, in units of 1/ωc: the cancelled loop settles in a
# few 1/ωc, and the rise (2.2/ωc) spans ~90 samples
_STEP_HORIZON = 20.0
_STEP_SAMPLES = 800


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class GainTable:
    """Designed gains and what the design achieved, each on the plant grid (n_alt, n_mach,
    n_power).

    Kp proportional gain [input unit per %] (GTF: kg/s per % Nfc; tail fan: N·m per % Nc);
    Ki integral gain [input unit per %·s]; wc loop crossover [rad/s]; gm_db gain margin
    [dB]; pm_deg phase margin [deg]; w180 phase-crossover frequency [rad/s];
    overshoot_pct closed-loop step overshoot [%]; rise_time_s 10–90 % rise time of the
    linear closed loop [s]; meets_spec all requirements held with their guards [bool].
    """

    Kp: jax.Array
    Ki: jax.Array
    wc: jax.Array
    gm_db: jax.Array
    pm_deg: jax.Array
    w180: jax.Array
    overshoot_pct: jax.Array
    rise_time_s: jax.Array
    meets_spec: jax.Array


class GainDesignError(ConvergenceError):
    """Some node's loop misses a requirement even at the lowest crossover; the message names it."""


# ---------------------------------------------------------------- loop pieces

def pade_coefficients(T: float, n: int):
    """Numerator and denominator of the [n/n] Padé approximant of e^(−sT), highest power
    first, monic denominator (the same polynomials as `control.pade`)."""
    num, den = np.zeros(n + 1), np.zeros(n + 1)
    num[-1] = den[-1] = 1.0
    c = 1.0
    for k in range(1, n + 1):
        c = T * c * (n - k + 1) / (2 * n - k + 1) / k
        num[n - k], den[n - k] = c * (-1) ** k, c
    return num / den[0], den / den[0]


def _pade_ss(spec: LoopSpec):
    # Controllable canonical form in the time scaled by the delay (s·T): its coefficients
    # are O(1) to O(100) instead of up to T⁻ⁿ, which keeps expm's scaling and squaring short.
    num, den = pade_coefficients(1.0, spec.pade_order)
    n, T = spec.pade_order, spec.delay
    d0 = num[0]
    A = np.zeros((n, n))
    A[0, :] = -den[1:]
    A[1:, :-1] = np.eye(n - 1)
    B = np.zeros(n)
    B[0] = 1.0
    return A / T, B / T, num[1:] - d0 * den[1:], d0


def _lag(w, tau):
    return 1.0 / (1.0 + 1j * w * tau)


def _plant_response(A, b, c, d, w):
    """G(jw) of the SISO plants A (P, n, n), b, c (P, n), d (P,) at w broadcastable to
    (P, W) [rad/s] → (P, W)."""
    n = A.shape[-1]
    M = 1j * jnp.asarray(w)[..., None, None] * jnp.eye(n) - A[:, None]
    rhs = jnp.broadcast_to(b[:, None, :, None], M.shape[:-1] + (1,)).astype(M.dtype)
    return jnp.einsum("pi,pwi->pw", c, jnp.linalg.solve(M, rhs)[..., 0]) + d[:, None]


def _fixed_loop(w, spec: LoopSpec):
    """The loop's pieces that no node changes: delay, actuator, sensor."""
    num, den = pade_coefficients(spec.delay, spec.pade_order)
    s = 1j * w
    return jnp.polyval(num, s) / jnp.polyval(den, s) * _lag(w, spec.tau_actuator) * _lag(w, spec.tau_sensor)


def _at_crossings(v, level):
    """Where v (P, W) crosses `level` between grid points: the mask and the fraction of the
    way to the next point."""
    a, b = v[:, :-1] - level, v[:, 1:] - level
    hit = (a > 0.0) != (b > 0.0)
    return hit, jnp.where(hit, a / jnp.where(hit, a - b, 1.0), 0.0)


def _between(v, t):
    return v[..., :-1] + t * (v[..., 1:] - v[..., :-1])


def _loop_phase(L):
    """Unwrapped phase [deg] of L (P, W) on _W_GRID; the integrator puts it near −90° at
    the lowest frequency, which fixes the 360° offset angle() leaves."""
    ph = jnp.rad2deg(jnp.unwrap(jnp.angle(L), axis=-1))
    return ph - 360.0 * jnp.round((ph[:, :1] + 90.0) / 360.0)


def _margins(mag_db, phase_deg, spec: LoopSpec):
    """Min PM [deg] over the gain crossovers, min GM [dB] over the −180° − k·360°
    crossings, and the first phase-crossover frequency [rad/s], from the loop's gain [dB]
    and phase [deg] (P, W) on _W_GRID."""
    logw = jnp.broadcast_to(jnp.log(jnp.asarray(_W_GRID)), mag_db.shape)
    hit, t = _at_crossings(mag_db, 0.0)
    pm = jnp.min(jnp.where(hit, 180.0 + _between(phase_deg, t), jnp.inf), axis=-1)
    gm = jnp.full(mag_db.shape[:1], jnp.inf)
    # the phase falls without end (delay), towards −90° − (2 lags + 2·pade_order)·90°
    for k in range(spec.pade_order + 2):
        hit, t = _at_crossings(phase_deg, -180.0 - 360.0 * k)
        gm = jnp.minimum(gm, jnp.min(jnp.where(hit, -_between(mag_db, t), jnp.inf), axis=-1))
        if k == 0:
            w180 = jnp.min(jnp.where(hit, jnp.exp(_between(logw, t)), jnp.inf), axis=-1)
    return gm, pm, w180


def _closed_loop(A, b, c, d, Kp, Ki, spec: LoopSpec):
    """State-space (A_cl, B_cl, C_cl) from the speed command to the true speed, one node."""
    Ad, Bd, Cd, Dd = (jnp.asarray(v) for v in _pade_ss(spec))
    n, m = A.shape[0], spec.pade_order

    def rates(z, r):
        x, xa, xd, xi, xs = z[:n], z[n], z[n + 1:n + 1 + m], z[n + 1 + m], z[n + 2 + m]
        e = r - xs  # the PI sees the sensed speed
        u = Kp * e + Ki * xi
        u_delayed = Cd @ xd + Dd * u
        y = c @ x + d * xa
        dz = jnp.concatenate([A @ x + b * xa, jnp.stack([(u_delayed - xa) / spec.tau_actuator]),
                              Ad @ xd + Bd * u, jnp.stack([e, (y - xs) / spec.tau_sensor])])
        return dz, y

    z0 = jnp.zeros(n + m + 3)
    A_cl, B_cl = jax.jacfwd(lambda z: rates(z, 0.0)[0])(z0), jax.jacfwd(lambda r: rates(z0, r)[0])(0.0)
    C_cl = jax.jacfwd(lambda z: rates(z, 0.0)[1])(z0)
    return A_cl, B_cl, C_cl


def _step(A_cl, B_cl, C_cl, wc):
    """Exact ZOH unit-step response of one closed loop over _STEP_HORIZON/ωc: overshoot [%]
    (over the final value 1: the integrator removes the steady error) and 10–90 % rise time [s]."""
    n = A_cl.shape[0]
    h = _STEP_HORIZON / wc / _STEP_SAMPLES
    M = jnp.zeros((n + 1, n + 1)).at[:n, :n].set(A_cl).at[:n, n].set(B_cl)
    E = jax.scipy.linalg.expm(M * h)
    Phi, Gam = E[:n, :n], E[:n, n]

    def advance(x, _):
        x = Phi @ x + Gam
        return x, C_cl @ x

    _, y = jax.lax.scan(advance, jnp.zeros(n), None, length=_STEP_SAMPLES)
    y = jnp.concatenate([jnp.zeros(1), y])

    def first_time(level):
        i = jnp.argmax(y >= level)
        frac = (level - y[i - 1]) / jnp.where(y[i] > y[i - 1], y[i] - y[i - 1], 1.0)
        return jnp.where(jnp.any(y >= level), (i - 1 + frac) * h, jnp.inf)

    return 100.0 * jnp.maximum(jnp.max(y) - 1.0, 0.0), first_time(0.9) - first_time(0.1)


def _evaluate(plant, loop1, zero, wc, spec: LoopSpec):
    """Gains for crossover wc and every requirement's value, all nodes at once. loop1 is the
    loop at Kp = 1 on _W_GRID as (gain [dB], phase [deg]): Kp only shifts the gain."""
    A, b, c, d = plant
    L_c = (1j * wc + zero) / (1j * wc) * _plant_response(A, b, c, d, wc[:, None])[:, 0] * _fixed_loop(wc, spec)
    Kp = 1.0 / jnp.abs(L_c)
    Ki = Kp * zero
    gm, pm, w180 = _margins(loop1[0] + 20.0 * jnp.log10(Kp)[:, None], loop1[1], spec)
    A_cl, B_cl, C_cl = jax.vmap(partial(_closed_loop, spec=spec))(A, b, c, d, Kp, Ki)
    stable = jnp.max(jnp.real(jnp.linalg.eigvals(A_cl)), axis=-1) < 0.0
    overshoot, rise = jax.vmap(_step)(A_cl, B_cl, C_cl, wc)
    ok = (stable & (gm >= spec.gm_min_db + spec.gm_guard_db) & (pm >= spec.pm_min_deg + spec.pm_guard_deg)
          & (overshoot <= spec.overshoot_max_pct - spec.overshoot_guard_pct))
    return dict(Kp=Kp, Ki=Ki, wc=wc, gm_db=gm, pm_deg=pm, w180=w180, overshoot_pct=overshoot,
                rise_time_s=rise, meets_spec=ok)


def slowest_pole(A):
    """The plant pole nearest the imaginary axis, as a positive rate [rad/s]: −Re λ of the
    eigenvalue of A (…, n, n) with the smallest |Re λ| (the spool modes are real)."""
    re = jnp.real(jnp.linalg.eigvals(A))
    return -jnp.take_along_axis(re, jnp.argmin(jnp.abs(re), axis=-1)[..., None], axis=-1)[..., 0]


@partial(jax.jit, static_argnums=(1, 2, 3, 4))
def _design(models: LinearModel, spec: LoopSpec, u_index: int, y_index: int, search: bool):
    grid_shape = models.A.shape[:-2]
    n = models.A.shape[-1]
    A = models.A.reshape(-1, n, n)
    b = models.B[..., :, u_index].reshape(-1, n)
    c = models.C[..., y_index, :].reshape(-1, n)
    d = models.D[..., y_index, u_index].reshape(-1)
    plant = (A, b, c, d)
    zero = slowest_pole(A)
    w = jnp.asarray(_W_GRID)
    L1 = (1j * w + zero[:, None]) / (1j * w) * _plant_response(A, b, c, d, w[None]) * _fixed_loop(w, spec)
    loop1 = (20.0 * jnp.log10(jnp.abs(L1)), _loop_phase(L1))

    def bisect(_, bracket):
        lo, hi = bracket
        mid = jnp.sqrt(lo * hi)
        ok = _evaluate(plant, loop1, zero, mid, spec)["meets_spec"]
        return jnp.where(ok, mid, lo), jnp.where(ok, hi, mid)

    wc = jnp.full(zero.shape, spec.wc_target)
    if search:
        ok_target = _evaluate(plant, loop1, zero, wc, spec)["meets_spec"]
        lo, _ = jax.lax.fori_loop(0, _BISECTIONS, bisect, (jnp.full(zero.shape, spec.wc_min), wc))
        wc = jnp.where(ok_target, wc, lo)
    out = _evaluate(plant, loop1, zero, wc, spec)
    return GainTable(**{k: v.reshape(grid_shape) for k, v in out.items()})


def design_gains(plant: PWLM, spec: LoopSpec = GTF_LOOP, *, u_index: int = 0, y_index: int = 0,
                 check: bool = True) -> GainTable:
    """PI gains at every node of `plant` by the module's design rule, from input u_index
    (GTF: 0, Wf) to output y_index (GTF: 0, Nfc_pct). With check=True a node that misses a
    requirement even at spec.wc_min raises GainDesignError."""
    table = _design(plant.models, spec, u_index, y_index, False)
    # The bisection runs only when some node misses at the target. Decided on the host: a
    # lax.cond around the bisection's fori_loop never returned on XLA's CPU runtime here
    # (jax 0.10.2, twice), while the fori_loop alone runs.
    if not bool(np.all(np.asarray(table.meets_spec))):
        table = _design(plant.models, spec, u_index, y_index, True)
    if check:
        check_gains(table, plant, spec)
    return table


def check_gains(table: GainTable, plant: PWLM, spec: LoopSpec = GTF_LOOP) -> None:
    """Raise GainDesignError for the first node whose loop misses a requirement."""
    ok = np.asarray(table.meets_spec)
    if ok.all():
        return
    i = np.unravel_index(int(np.argmin(ok)), ok.shape)
    v = {k: float(np.asarray(getattr(table, k))[i]) for k in ("wc", "gm_db", "pm_deg", "overshoot_pct")}
    raise GainDesignError(
        f"no PI crossover down to {spec.wc_min:g} rad/s meets the loop requirements at alt "
        f"{float(plant.alt_m[i[0]]):.0f} m, Mach {float(plant.mach[i[0], i[1]]):.3f}, power "
        f"{float(plant.power_pct[i[2]]):.1f} %: at wc {v['wc']:.3g} rad/s GM {v['gm_db']:.2f} dB "
        f"(≥ {spec.gm_min_db:g}), PM {v['pm_deg']:.1f}° (≥ {spec.pm_min_deg:g}), overshoot "
        f"{v['overshoot_pct']:.2f} % (≤ {spec.overshoot_max_pct:g}); {ok.size - ok.sum()} of "
        f"{ok.size} nodes fail. Lower spec.wc_min or relax the lags of the spec.")


def scheduled_gains(table: GainTable, pwlm: PWLM, alt_m, mach, power_pct):
    """(Kp, Ki) at (alt_m [m], mach [-], power_pct [% Nfc]), interpolated as the PWLM is
    (`solvers.pwlm.corner_weights`); traceable."""
    idx, w = corner_weights(pwlm, alt_m, mach, power_pct)
    pick = lambda v: jnp.dot(w, v[idx[:, 0], idx[:, 1], idx[:, 2]])  # noqa: E731
    return pick(table.Kp), pick(table.Ki)


# ---------------------------------------------------------------- FADEC schedule

# What the FADEC's regulators act on, each a row of the GTF linear model: ("x", i) a state
# (N_L, N_H), ("y", i) a LINEAR_OUTPUTS entry. The set-point loop's Nfc comes first.
FADEC_REGULATED = (("y", 0), ("x", 0), ("x", 1), ("y", 7), ("y", 6))  # Nfc_pct, N_L, N_H, Ps3, EGT
# columns of FADECTable.values
FADEC_COLUMNS = ("Kp", "Ki", "scale_Nfc", "scale_N_L", "scale_N_H", "scale_Ps3", "scale_EGT", "b_Ndot")


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class FADECTable:
    """Everything a GTF FADEC schedules on (alt, Mach, Nfc), stacked so that one lookup
    serves a sample: values (n_alt, n_mach, n_power, 8) in FADEC_COLUMNS order, on the
    PWLM's grid axes.

    Kp, Ki: the set-point loop's gains. scale_y: the limiter on output y uses Kp·scale_y
    and Ki·scale_y, with scale_y = |G_Nfc(jωc)| / |G_y(jωc)| at the node's designed
    crossover ωc, so every limit loop crosses over where the set-point loop does.
    b_Ndot: ∂(dN_H/dt)/∂Wf at once [rad/s² per kg/s] (the linear model's B), the gain of
    the integral-type acceleration regulators.

    Why the scale is read at the crossover and not at zero frequency: at high altitude
    and low power the EGT's steady gain from fuel is negative (the spools speed up, more
    air passes, the turbine runs cooler: 192 of the 726 nodes), while its gain at the
    loop's frequencies is positive and large (fuel heats the gas at once). A limiter
    scaled by the steady gain flips sign there and drives fuel away from its limit.
    """

    values: jax.Array
    alt_m: jax.Array
    mach: jax.Array
    power_pct: jax.Array


def _rows(models: LinearModel, kind: str, i: int):
    n = models.A.shape[-1]
    if kind == "x":
        return jnp.broadcast_to(jnp.eye(n)[i], models.A.shape[:-1]), jnp.zeros(models.A.shape[:-2])
    return models.C[..., i, :], models.D[..., i, 0]


@jax.jit
def _fadec_values(models: LinearModel, Kp, Ki, wc):
    grid_shape = models.A.shape[:-2]
    n = models.A.shape[-1]
    A = models.A.reshape(-1, n, n)
    b = models.B[..., :, 0].reshape(-1, n)
    mags = []
    for kind, i in FADEC_REGULATED:
        c, d = _rows(models, kind, i)
        G = _plant_response(A, b, c.reshape(-1, n), d.reshape(-1), wc.reshape(-1, 1))[:, 0]
        mags.append(jnp.abs(G))
    scale = [mags[0] / m for m in mags]
    cols = [Kp.reshape(-1), Ki.reshape(-1), *scale, models.B[..., 1, 0].reshape(-1)]
    return jnp.stack(cols, axis=-1).reshape(grid_shape + (len(FADEC_COLUMNS),))


def fadec_table(pwlm: PWLM, gains: GainTable) -> FADECTable:
    """The FADEC's schedule from the PWLM and the designed set-point gains (see FADECTable).
    Raises GainDesignError where a limiter could not be scaled (a regulated output with no
    response at the crossover) or where fuel does not accelerate the HP spool."""
    values = _fadec_values(pwlm.models, gains.Kp, gains.Ki, gains.wc)
    v = np.asarray(values)
    bad = ~np.isfinite(v).all(axis=-1) | (v[..., -1] <= 0.0)
    if bad.any():
        i = tuple(int(k) for k in np.argwhere(bad)[0])
        raise GainDesignError(
            f"FADEC schedule undefined at alt {float(pwlm.alt_m[i[0]]):.0f} m, Mach "
            f"{float(pwlm.mach[i[0], i[1]]):.3f}, power {float(pwlm.power_pct[i[2]]):.1f} %: "
            f"{dict(zip(FADEC_COLUMNS, v[i].tolist()))}")
    return FADECTable(values=values, alt_m=pwlm.alt_m, mach=pwlm.mach, power_pct=pwlm.power_pct)


def scheduled_fadec(table: FADECTable, alt_m, mach, power_pct):
    """FADEC_COLUMNS values (8,) at (alt_m [m], mach [-], power_pct [% Nfc]), interpolated
    as the PWLM is; traceable, one gather for the lot."""
    idx, w = envelope_corner_weights(table.alt_m, table.mach, table.power_pct, alt_m, mach, power_pct)
    # jnp: the indices are traced in the closed loop (scheduled_tailfan_gains' note)
    return jnp.tensordot(w, jnp.asarray(table.values)[idx[:, 0], idx[:, 1], idx[:, 2]], axes=1)


# ---------------------------------------------------------------- python-control analysis

@dataclass(frozen=True)
class LoopReport:
    """python-control's view of designed loops, flat over the nodes asked for (numpy).

    index grid index of each node; gm_db [dB]; pm_deg [deg]; wc gain crossover [rad/s];
    w180 phase crossover [rad/s]; max_pole_real largest closed-loop pole real part [1/s];
    overshoot_pct [%] and rise_time_s [s] from `control.step_info` (nan unless step=True).
    """

    index: np.ndarray
    gm_db: np.ndarray
    pm_deg: np.ndarray
    wc: np.ndarray
    w180: np.ndarray
    max_pole_real: np.ndarray
    overshoot_pct: np.ndarray
    rise_time_s: np.ndarray


def loop_report(table: GainTable, plant: PWLM, spec: LoopSpec = GTF_LOOP, nodes=None, *, step: bool = False,
                u_index: int = 0, y_index: int = 0) -> LoopReport:
    """Rebuild the loop of each node (all if nodes is None, else a list of grid index tuples)
    in python-control and read its margins, closed-loop poles and, with step=True, its step
    response. Slow (milliseconds a node): analysis, not design."""
    import control  # the analysis library, kept out of the design path

    models = jax.tree_util.tree_map(np.asarray, plant.models)
    shape = models.A.shape[:-2]
    nodes = list(np.ndindex(shape)) if nodes is None else [tuple(i) for i in nodes]
    # all in state space: transfer-function products of these plants leave numerator
    # coefficients that cancel to rounding, which scipy then flags on the way back
    ss = lambda num, den: control.tf2ss(control.tf(num, den))  # noqa: E731
    fixed = ss(*control.pade(spec.delay, spec.pade_order)) * ss([1.0], [spec.tau_actuator, 1.0])
    sensor = ss([1.0], [spec.tau_sensor, 1.0])
    rows = []
    for i in nodes:
        G = control.ss(models.A[i], models.B[i][:, [u_index]], models.C[i][[y_index], :],
                       models.D[i][[y_index]][:, [u_index]])
        forward = ss([float(table.Kp[i]), float(table.Ki[i])], [1.0, 0.0]) * fixed * G
        gm, pm, _, w180, wc, _ = control.stability_margins(forward * sensor)
        cl = control.feedback(forward, sensor)
        os_pct = rise = np.nan
        if step:
            info = control.step_info(cl)
            os_pct, rise = info["Overshoot"], info["RiseTime"]
        rows.append((20.0 * np.log10(gm), pm, wc, w180, np.max(np.real(cl.poles())), os_pct, rise))
    cols = np.asarray(rows, float).T if rows else np.zeros((7, 0))
    return LoopReport(np.asarray(nodes), *cols)


# ---------------------------------------------------------------- tail fan

TAILFAN_LINEAR_INPUTS = ("tau_motors",)
TAILFAN_LINEAR_OUTPUTS = ("Nc_pct", "Fn", "P_motors", "SM_fan")
# shaft-power levels [% of the highest shaft power the flight condition allows]
TAILFAN_POWER_LEVELS_PCT = np.linspace(10.0, 100.0, 10)


def tailfan_linear_fn(design: TailFanDesign, base: TailFanInputs):
    """fn(x, s, u) -> (r, ds, y) on flat vectors for solvers.linearize: u = (total motor
    torque [N·m],) split evenly between the motors, y = TAILFAN_LINEAR_OUTPUTS."""

    def fn(x, s, u):
        inputs = dataclasses.replace(base, tau_motor_1=0.5 * u[0], tau_motor_2=0.5 * u[0])
        r, ds, out = tailfan_plant(design, x, s, inputs)
        return r, ds, jnp.stack([getattr(out, k) for k in TAILFAN_LINEAR_OUTPUTS])

    return fn


def _linearize_tailfan_point(design, steady):
    u = steady.inputs
    return linearize(tailfan_linear_fn(design, u), steady.newton.x[:2], jnp.atleast_1d(steady.outputs.N),
                     jnp.atleast_1d(u.tau_motor_1 + u.tau_motor_2))


_linearize_tailfan = jax.jit(jax.vmap(_linearize_tailfan_point, in_axes=(None, 0)))


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class TailFanPlant:
    """Tail-fan linear models on (altitude, Mach, power level): plant.models with input
    total motor torque and outputs TAILFAN_LINEAR_OUTPUTS, plant.power_pct the levels [% of
    the flight condition's top shaft power]; nc_pct each node's corrected speed [%];
    dNc_dN ∂Nc_pct/∂N [% per rad/s]; P_shaft [W]."""

    plant: PWLM
    nc_pct: jax.Array
    dNc_dN: jax.Array
    P_shaft: jax.Array


def build_tailfan_plant(design: TailFanDesign, levels_pct=TAILFAN_POWER_LEVELS_PCT) -> TailFanPlant:
    """Solve and linearize the tail fan at the 66 flight conditions × shaft-power levels.

    The top level is the motors' 2.6 MW, or less where that would spin the fan past its
    speed limit N_max (high altitude, high Mach): there the speed limiter, not the Nc loop,
    holds the fan, so the grid stops at the power that N_max takes.
    """
    alt, mach = flight_conditions()
    cond = TailFanInputs(alt_m=jnp.asarray(alt), mach=jnp.asarray(mach))
    at_limit = solve_tailfan(design, cond, N=float(design.N_max))
    P_top = np.minimum(float(design.P_des), np.asarray(at_limit.outputs.P_motors))
    levels = np.asarray(levels_pct, float)
    k = levels.size
    pts = TailFanInputs(alt_m=jnp.asarray(np.repeat(alt, k)), mach=jnp.asarray(np.repeat(mach, k)))
    steady = solve_tailfan(design, pts, P_shaft=jnp.asarray(np.outer(P_top, levels / 100.0).ravel()))
    models = _linearize_tailfan(design, steady)
    n_alt = np.unique(alt).size
    grid = lambda v: jnp.reshape(v, (n_alt, alt.size // n_alt, k) + jnp.shape(v)[1:])  # noqa: E731
    plant = PWLM(models=jax.tree_util.tree_map(grid, models), alt_m=jnp.asarray(np.unique(alt)),
                 mach=jnp.asarray(mach.reshape(n_alt, -1)), power_pct=jnp.asarray(levels))
    _, Tt2, _ = inlet_state(design, pts)
    dNc_dN = 100.0 / (design.Nc_des * jnp.sqrt(Tt2 / T_STD))
    # the steady solve's outputs come back as numpy; the plant's leaves are jax arrays,
    # as its lookups under jit need (scheduled_tailfan_gains)
    return TailFanPlant(plant=plant, nc_pct=jnp.asarray(grid(steady.outputs.Nc_pct)), dNc_dN=grid(dNc_dN),
                        P_shaft=jnp.asarray(grid(steady.outputs.P_motors)))


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class TailFanGainTable:
    """The tail fan's designed gains (Kp [N·m per % Nc], Ki [N·m per %·s]) with the plant
    they were designed on, so that the lookup needs nothing else."""

    gains: GainTable
    plant: TailFanPlant


def design_tailfan_gains(plant: TailFanPlant, spec: LoopSpec = TAILFAN_LOOP, *, check: bool = True) -> TailFanGainTable:
    """PI gains from total motor torque to Nc_pct at every tail-fan node (module design rule)."""
    return TailFanGainTable(gains=design_gains(plant.plant, spec, check=check), plant=plant)


def scheduled_tailfan_gains(table: TailFanGainTable, alt_m, mach, nc_pct):
    """(Kp, Ki, dNc_dN) at (alt_m [m], mach [-], nc_pct [% Nc]); traceable. Linear in
    altitude between rows, in Mach within a row and, at each of those four flight
    conditions, in Nc along that condition's own power levels (held at the edges)."""
    p = table.plant
    # The indices below are traced inside a closed loop, and a numpy array cannot be
    # indexed by a tracer: a table that holds numpy leaves (one built from eager solves,
    # or loaded from a file) is read as jax arrays, which under jit are the same constants.
    alt_grid, mach_grid, nc_grid = (jnp.asarray(v) for v in (p.plant.alt_m, p.plant.mach, p.nc_pct))
    tables = tuple(jnp.asarray(v) for v in (table.gains.Kp, table.gains.Ki, p.dNc_dN))
    ia, wa = _bracket(alt_grid, alt_m)
    total = [jnp.zeros(()), jnp.zeros(()), jnp.zeros(())]
    for da, fa in ((0, 1.0 - wa), (1, wa)):
        im, wm = _bracket(mach_grid[ia + da], mach)
        for dm, fm in ((0, 1.0 - wm), (1, wm)):
            a, m = ia + da, im + dm
            ip, wp = _bracket(nc_grid[a, m], nc_pct)
            for j, v in enumerate(tables):
                total[j] = total[j] + fa * fm * ((1.0 - wp) * v[a, m, ip] + wp * v[a, m, ip + 1])
    return tuple(total)
