"""Field-oriented control of the PM machines and the DC-link voltage control, with gains
derived from the machine and link parameters by stated bandwidth rules.

Current loops (per axis, in the rotor frame): PI with the back-EMF and cross-coupling
terms fed forward, so each axis is the plant 1/(R + sL) and a PI with zero at R/L
cancels its pole: Kp = L·ω_c, Ki = R·ω_c gives a first-order closed loop of bandwidth ω_c.
Rule: ω_c = 2π·f_sw / CURRENT_BW_DIVISOR (a tenth of the switching frequency, where an
averaged PWM's delay still costs little phase).

Current references from a torque demand:
- below base speed, maximum torque per ampere (salient machine, L_q > L_d):
  i_d = (ψ − √(ψ² + 4 (L_q − L_d)² i_q²)) / (2 (L_q − L_d)) (the stationary point of T at
  fixed |i|, written in i_q), found with i_q by a fixed-point pass from the magnet-torque i_q;
- above it, flux weakening: the d current that keeps the steady voltage on the circle
  V_lim = VOLTAGE_MARGIN·V_max (R neglected), i_d = (√((V_lim/ω_e)² − (L_q i_q)²) − ψ)/L_d,
  taken when it is more negative than the MTPA one; i_q is then cut to the current limit
  √(I_max² − i_d²) and to what the voltage circle leaves.

Speed loop (tail-fan motors): PI on the low-pass-filtered speed, torque out, with its
reference rate-limited (the acceleration limits); bandwidth ω_s = ω_c / SPEED_BW_DIVISOR,
Kp = 2ζ ω_s J, Ki = ω_s² J with ζ = 1 on the shaft's inertia J.

DC-link voltage (generator side): the active rectifier holds the link at V_ref by the
generator's power, a PI on the capacitor's energy error: C dV/dt ≈ (P_in − P_out)/V, so
with ω_v = ω_c / VOLTAGE_BW_DIVISOR and ζ = 1, Kp = 2 ζ ω_v C V_ref, Ki = ω_v² C V_ref
(power per volt), plus the load's power fed forward. ω_v = ω_c / VOLTAGE_BW_DIVISOR, a
decade under the current loops (the usual separation of cascaded loops): when one string
is lost the other's motor takes the fan's whole torque at once, and a slower link loop lets
its voltage sag more than 10 % before the generator catches up (20: −10.9 % on a generator
trip at cruise).
"""

from __future__ import annotations

from dataclasses import dataclass

import jax
import jax.numpy as jnp

from turboelectric.electrical.machines import PMSMParams

CURRENT_BW_DIVISOR = 10.0
SPEED_BW_DIVISOR = 20.0
VOLTAGE_BW_DIVISOR = 10.0
VOLTAGE_MARGIN = 0.95  # of the bridge's peak phase voltage, left to the current loops


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class CurrentLoopGains:
    """PI gains of the d and q current loops: Kp [V/A], Ki [V/(A·s)]; omega_c [rad/s]."""

    Kp_d: float
    Ki_d: float
    Kp_q: float
    Ki_q: float
    omega_c: float


def current_loop_gains(m: PMSMParams, f_sw: float) -> CurrentLoopGains:
    """Pole-zero cancelling PI gains at ω_c = 2π f_sw / CURRENT_BW_DIVISOR (module notes)."""
    w = 2.0 * jnp.pi * f_sw / CURRENT_BW_DIVISOR
    return CurrentLoopGains(Kp_d=m.L_d * w, Ki_d=m.R_s * w, Kp_q=m.L_q * w, Ki_q=m.R_s * w, omega_c=float(w))


def decoupling_voltages(m: PMSMParams, i_d, i_q, omega_m):
    """The voltages the loops feed forward: −ω_e L_q i_q and ω_e (L_d i_d + ψ)."""
    w_e = m.pole_pairs * omega_m
    return -w_e * m.L_q * i_q, w_e * (m.L_d * i_d + m.psi_pm)


