"""The GTF FADEC and the tail-fan speed controller as discrete-time pure functions
(paper §IV.B, Fig. 6 and Fig. 8), stepped every 0.015 s.

GTF. The set-point loop is a PI on corrected fan speed, Nfc [% of design], giving a fuel
flow request Wf_reg [kg/s]. The protection logic runs limit regulators beside it, each a
PI on its own margin to a limit, each giving a fuel flow of its own; the Min/Max selection
picks the fuel flow sent to the metering valve, in this order (a real FADEC's: the speed
and temperature limits cap the demand, the deceleration and flame-out protections have
the last word so that a limiter can never starve the combustor):

    Wf = min(Wf_reg, Wf_NL_max, Wf_NH_max, Wf_Ps3_max, Wf_EGT_max, Wf_accel)   max limits
    Wf = max(Wf, Wf_decel, Wf_Ps3_min)                                          min limits
    Wf = min(Wf, RU_max·Ps3);  Wf = max(Wf, RU_min·Ps3)                         ratio unit

`ACTIVE` names the regulator that set Wf; it is an output at every step.

Anti-windup. Every integrator (set point and limiters) tracks the selected fuel flow by
back-calculation: dI/dt = Ki·e + IFB·(Wf_selected − (Kp·e + I)), IFB = Ki/Kp (tracking
time constant equal to the integral time). A regulator that is not in control follows
the selected command instead of winding up, so whichever takes over starts from the fuel
flow actually delivered: no bump, no overshoot from a stored integral.

Limit regulators. Their gains are derived from the set-point gains at the same operating
point, not typed in: a limiter on output y uses Kp_y = Kp·|G_Nfc(jωc)|/|G_y(jωc)|, the
gains from fuel flow at the set-point loop's crossover ωc (from the PWLM,
`gain_design.FADECTable`), so each limit loop crosses over where the set-point loop does.
The acceleration limiter is integral action on the measured HP spool acceleration:
dWf/dt = (ω_acc / b)·(Ndot_max·δ2 − Ndot), b = ∂Ndot/∂Wf at once (the PWLM's B), so Ndot
converges on its limit at the rate ω_acc. Deceleration likewise on Ndot_min.

The caller sets Ndot_max each sample: the designed controller reads it off its acceleration
schedule at the sensed corrected N_H and the flight condition (`control.accel_schedule`).
The acceleration limits are corrected: the FADEC holds Ndot/δ2 (δ2 = Pt2/101,325 Pa, from
the air data), not Ndot. The spool torque a fuel step buys scales with the inlet pressure,
so an absolute rate sized at sea level asks for about three times the relative fuel rise
at 35,000 ft (δ2 ≈ 0.35), and turbine temperatures far beyond any limit follow.

Sensors and actuator: first-order lags (sensor τ, fuel actuator at 6 Hz bandwidth),
discretised exactly for the sample time; the controller uses the measurements of the
previous sample (one sample of computation delay).

Tail fan. PI on tail-fan corrected speed Nc [%] commanding the total motor torque [N·m];
the torque is capped by the motors' rating (torque and power), and a maximum-speed
regulator takes over near N_max. Same back-calculation anti-windup.
"""

from __future__ import annotations

from dataclasses import dataclass

import jax
import jax.numpy as jnp

# Regulator indices, in the order of the selection (the `active` output).
ACTIVE = ("Nfc", "NL_max", "NH_max", "Ps3_max", "EGT_max", "accel", "decel", "Ps3_min", "RU_max", "RU_min")
TAILFAN_ACTIVE = ("Nc", "N_max", "torque_max", "power_max", "torque_min")


