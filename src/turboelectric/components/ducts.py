"""Ducts, bleeds, splitter and mixing: the plumbing between turbomachines."""

from turboelectric.gas.station import FlowStation


def duct(flow: FlowStation, dPqP) -> FlowStation:
    """Adiabatic duct with a fixed relative total-pressure loss dPqP [-]."""
    return flow.with_Pt(flow.Pt * (1.0 - dPqP))


def bleed(flow: FlowStation, frac) -> tuple[FlowStation, FlowStation]:
    """Take the fraction `frac` [-] of the stream off at its own state: (remaining, bled)."""
    return flow.with_W(flow.W * (1.0 - frac)), flow.with_W(flow.W * frac)


def split(flow: FlowStation, BPR) -> tuple[FlowStation, FlowStation]:
    """Splitter behind the fan: (core, bypass) with W_bypass / W_core = BPR [-]."""
    W_core = flow.W / (1.0 + BPR)
    return flow.with_W(W_core), flow.with_W(flow.W - W_core)


def mix(main: FlowStation, added: FlowStation) -> FlowStation:
    """Adiabatic mixing of a secondary stream (cooling air) into a main stream.

    Enthalpy and fuel mass are conserved; the total pressure is the main stream's, since
    cooling air is metered to enter at the pressure of the gas path it joins.
    """
    W = main.W + added.W
    air = main.W_air + added.W_air
    FAR = (W - air) / air
    ht = (main.W * main.ht + added.W * added.ht) / W
    return FlowStation.from_WhP(W, ht, main.Pt, FAR)
