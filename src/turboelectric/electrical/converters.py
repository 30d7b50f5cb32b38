"""Two-level three-phase voltage-source converter as a switching-average model, with
conduction and switching losses from IGBT and diode data, for the detailed electrical
model. The same bridge is the tail-fan motors' inverter and, run the other way, each
generator's active rectifier (the power sign tells which).

Average model: over a switching period the bridge applies the commanded dq voltage,
limited to what space-vector modulation makes from the DC link without overmodulation,
|v| ≤ V_dc/√3 (`limit_voltage`); the DC side carries the AC power plus the losses,

    V_dc·i_dc = 1.5 (v_d i_d + v_q i_q) + P_conduction + P_switching,

so power is conserved by construction and the losses go where they belong: drawn from the
DC link by an inverter, taken from the machine's power by a rectifier.

Losses, averaged over a fundamental period for a sinusoidal phase current of peak I,
modulation index M = 2|v|/V_dc and displacement cos φ (the standard closed forms for
sinusoidal PWM; per device, six IGBTs and six diodes):

    IGBT  V_CE0·I·(1/2π + M cosφ/8) + r_CE·I²·(1/8 + M cosφ/3π)
    diode V_F0·I·(1/2π − M cosφ/8) + r_F·I²·(1/8 − M cosφ/3π)
    switching, per leg: f_sw·E_ref·(V_dc/V_ref)·(2I/π)/I_ref

(switching energy linear in current and voltage about the datasheet point). A rectifier has
cos φ < 0, which moves conduction from the IGBTs to the diodes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import jax
import jax.numpy as jnp


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class BridgeParams:
    """One two-level bridge. V_CE0 [V], r_CE [Ω]: IGBT on-state threshold and slope;
    V_F0 [V], r_F [Ω]: diode; E_sw_ref [J]: turn-on + turn-off + diode recovery energy of one
    commutation at I_ref [A], V_ref [V]; f_sw switching frequency [Hz]."""

    V_CE0: float
    r_CE: float
    V_F0: float
    r_F: float
    E_sw_ref: float
    I_ref: float
    V_ref: float
    f_sw: float


@dataclass(frozen=True)
class DeviceClass:
    """A 1,700 V IGBT module family per ampere of rating, for `size_bridge` (*assumed*, of the
    order of present 1,700 V silicon modules' datasheets at 125 °C): on-state thresholds [V],
    slope voltages at rated current [V], switching energy per ampere per volt [J/(A·V)] at
    V_ref; current_margin: module rating over the machine's peak current [-]; f_sw [Hz]."""

    V_CE0: float = 0.8
    slope_V_CE: float = 1.0
    V_F0: float = 0.9
    slope_V_F: float = 0.8
    E_sw_per_A_V: float = 0.95e-6
    V_ref: float = 900.0
    current_margin: float = 1.25
    f_sw: float = 6000.0


def size_bridge(I_peak_rated: float, d: DeviceClass = DeviceClass()) -> BridgeParams:
    """The bridge for a machine of peak phase current I_peak_rated [A]: modules rated
    current_margin above it, their data scaled to that rating."""
    I_nom = d.current_margin * I_peak_rated
    return BridgeParams(V_CE0=d.V_CE0, r_CE=d.slope_V_CE / I_nom, V_F0=d.V_F0, r_F=d.slope_V_F / I_nom,
                        E_sw_ref=d.E_sw_per_A_V * I_nom * d.V_ref, I_ref=I_nom, V_ref=d.V_ref, f_sw=d.f_sw)


def max_phase_voltage(V_dc):
    """The largest peak phase voltage the bridge applies without overmodulation [V]."""
    return V_dc / math.sqrt(3.0) if isinstance(V_dc, float) else V_dc / jnp.sqrt(3.0)


def limit_voltage(v_d, v_q, V_dc):
    """The commanded (v_d, v_q) scaled back onto the circle |v| = V_dc/√3 when outside it
    (direction kept), and whether it was limited."""
    V_max = jnp.maximum(V_dc, 0.0) / jnp.sqrt(3.0)
    mag = jnp.hypot(v_d, v_q)
    k = jnp.where(mag > V_max, V_max / jnp.maximum(mag, 1e-300), 1.0)
    return v_d * k, v_q * k, mag > V_max


def bridge_losses(b: BridgeParams, v_d, v_q, i_d, i_q, V_dc):
    """(conduction, switching) losses [W] of the bridge at AC voltage (v_d, v_q) and current
    (i_d, i_q) from a link at V_dc (module notes)."""
    I = jnp.hypot(i_d, i_q)
    V = jnp.hypot(v_d, v_q)
    M = 2.0 * V / jnp.maximum(V_dc, 1e-9)
    # cos φ from the dq vectors; zero current or voltage gives 0 (the limit of both formulas)
    cos_phi = jnp.where((I > 0) & (V > 0), (v_d * i_d + v_q * i_q) / jnp.maximum(V * I, 1e-300), 0.0)
    a = M * cos_phi / 8.0
    c = M * cos_phi / (3.0 * math.pi)
    P_igbt = b.V_CE0 * I * (1.0 / (2.0 * math.pi) + a) + b.r_CE * I ** 2 * (1.0 / 8.0 + c)
    P_diode = b.V_F0 * I * (1.0 / (2.0 * math.pi) - a) + b.r_F * I ** 2 * (1.0 / 8.0 - c)
    P_cond = 6.0 * (P_igbt + P_diode)
    P_sw = 3.0 * b.f_sw * b.E_sw_ref * (V_dc / b.V_ref) * (2.0 * I / math.pi) / b.I_ref
    return P_cond, P_sw


def dc_current(b: BridgeParams, v_d, v_q, i_d, i_q, V_dc):
    """DC-side current [A] into the bridge (positive: the link feeds the AC side), from the
    power balance of the module notes."""
    P_cond, P_sw = bridge_losses(b, v_d, v_q, i_d, i_q, V_dc)
    # a discharged link (a short upstream) leaves the bridge nothing to switch: below 1 V the
    # current is that of a 1 V link, so it stays finite where the caller blocks the bridge
    return (1.5 * (v_d * i_d + v_q * i_q) + P_cond + P_sw) / jnp.maximum(V_dc, 1.0)