def lag_coefficient(dt, tau):
    """Exact discretisation of a first-order lag: y += a·(u − y) with a = 1 − exp(−dt/τ)."""
    return 1.0 - jnp.exp(-dt / tau)


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class GTFLimits:
    """Operating limits of one GTF: N_L_max, N_H_max [rad/s]; Ps3_max, Ps3_min [Pa];
    EGT_max [K]; RU_max, RU_min [kg/s per Pa] (Wf/Ps3); Ndot_max, Ndot_min HP spool
    acceleration and deceleration limits corrected to the inlet, Ndot/δ2 [rad/s²];
    Wf_min, Wf_max absolute fuel flow [kg/s]."""

    N_L_max: jax.Array
    N_H_max: jax.Array
    Ps3_max: jax.Array
    Ps3_min: jax.Array
    EGT_max: jax.Array
    RU_max: jax.Array
    RU_min: jax.Array
    Ndot_max: jax.Array
    Ndot_min: jax.Array
    Wf_min: jax.Array
    Wf_max: jax.Array


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class GTFSensed:
    """What the FADEC measures (after the sensor lags): Nfc_pct [%], N_L, N_H [rad/s],
    Ps3 [Pa], EGT [K]."""

    Nfc_pct: jax.Array
    N_L: jax.Array
    N_H: jax.Array
    Ps3: jax.Array
    EGT: jax.Array


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class GTFLoopGains:
    """Scheduled at the operating point: Kp [kg/s per %], Ki [kg/s per %·s] of the Nfc loop;
    scale, the limiters' gain factors for (Nfc_pct, N_L, N_H, Ps3, EGT) (see the module
    notes); b_Ndot the immediate HP spool acceleration per unit fuel flow [rad/s² per kg/s]."""

    Kp: jax.Array
    Ki: jax.Array
    scale: jax.Array  # (5,)
    b_Ndot: jax.Array


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class FADECState:
    """I integrators of the regulators Nfc, NL_max, NH_max, Ps3_max, EGT_max, Ps3_min (6,)
    [kg/s]; Wf_accel, Wf_decel the integral-type acceleration regulators [kg/s]; sensed the
    filtered measurements; N_H_prev the previous filtered N_H (for Ndot); Wf_cmd the last
    selected fuel flow; Wf_act the fuel actuator's output [kg/s]."""

    I: jax.Array
    Wf_accel: jax.Array
    Wf_decel: jax.Array
    sensed: GTFSensed
    N_H_prev: jax.Array
    Wf_cmd: jax.Array
    Wf_act: jax.Array


def fadec_init(Wf, measured: GTFSensed) -> FADECState:
    """Controller state in equilibrium at fuel flow Wf and the given measurements."""
    Wf = jnp.asarray(Wf, float)
    return FADECState(I=jnp.full(6, Wf), Wf_accel=Wf, Wf_decel=Wf, sensed=measured, N_H_prev=measured.N_H,
                      Wf_cmd=Wf, Wf_act=Wf)


