"""Permanent-magnet synchronous machine in the rotor (dq) frame, for the detailed electrical
model (paper §IV.C.2): salient pole, sinusoidal back-EMF, amplitude-invariant Park
transform (so the factor 3/2 in torque and power).

Motor convention throughout: positive currents and torque drive the shaft; a generator is
the same machine with a negative q current (it brakes its shaft and pushes power into its
converter). With ω_e = p·ω_m and ψ the magnet's flux linkage,

    ψ_d = L_d i_d + ψ,  ψ_q = L_q i_q
    v_d = R i_d + L_d di_d/dt − ω_e L_q i_q
    v_q = R i_q + L_q di_q/dt + ω_e (L_d i_d + ψ)
    T_e = 1.5 p (ψ i_q + (L_d − L_q) i_d i_q)
    J dω_m/dt = T_e − T_load − B ω_m − T_c sgn(ω_m)

Power: 1.5 (v_d i_d + v_q i_q) = 1.5 R (i_d² + i_q²) + d/dt(magnetic energy) + T_e ω_m, and
T_e ω_m = T_shaft ω_m + B ω_m² + T_c |ω_m| in steady state (`power_balance`). Iron losses are
not modelled: the sizing rule puts them in the copper term (an equivalent R at rating).

Coulomb friction uses a smooth sign, tanh(ω_m / FRICTION_SPEED_SCALE), so the model stays
differentiable through zero speed (the error is below 1e-9 of T_c above 0.01 rad/s).

Sizing (`size_pmsm`): the STARC-ABL ratings are a power, a rated shaft speed and the 1 kV bus;
every parameter follows from them by a stated rule, with its assumption named where it is made.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import jax
import jax.numpy as jnp

from turboelectric.errors import InputError

FRICTION_SPEED_SCALE = 1.0e-3  # [rad/s]


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class PMSMParams:
    """One PM synchronous machine, SI units.

    R_s stator resistance per phase [Ω]; L_d, L_q d- and q-axis inductances [H] (L_q > L_d:
    salient, interior magnets); psi_pm magnet flux linkage (peak, per phase) [Wb];
    pole_pairs [-]; J rotor inertia [kg·m²]; B viscous damping [N·m·s/rad]; T_coulomb
    Coulomb friction torque [N·m]. Ratings: P_rated_W shaft power, omega_rated rated shaft
    speed [rad/s] (the base speed: above it the machine runs flux-weakened), I_max peak
    phase current the converter allows [A], V_max the peak phase voltage the converter can
    apply at the nominal DC voltage [V].
    """

    R_s: float
    L_d: float
    L_q: float
    psi_pm: float
    pole_pairs: float
    J: float
    B: float
    T_coulomb: float
    P_rated_W: float
    omega_rated: float
    I_max: float
    V_max: float


def flux_linkages(m: PMSMParams, i_d, i_q):
    """(ψ_d, ψ_q) [Wb]."""
    return m.L_d * i_d + m.psi_pm, m.L_q * i_q


def electromagnetic_torque(m: PMSMParams, i_d, i_q):
    """T_e [N·m], the magnet term plus the reluctance term."""
    return 1.5 * m.pole_pairs * (m.psi_pm * i_q + (m.L_d - m.L_q) * i_d * i_q)


def current_derivatives(m: PMSMParams, i_d, i_q, v_d, v_q, omega_m):
    """(di_d/dt, di_q/dt) [A/s] from the stator voltage equations."""
    w_e = m.pole_pairs * omega_m
    did = (v_d - m.R_s * i_d + w_e * m.L_q * i_q) / m.L_d
    diq = (v_q - m.R_s * i_q - w_e * (m.L_d * i_d + m.psi_pm)) / m.L_q
    return did, diq


def friction_torque(m: PMSMParams, omega_m):
    """Viscous plus Coulomb friction [N·m], opposing the rotation."""
    return m.B * omega_m + m.T_coulomb * jnp.tanh(omega_m / FRICTION_SPEED_SCALE)


def speed_derivative(m: PMSMParams, i_d, i_q, omega_m, T_load):
    """dω_m/dt [rad/s²] of the rotor alone; T_load [N·m] is what the shaft takes (a fan's
    absorbed torque for a motor; for a generator, minus the turbine's driving torque)."""
    return (electromagnetic_torque(m, i_d, i_q) - T_load - friction_torque(m, omega_m)) / m.J


def steady_voltages(m: PMSMParams, i_d, i_q, omega_m):
    """(v_d, v_q) [V] that hold (i_d, i_q) constant at speed ω_m."""
    w_e = m.pole_pairs * omega_m
    return m.R_s * i_d - w_e * m.L_q * i_q, m.R_s * i_q + w_e * (m.L_d * i_d + m.psi_pm)


def steady_currents(m: PMSMParams, v_d, v_q, omega_m):
    """(i_d, i_q) [A] the machine settles to at constant (v_d, v_q) and speed: the voltage
    equations with the derivatives zero, solved in closed form (Cramer's rule)."""
    w_e = m.pole_pairs * omega_m
    b_q = v_q - w_e * m.psi_pm
    det = m.R_s ** 2 + w_e ** 2 * m.L_d * m.L_q
    return (m.R_s * v_d + w_e * m.L_q * b_q) / det, (m.R_s * b_q - w_e * m.L_d * v_d) / det


def power_balance(m: PMSMParams, i_d, i_q, v_d, v_q, omega_m):
    """Steady power flows [W] (motor convention): electrical input, copper loss, air-gap
    power T_e·ω_m, friction loss, shaft output; input = copper + air gap and air gap =
    friction + shaft hold at a steady state."""
    P_elec = 1.5 * (v_d * i_d + v_q * i_q)
    P_cu = 1.5 * m.R_s * (i_d ** 2 + i_q ** 2)
    P_gap = electromagnetic_torque(m, i_d, i_q) * omega_m
    P_fric = friction_torque(m, omega_m) * omega_m
    return {"P_elec": P_elec, "P_copper": P_cu, "P_airgap": P_gap, "P_friction": P_fric, "P_shaft": P_gap - P_fric}


# --- sizing ----------------------------------------------------------------------------------

@dataclass(frozen=True)
class SizingRule:
    """The assumptions `size_pmsm` turns ratings into parameters with (all *assumed*, of the
    order of published MW-class aerospace PM machine studies; the paper gives none).

    back_emf_fraction: magnet back-EMF at rated speed over the converter's peak phase
    voltage, leaving room for the R and L drops and the current loops [-];
    q_reactance_pu: ω_e L_q i_q at rating over the back-EMF [-]; saliency L_q / L_d [-];
    electrical_hz: electrical frequency at rated speed, which sets the pole pairs [Hz];
    eff: shaft power over electrical power at rating (motor) [-], with copper_share of the
    losses in the windings and the rest split viscous : Coulomb as viscous_share : 1 − it;
    torque_per_rotor_volume [N·m/m³], length_over_diameter, rotor_density [kg/m³]: the rotor
    as a solid cylinder (the tail fan's motor rule, systems.tailfan_parameters);
    current_margin: converter peak current over rated current [-].
    """

    back_emf_fraction: float = 0.85
    q_reactance_pu: float = 0.35
    saliency: float = 1.3
    electrical_hz: float = 500.0
    eff: float = 0.96
    copper_share: float = 0.7
    viscous_share: float = 0.8
    torque_per_rotor_volume: float = 50.0e3
    length_over_diameter: float = 1.0
    rotor_density: float = 7600.0
    current_margin: float = 1.3


def converter_peak_phase_voltage(V_dc):
    """The largest fundamental peak phase voltage a space-vector-modulated two-level
    inverter makes from V_dc [V] without overmodulation: V_dc / √3."""
    return V_dc / math.sqrt(3.0)


def size_pmsm(P_rated_W: float, N_rated_rpm: float, V_dc: float = 1000.0, rule: SizingRule = SizingRule()) -> PMSMParams:
    """A PM machine for shaft power P_rated_W at N_rated_rpm on a V_dc bus, by `rule`.

    Steps: pole pairs from the electrical frequency (rounded, at least 1); ψ from the
    back-EMF fraction of the converter's peak phase voltage; rated torque and, with i_d = 0
    at rating, i_q; L_q from the q reactance, L_d from the saliency; the loss budget
    P(1/η − 1) split into R (copper), B (viscous) and T_c (Coulomb); the rotor inertia from
    the torque per rotor volume. Rated operation then needs |v| = E·√((1 + r)² + x²) with
    r the per-unit R drop, below V_max for the default rule (checked)."""
    omega = N_rated_rpm * 2.0 * math.pi / 60.0
    p = max(1.0, float(round(2.0 * math.pi * rule.electrical_hz / omega)))
    w_e = p * omega
    V_max = converter_peak_phase_voltage(V_dc)
    E = rule.back_emf_fraction * V_max
    psi = E / w_e
    T_rated = P_rated_W / omega
    loss = P_rated_W * (1.0 / rule.eff - 1.0)
    P_mech_loss = (1.0 - rule.copper_share) * loss
    B = rule.viscous_share * P_mech_loss / omega ** 2
    T_c = (1.0 - rule.viscous_share) * P_mech_loss / omega
    # air-gap torque carries the shaft torque plus friction
    i_q = (T_rated + B * omega + T_c) / (1.5 * p * psi)
    L_q = rule.q_reactance_pu * E / (w_e * i_q)
    L_d = L_q / rule.saliency
    R = rule.copper_share * loss / (1.5 * i_q ** 2)
    volume = T_rated / rule.torque_per_rotor_volume
    D = (4.0 * volume / (math.pi * rule.length_over_diameter)) ** (1.0 / 3.0)
    J = rule.rotor_density * volume * D ** 2 / 8.0
    v = math.hypot(R * i_q + E, w_e * L_q * i_q)
    if v > V_max:
        raise InputError(f"PM machine sizing: rated voltage {v:.0f} V exceeds the converter's {V_max:.0f} V peak "
                         f"phase voltage on a {V_dc:g} V bus; lower back_emf_fraction or q_reactance_pu")
    return PMSMParams(R_s=R, L_d=L_d, L_q=L_q, psi_pm=psi, pole_pairs=p, J=J, B=B, T_coulomb=T_c,
                      P_rated_W=P_rated_W, omega_rated=omega, I_max=rule.current_margin * i_q, V_max=V_max)
