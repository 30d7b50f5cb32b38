"""Convergent nozzle (choked and unchoked), the static state of a stream in a known area and
the area that passes a stream at a given Mach number.

Stations: in → throat (exit).  Design: the throat area is sized so the nozzle passes the
design flow.  Off-design: the caller closes `W - W_capacity`.
"""

from dataclasses import dataclass

import jax
import jax.numpy as jnp

from turboelectric.gas import thermo
from turboelectric.gas.station import FlowStation


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class NozzlePerformance:
    """W_capacity flow the throat passes at this Pt, Tt [kg/s]; Fg gross thrust [N];
    V exit velocity [m/s]; Ps exit static pressure [Pa]; Ts exit static temperature [K];
    PR_nozzle Pt / Ps_ambient [-]; choked 1.0 when Ps exit sits at the critical pressure."""

    W_capacity: jax.Array
    Fg: jax.Array
    V: jax.Array
    Ps: jax.Array
    Ts: jax.Array
    PR_nozzle: jax.Array
    choked: jax.Array


# Enthalpy drop floor [J/kg]: keeps sqrt differentiable while a Newton iterate visits Pt < Ps.
_DH_FLOOR = 1e-6


def _critical_temperature(Tt, FAR):
    # T*/Tt = 2/(gamma+1) with gamma taken at the throat temperature itself; two passes are
    # enough because gamma varies slowly with T.
    Ts = Tt / 1.2
    for _ in range(2):
        Ts = 2.0 * Tt / (thermo.gamma(Ts, FAR) + 1.0)
    return Ts


def convergent_nozzle(flow: FlowStation, area, Ps_amb, Cv=1.0, Cd=1.0) -> NozzlePerformance:
    """Convergent nozzle of throat `area` [m²] exhausting to ambient static pressure [Pa].

    Cv velocity coefficient [-] scales the jet momentum, Cd discharge coefficient [-] the
    flow capacity. Expansion to the throat is isentropic on the real-gas properties; the
    throat pressure is the ambient one or, when that is below it, the critical pressure.
    """
    R = thermo.R(flow.FAR)
    T_crit = _critical_temperature(flow.Tt, flow.FAR)
    P_crit = flow.Pt * jnp.exp((thermo.s0(T_crit, flow.FAR) - thermo.s0(flow.Tt, flow.FAR)) / R)
    Ps = jnp.maximum(Ps_amb, P_crit)
    Ts = thermo.T_isentropic(flow.Tt, flow.FAR, Ps / flow.Pt)
    dh = flow.ht - thermo.h(Ts, flow.FAR)
    V = jnp.sqrt(2.0 * jnp.maximum(dh, _DH_FLOOR))
    rho = Ps / (R * Ts)
    W_capacity = Cd * rho * V * area
    Fg = Cv * flow.W * V + (Ps - Ps_amb) * area
    return NozzlePerformance(W_capacity=W_capacity, Fg=Fg, V=V, Ps=Ps, Ts=Ts,
                             PR_nozzle=flow.Pt / Ps_amb, choked=(P_crit >= Ps_amb).astype(float))


def _mass_flow_parameter(g, M):
    # W·sqrt(R·Tt)/(Pt·A) of an ideal gas at Mach M, ratio of specific heats g.
    return jnp.sqrt(g) * M * (1.0 + 0.5 * (g - 1.0) * M**2) ** (-(g + 1.0) / (2.0 * (g - 1.0)))


def area_at_mach(flow: FlowStation, mach):
    """Flow area [m²] that passes `flow` at Mach number `mach` [-] (ideal gas, gamma at Tt)."""
    R = thermo.R(flow.FAR)
    g = thermo.gamma(flow.Tt, flow.FAR)
    return flow.W * jnp.sqrt(R * flow.Tt) / (flow.Pt * _mass_flow_parameter(g, mach))


def static_state_at_area(flow: FlowStation, area):
    """Subsonic static state (Ps [Pa], Ts [K], Mach [-]) of `flow` through `area` [m²].

    Ideal-gas relations with gamma at the total temperature: enough for a sensed static
    pressure such as Ps3, where the Mach number is about 0.3. The Mach number solves
    W·sqrt(R·Tt)/(Pt·A) = sqrt(gamma)·M·(1 + (gamma-1)/2·M²)^(-(gamma+1)/(2(gamma-1))).
    """
    R = thermo.R(flow.FAR)
    g = thermo.gamma(flow.Tt, flow.FAR)
    target = flow.W * jnp.sqrt(R * flow.Tt) / (flow.Pt * area)

    def mass_flow_parameter(M):
        return _mass_flow_parameter(g, M)

    def step(M):
        f, df = jax.jvp(mass_flow_parameter, (M,), (jnp.ones_like(M),))
        return jnp.clip(M - (f - target) / df, 1e-4, 0.999)

    M = jax.lax.stop_gradient(jnp.full_like(target, 0.3))
    M_fixed = jax.lax.fori_loop(0, 12, lambda i, m: step(m), jax.lax.stop_gradient(M))
    M_fixed = jax.lax.stop_gradient(M_fixed)
    # One more Newton step with gradients on: exact implicit derivative at the converged root.
    f, df = jax.jvp(mass_flow_parameter, (M_fixed,), (jnp.ones_like(M_fixed),))
    M = M_fixed - (f - target) / df
    ratio = 1.0 + 0.5 * (g - 1.0) * M**2
    return flow.Pt * ratio ** (-g / (g - 1.0)), flow.Tt / ratio, M