def fadec_step(state: FADECState, measured: GTFSensed, Nfc_cmd, gains: GTFLoopGains, limits: GTFLimits, delta2,
               *, dt, tau_sensor, tau_fuel, omega_accel):
    """One sample: filter the measurements, run the regulators, select, move the actuator.
    delta2 is the inlet total pressure over 101,325 Pa (air data).

    Returns (new state, Wf_act [kg/s] for the plant over the next step, active index into
    ACTIVE, Wf_reg the set-point request)."""
    a_s = lag_coefficient(dt, tau_sensor)
    sensed = jax.tree_util.tree_map(lambda f, m: f + a_s * (m - f), state.sensed, measured)
    Ndot = (sensed.N_H - state.N_H_prev) / dt
    # limiter gains: the set-point loop's, rescaled per regulated output (Ps3 twice: the
    # maximum and the minimum)
    scale = gains.scale[jnp.array([0, 1, 2, 3, 4, 3])]
    Kp_all = gains.Kp * scale
    Ki_all = gains.Ki * scale
    # errors, positive when the regulator wants more fuel
    e = jnp.stack([
        Nfc_cmd - sensed.Nfc_pct,
        limits.N_L_max - sensed.N_L,
        limits.N_H_max - sensed.N_H,
        limits.Ps3_max - sensed.Ps3,
        limits.EGT_max - sensed.EGT,
        limits.Ps3_min - sensed.Ps3,
    ])
    u = Kp_all * e + state.I
    b = jnp.maximum(gains.b_Ndot, 1e-12)
    Ndot_max = limits.Ndot_max * delta2
    Ndot_min = limits.Ndot_min * delta2
    Wf_accel = state.Wf_accel + dt * omega_accel / b * (Ndot_max - Ndot)
    Wf_decel = state.Wf_decel + dt * omega_accel / b * (Ndot_min - Ndot)
    ru_max = limits.RU_max * sensed.Ps3
    ru_min = limits.RU_min * sensed.Ps3
    candidates = jnp.stack([u[0], u[1], u[2], u[3], u[4], Wf_accel, Wf_decel, u[5], ru_max, ru_min])
    wf = jnp.min(candidates[:6])
    active = jnp.argmin(candidates[:6])
    low = jnp.maximum(candidates[6], candidates[7])
    low_idx = jnp.where(candidates[6] >= candidates[7], 6, 7)
    active = jnp.where(low > wf, low_idx, active)
    wf = jnp.maximum(wf, low)
    active = jnp.where(ru_max < wf, 8, active)
    wf = jnp.minimum(wf, ru_max)
    active = jnp.where(ru_min > wf, 9, active)
    wf = jnp.maximum(wf, ru_min)
    wf = jnp.clip(wf, limits.Wf_min, limits.Wf_max)
    # back-calculation: every integrator tracks the selected fuel flow (IFB = Ki/Kp)
    ifb = Ki_all / Kp_all
    I = state.I + dt * (Ki_all * e + ifb * (wf - u))
    # The integral-type acceleration regulators are reset onto the selected flow whenever
    # they are not in control from above (accel) or below (decel): they cannot wind up.
    Wf_accel = jnp.minimum(Wf_accel, wf + dt * omega_accel / b * jnp.abs(Ndot_max))
    Wf_accel = jnp.maximum(Wf_accel, wf)
    Wf_decel = jnp.maximum(Wf_decel, wf - dt * omega_accel / b * jnp.abs(Ndot_min))
    Wf_decel = jnp.minimum(Wf_decel, wf)
    a_f = lag_coefficient(dt, tau_fuel)
    Wf_act = state.Wf_act + a_f * (wf - state.Wf_act)
    new = FADECState(I=I, Wf_accel=Wf_accel, Wf_decel=Wf_decel, sensed=sensed, N_H_prev=sensed.N_H, Wf_cmd=wf,
                     Wf_act=Wf_act)
    return new, Wf_act, active, u[0]


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class TailFanLimits:
    """N_max shaft speed [rad/s]; torque_max total motor torque [N·m]; P_max total motor
    power [W] (2 × 1.3 MW); torque_min (≥ 0: the motors only drive)."""

    N_max: jax.Array
    torque_max: jax.Array
    P_max: jax.Array
    torque_min: jax.Array


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class TailFanControllerState:
    """I integrators of the Nc loop and the N_max regulator [N·m]; sensed (Nc_pct, N)
    after the sensor lag; tau_cmd the last selected total torque; tau_act the motors'
    delivered torque (torque-loop lag) [N·m]."""

    I: jax.Array  # (2,)
    sensed: jax.Array  # (2,)
    tau_cmd: jax.Array
    tau_act: jax.Array

    @property
    def sensed_Nc_pct(self):
        """The sensed corrected speed [%] (the first of `sensed`)."""
        return self.sensed[0]


def tailfan_init(tau, Nc_pct, N) -> TailFanControllerState:
    tau = jnp.asarray(tau, float)
    return TailFanControllerState(I=jnp.full(2, tau), sensed=jnp.stack([jnp.asarray(Nc_pct, float),
                                                                        jnp.asarray(N, float)]),
                                  tau_cmd=tau, tau_act=tau)


def tailfan_step(state: TailFanControllerState, Nc_pct, N, Nc_cmd, Kp, Ki, dNc_dN, limits: TailFanLimits, *,
                 dt, tau_sensor, tau_torque):
    """One sample of the tail-fan speed controller. Kp [N·m per %], Ki [N·m per %·s] of the
    Nc loop; dNc_dN [% per rad/s] converts the speed limit's error into the loop's units.
    Returns (new state, total motor torque delivered over the next step [N·m], active index
    into TAILFAN_ACTIVE)."""
    a_s = lag_coefficient(dt, tau_sensor)
    sensed = state.sensed + a_s * (jnp.stack([Nc_pct, N]) - state.sensed)
    e = jnp.stack([Nc_cmd - sensed[0], (limits.N_max - sensed[1]) * dNc_dN])
    u = Kp * e + state.I
    tau_P = limits.P_max / jnp.maximum(sensed[1], 1.0)
    cands = jnp.stack([u[0], u[1], limits.torque_max, tau_P])
    tau = jnp.min(cands)
    active = jnp.argmin(cands)
    active = jnp.where(limits.torque_min > tau, 4, active)
    tau = jnp.maximum(tau, limits.torque_min)
    I = state.I + dt * (Ki * e + (Ki / Kp) * (tau - u))
    a_t = lag_coefficient(dt, tau_torque)
    tau_act = state.tau_act + a_t * (tau - state.tau_act)
    return TailFanControllerState(I=I, sensed=sensed, tau_cmd=tau, tau_act=tau_act), tau_act, active
