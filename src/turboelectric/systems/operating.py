"""Baseline operating inputs of the GTF before the control layer exists.

The variable geometry and the extraction follow simple open-loop rules so that the
envelope can be solved: issue-4's schedules (control/) replace them. Each rule is the
paper's or SPEC's where one exists:
- LP extraction: the NPSS baseline of the paper (§V.C): the design generator power, capped
  so extraction never exceeds the top-of-climb fraction (33 %) of the LPT power.
- HP extraction: the design cabin load.
- VBV: opens linearly as corrected fan speed falls below `VBV_CLOSED_ABOVE_NFC_PCT`
  (SPEC §5: without bleed the LPC reaches its stall line at part power), to a full opening
  that grows with flight Mach number: in flight the ram pressure ratio moves the LPC
  towards stall at part power, while at static conditions a wide-open valve drives it into
  its choke corner.
- VAFN: opens at low flight Mach number, where the bypass nozzle unchokes and a fixed area
  would push the fan towards its stall line (SPEC §5).
"""

import dataclasses
from functools import partial

import jax
import jax.numpy as jnp

from turboelectric.systems.gtf import GTFInputs
from turboelectric.systems.parameters import NEW_ENGINE, GTFDesignInputs, GTFHealth
from turboelectric.systems.starc_abl import STARCInputs
from turboelectric.systems.tailfan import TailFanInputs

VBV_CLOSED_ABOVE_NFC_PCT = 97.0  # *assumed*
VBV_AT_60_PCT_STATIC = 0.10  # *assumed* bleed fraction at 60 % Nfc, Mach 0
VBV_AT_60_PCT_FLIGHT = 0.40  # *assumed* bleed fraction at 60 % Nfc, Mach ≥ 0.7
VAFN_AT_MACH_0 = 1.15  # *assumed* area ratio at static conditions, 1.0 at M ≥ 0.8


def baseline_VBV(nfc_pct, mach):
    """Bleed fraction [-] of the baseline VBV rule at corrected fan speed nfc_pct [%] and
    flight Mach number [-]."""
    frac = (VBV_CLOSED_ABOVE_NFC_PCT - nfc_pct) / (VBV_CLOSED_ABOVE_NFC_PCT - 60.0)
    full = VBV_AT_60_PCT_STATIC + (VBV_AT_60_PCT_FLIGHT - VBV_AT_60_PCT_STATIC) * jnp.clip(mach / 0.7, 0.0, 1.0)
    return full * jnp.clip(frac, 0.0, 1.0)


def baseline_VAFN(mach):
    """Bypass nozzle area ratio [-] of the baseline VAFN rule at flight Mach number."""
    return 1.0 + (VAFN_AT_MACH_0 - 1.0) * jnp.clip(1.0 - mach / 0.8, 0.0, 1.0)


@partial(jax.jit, static_argnames=("p",))
def baseline_inputs(alt_m, mach, nfc_pct, dT_isa=0.0, health: GTFHealth = NEW_ENGINE,
                    p: GTFDesignInputs = GTFDesignInputs()) -> GTFInputs:
    """GTFInputs of the baseline rules at (alt_m [m], mach [-], nfc_pct [%]); Wf is left at
    zero for a solver that targets nfc_pct. p None: the embedded design inputs (a design
    built by hand carries none: `GTFDesign.inputs`)."""
    p = GTFDesignInputs() if p is None else p
    alt_m, mach, nfc_pct = (jnp.asarray(v, float) for v in (alt_m, mach, nfc_pct))
    z = jnp.zeros_like(alt_m + mach + nfc_pct)
    return GTFInputs(alt_m=alt_m + z, mach=mach + z, dT_isa=jnp.asarray(dT_isa, float) + z, Wf=z,
                     VBV=baseline_VBV(nfc_pct, mach) + z, VAFN=baseline_VAFN(mach) + z,
                     P_LP_ext=p.LP_extraction_W + z, P_HP_ext=p.HP_extraction_W + z,
                     LP_ext_max_fraction=p.LP_extraction_ratio + z,
                     health=jax.tree_util.tree_map(lambda v: v + z, health))


@partial(jax.jit, static_argnames=("p",))
def baseline_starc_inputs(alt_m, mach, nfc_pct, dT_isa=0.0, health1: GTFHealth = NEW_ENGINE,
                          health2: GTFHealth = NEW_ENGINE, connected=(1.0, 1.0), tailfan_VAFN=1.0,
                          P_LP_ext_guess=None, p: GTFDesignInputs = GTFDesignInputs()):
    """STARCInputs on the baseline rules for both GTFs at nfc_pct [%]. The GTFs' P_LP_ext is
    only a starting guess (the network sets it); the motor torques are left to a solver
    target or to the caller. p: the GTF's design inputs (its HP extraction and extraction
    cap)."""
    def gtf(h):
        u = baseline_inputs(alt_m, mach, nfc_pct, dT_isa, h, p)
        if P_LP_ext_guess is not None:
            u = dataclasses.replace(u, P_LP_ext=jnp.asarray(P_LP_ext_guess, float),
                                    LP_ext_max_fraction=jnp.asarray(1.0))
        return u

    tf = TailFanInputs(alt_m=jnp.asarray(alt_m, float), mach=jnp.asarray(mach, float),
                       dT_isa=jnp.asarray(dT_isa, float), VAFN=jnp.asarray(tailfan_VAFN, float),
                       tau_motor_1=jnp.asarray(0.0), tau_motor_2=jnp.asarray(0.0))
    return STARCInputs(gtf1=gtf(health1), gtf2=gtf(health2), tailfan=tf, connected=jnp.asarray(connected, float))