def mtpa_id(m: PMSMParams, i_q):
    """The d current of maximum torque per ampere at q current i_q (≤ 0 for L_q > L_d)."""
    dL = m.L_q - m.L_d
    safe = jnp.where(jnp.abs(dL) > 0, dL, 1.0)
    return jnp.where(jnp.abs(dL) > 0, (m.psi_pm - jnp.sqrt(m.psi_pm ** 2 + 4.0 * safe ** 2 * i_q ** 2)) / (2.0 * safe),
                     0.0)


def current_references(m: PMSMParams, T_ref, omega_m, V_dc):
    """(i_d, i_q) references [A] for torque T_ref [N·m] at speed ω_m with the link at V_dc:
    MTPA, flux weakening, current and voltage limits (module notes). Returns also the torque
    the references give, which is below T_ref where a limit cuts it."""
    V_lim = VOLTAGE_MARGIN * V_dc / jnp.sqrt(3.0)
    w_e = jnp.maximum(jnp.abs(m.pole_pairs * omega_m), 1e-6)
    torque_iq = lambda id_: T_ref / (1.5 * m.pole_pairs * (m.psi_pm + (m.L_d - m.L_q) * id_))  # noqa: E731
    iq = T_ref / (1.5 * m.pole_pairs * m.psi_pm)
    for _ in range(6):  # MTPA: the reluctance torque lets a smaller i_q make T_ref
        id_mtpa = mtpa_id(m, jnp.clip(iq, -m.I_max, m.I_max))
        iq = torque_iq(id_mtpa)
    room = (V_lim / w_e) ** 2 - (m.L_q * jnp.clip(iq, -m.I_max, m.I_max)) ** 2
    id_fw = (jnp.sqrt(jnp.maximum(room, 0.0)) - m.psi_pm) / m.L_d
    id_ = jnp.maximum(jnp.minimum(id_mtpa, id_fw), -m.I_max)
    iq = torque_iq(id_)  # the torque at the d current taken, before the limits
    # what the current limit leaves for q, and what the voltage circle leaves at that d current
    iq_cur = jnp.sqrt(jnp.maximum(m.I_max ** 2 - id_ ** 2, 0.0))
    iq_volt = jnp.sqrt(jnp.maximum((V_lim / w_e) ** 2 - (m.L_d * id_ + m.psi_pm) ** 2, 0.0)) / m.L_q
    iq_lim = jnp.minimum(iq_cur, iq_volt)
    iq = jnp.clip(iq, -iq_lim, iq_lim)
    T = 1.5 * m.pole_pairs * (m.psi_pm * iq + (m.L_d - m.L_q) * id_ * iq)
    return id_, iq, T


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class SpeedLoopGains:
    """Speed PI: Kp [N·m·s/rad], Ki [N·m/rad]; tau_filter speed feedback low-pass [s];
    accel_max, decel_max reference rate limits [rad/s²]."""

    Kp: float
    Ki: float
    tau_filter: float
    accel_max: float
    decel_max: float


def speed_loop_gains(J_shaft: float, omega_c: float, accel_max: float, decel_max: float) -> SpeedLoopGains:
    """ζ = 1 at ω_s = ω_c / SPEED_BW_DIVISOR on the shaft inertia; the feedback filter at
    five times ω_s so it costs the loop little phase."""
    w = omega_c / SPEED_BW_DIVISOR
    return SpeedLoopGains(Kp=2.0 * w * J_shaft, Ki=w ** 2 * J_shaft, tau_filter=1.0 / (5.0 * w),
                          accel_max=accel_max, decel_max=decel_max)


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class VoltageLoopGains:
    """DC-link voltage PI: Kp [W/V], Ki [W/(V·s)]; V_ref [V]."""

    Kp: float
    Ki: float
    V_ref: float


def voltage_loop_gains(C: float, V_ref: float, omega_c: float) -> VoltageLoopGains:
    """ζ = 1 at ω_v = ω_c / VOLTAGE_BW_DIVISOR on the link capacitance C [F]."""
    w = omega_c / VOLTAGE_BW_DIVISOR
    return VoltageLoopGains(Kp=2.0 * w * C * V_ref, Ki=w ** 2 * C * V_ref, V_ref=V_ref)
