"""The bidirectional DC/DC converter between a battery pack and a DC bus, SI units: an
average model with an efficiency for the power-flow system, and a switching-average
half-bridge with an inductor current loop for the detailed model.

Average model. Power to the bus P_bus > 0 discharges the pack, P_bus < 0 charges it; the
pack side carries P_bus/η discharging and η·P_bus charging, so the loss (P_pack − P_bus) is
never negative. The rating limits the bus-side power and the pack-side current.

Switching average (the low-voltage pack on the inductor side of a synchronous half-bridge,
the bus on the other; one equation both ways, i_L > 0 discharging):

    L di_L/dt = v_pack − R·i_L − (1 − d)·v_bus,      i_bus = (1 − d)·i_L

R lumps the inductor's and the switches' conduction resistance. The current loop's PI
output u is the voltage it wants across L and R; a feed-forward of the two voltages turns
it into the duty, d = 1 − (v_pack − u)/v_bus, so L di/dt + R·i_L = u. The PI's zero sits on
the inductor's pole (kp = ω_c·L, ki = ω_c·R), so the closed loop is first order at the
bandwidth ω_c: from rest, i_L = i_ref·(1 − e^(−ω_c·t)), while the duty stays inside
(0, 1). The duty is held in [0, 1] (a bus below the pack voltage cannot be served by this
topology, and a step can ask for more voltage than the bus offers); the integrator is the
loop's model of the inductor current driven by the voltage the bridge applies (internal-
model anti-windup), so a held duty neither winds it up (overshoot) nor leaves it an offset
that would decay only with the inductor's L/R.
"""

from __future__ import annotations

from dataclasses import dataclass

import jax
import jax.numpy as jnp


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class DCDCConverter:
    """Average model: eff [-] both ways; P_rated_W [W] on the bus side; I_pack_max_A [A]
    on the pack side. *Assumed* efficiency 0.98: the paper's Table 2 has no DC/DC
    converter; its rectifier and inverter have 0.98."""

    P_rated_W: float
    I_pack_max_A: float
    eff: float = 0.98


def pack_power(conv: DCDCConverter, P_bus_W):
    """Power the pack delivers [W] (negative: it is charged) for P_bus_W to the bus."""
    return jnp.where(P_bus_W >= 0.0, P_bus_W / conv.eff, P_bus_W * conv.eff)


def loss(conv: DCDCConverter, P_bus_W):
    """The converter's loss [W] at P_bus_W, ≥ 0 both ways."""
    return pack_power(conv, P_bus_W) - P_bus_W


def limit_bus_power(conv: DCDCConverter, P_bus_W, V_pack):
    """The bus power within the rating and the pack-side current limit at pack voltage
    V_pack [V] (the pack current is P_pack / V_pack: P_bus/η discharging, η·P_bus charging,
    so the current limit allows η·I·V to the bus and I·V/η from it)."""
    I_V = conv.I_pack_max_A * V_pack
    return jnp.clip(P_bus_W, -jnp.minimum(conv.P_rated_W, I_V / conv.eff),
                    jnp.minimum(conv.P_rated_W, I_V * conv.eff))


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class HalfBridge:
    """Switching-average half-bridge: L_H [H], R_ohm [Ω] the conduction resistance,
    bandwidth_rad_s [rad/s] of the current loop, I_max_A [A] the current reference's limit."""

    L_H: float
    R_ohm: float
    bandwidth_rad_s: float
    I_max_A: float


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class HalfBridgeState:
    """i_L [A] the inductor current; integral [A·s] the current loop's integrator."""

    i_L: jax.Array
    integral: jax.Array


def _error(hb: HalfBridge, state: HalfBridgeState, i_ref):
    return jnp.clip(i_ref, -hb.I_max_A, hb.I_max_A) - state.i_L


def _unheld_duty(hb: HalfBridge, state: HalfBridgeState, i_ref, v_pack, v_bus):
    # PI with its zero on the inductor's pole L/R: kp = ω_c·L, ki = ω_c·R
    u = hb.bandwidth_rad_s * (hb.L_H * _error(hb, state, i_ref) + hb.R_ohm * state.integral)
    # the bridge then applies (1 − d)·v_bus = v_pack − u, so L di/dt + R·i_L = u; a bus
    # at or below zero volts (a fault) leaves the bridge nothing to modulate
    return 1.0 - (v_pack - u) / jnp.maximum(v_bus, 1e-6)


def duty(hb: HalfBridge, state: HalfBridgeState, i_ref, v_pack, v_bus):
    """The current loop's duty [0, 1] for reference i_ref [A] (held within ±I_max_A)."""
    return jnp.clip(_unheld_duty(hb, state, i_ref, v_pack, v_bus), 0.0, 1.0)


def derivatives(hb: HalfBridge, state: HalfBridgeState, i_ref, v_pack, v_bus) -> HalfBridgeState:
    """Time derivatives of the inductor current and the loop's integrator (held while the
    duty is, where the error would drive it further: module notes)."""
    d_free = _unheld_duty(hb, state, i_ref, v_pack, v_bus)
    d = jnp.clip(d_free, 0.0, 1.0)
    di = (v_pack - hb.R_ohm * state.i_L - (1.0 - d) * v_bus) / hb.L_H
    # z = ω_c·integral is the loop's model of the inductor current (the PI is kp·e + R·z,
    # and in steady state z = i_L). Driven by the voltage the bridge really applies,
    # L dz/dt = u_applied − R·z, it integrates the error exactly while the duty is free
    # (u_applied = u) and stays the current the inductor would carry while it is held, so
    # no offset is left to decay with the inductor's slow L/R (which the PI's zero cancels)
    w = hb.bandwidth_rad_s
    u_applied = v_pack - (1.0 - d) * v_bus
    dz = (u_applied - hb.R_ohm * w * state.integral) / hb.L_H
    return HalfBridgeState(i_L=di, integral=dz / w)


def bus_current(hb: HalfBridge, state: HalfBridgeState, i_ref, v_pack, v_bus):
    """Current into the bus [A], (1 − d)·i_L."""
    return (1.0 - duty(hb, state, i_ref, v_pack, v_bus)) * state.i_L
