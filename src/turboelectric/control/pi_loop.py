"""The paper's Fig. 8 set-point loop of one node as numbers: what it is made of and what it
must achieve (LoopSpec), and its responses for many nodes at once: the frequency response
with its margins read off, and the closed loop's step response. `control.gain_design`
designs the PI gains on them.

The loop of one node (LoopSpec holds every number):

    Nfc_cmd →(+)→ PI → delay → actuator lag → plant (PWLM Wf → Nfc_pct) → Nfc
              (−)↑                                                        │
                 └──────────────────── sensor lag ────────────────────────┘

The delay is the discrete controller's: a zero-order hold (dt/2) plus one sample of
computation (the FADEC acts on the previous sample's measurement), 1.5·dt in all, as a
Padé approximant.

Why the crossover is not 6 Hz: the paper's "bandwidth of the fuel pump actuator of 6 Hz"
is the actuator's, modelled here as its lag. A 6 Hz (38 rad/s) loop crossover is out of
reach of any phase margin: besides the integrator's 90°, the delay, actuator and sensor
take 49° + 45° + 37° there. The loop crossover is chosen from the response the paper
reports instead (LoopSpec.wc_target).

Margins are read from the loop's frequency response on a fixed log grid (linear
interpolation between grid points; the guards cover its error) and the overshoot from the
exact zero-order-hold step response of the closed loop.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import jax
import jax.numpy as jnp
import numpy as np

__all__ = [
    "LoopSpec",
    "GTF_LOOP",
    "TAILFAN_LOOP",
    "pade_coefficients",
    "slowest_pole",
]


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
# step-response horizon and resolution, in units of 1/ωc: the cancelled loop settles in a
# few 1/ωc, and the rise (2.2/ωc) spans ~90 samples
_STEP_HORIZON = 20.0
_STEP_SAMPLES = 800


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


def slowest_pole(A):
    """The plant pole nearest the imaginary axis, as a positive rate [rad/s]: −Re λ of the
    eigenvalue of A (…, n, n) with the smallest |Re λ| (the spool modes are real)."""
    re = jnp.real(jnp.linalg.eigvals(A))
    return -jnp.take_along_axis(re, jnp.argmin(jnp.abs(re), axis=-1)[..., None], axis=-1)[..., 0]

