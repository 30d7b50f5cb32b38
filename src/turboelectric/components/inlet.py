"""Engine inlets: ram recovery and ram drag, of a free-stream inlet (`ram_inlet`) and of a
boundary-layer-ingesting one (`bli_inlet`).

BLI inlet (*assumed* model, `bli_inlet`): the stream the fan swallows has lost the fraction
k_BLI of the free-stream impact pressure, Pt2 = Pt0 - k·(Pt0 - Ps0), at the free-stream
total temperature (the boundary layer is adiabatic). Recovery is 1 at static conditions and
falls with flight speed. Its ram drag is booked at the ingested velocity, that of a stream
at (Pt2, Tt0) expanded isentropically to Ps0, not at the flight speed: the momentum the
airframe's boundary layer has already lost is not charged to the propulsor a second time.
That is how BLI propulsors are booked in cycle codes; the wake-filling benefit then shows
as a lower ram drag. The inlet lip and duct are taken as lossless, since any loss counted in
Pt2 would be credited as ram-drag reduction.
"""

import jax
import jax.numpy as jnp

from turboelectric.gas import thermo
from turboelectric.gas.atmosphere import FreeStream
from turboelectric.gas.station import FlowStation


def ram_inlet(W, Tt0, Pt0, V0, ram_recovery) -> tuple[FlowStation, jax.Array]:
    """Inlet from free stream totals Tt0 [K], Pt0 [Pa] at flight speed V0 [m/s].

    Returns the fan-face station (station 2; Pt2 = recovery · Pt0, Tt2 = Tt0) and the ram
    drag W·V0 [N] of the captured stream.
    """
    return FlowStation.from_WTP(W, Tt0, Pt0 * ram_recovery, 0.0), W * V0


def bli_recovery(fs: FreeStream, k_BLI):
    """Fan-face total pressure Pt2 [Pa] of the BLI inlet (module docstring)."""
    return fs.Pt - k_BLI * (fs.Pt - fs.Ps)


def expansion_velocity(flow: FlowStation, Ps):
    """Velocity [m/s] of `flow` expanded isentropically to static pressure Ps [Pa]; zero
    where Pt <= Ps (the static case)."""
    Ts = thermo.T_isentropic(flow.Tt, flow.FAR, Ps / flow.Pt)
    dh = flow.ht - thermo.h(Ts, flow.FAR)
    # sqrt has an infinite slope at zero: keep both branches finite for autodiff.
    positive = dh > 0.0
    return jnp.where(positive, jnp.sqrt(2.0 * jnp.where(positive, dh, 1.0)), 0.0)


def bli_inlet(W, fs: FreeStream, k_BLI):
    """Boundary-layer-ingesting inlet for the captured flow W [kg/s].

    Returns (fan-face station 2, ram drag [N], ingested velocity [m/s]).
    """
    st2 = FlowStation.from_WTP(W, fs.Tt, bli_recovery(fs, k_BLI), 0.0)
    V_ingested = expansion_velocity(st2, fs.Ps)
    return st2, W * V_ingested, V_ingested
