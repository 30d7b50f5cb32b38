"""The GTF as a dynamic plant: spool speeds are the states, the flow balance algebraic.

Paper Eq. 1: dN/dt = Σ τ / (2π I) with N in rev/s, i.e. dω/dt = Σ τ / I with ω in rad/s.

Inertias: NASA's AGTF30 (the N+3 engine as a dynamic model, SPEC §1.1) has the fan at
131.7 kg·m² on the fan shaft (13.7 kg·m² referred to the LP spool through the 3.1 gear),
23.6 kg·m² for the whole LP spool referred to LP speed, and 2.52 kg·m² on the HP spool. The
STARC-ABL GTF is smaller, so they are scaled *assumed* for geometrically similar rotors:
mass ∝ D³ and radius² ∝ D², D ∝ √W, so I ∝ W^2.5 — the fan by the inlet flow, the rest of
the LP spool (LPC, LPT) and the HP spool by the core flow.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import jax
import jax.numpy as jnp

from turboelectric.systems.gtf import GTFDesign, GTFInputs, evaluate
from turboelectric.units import LBM

AGTF30_FAN_INERTIA = 131.7  # [kg·m²] at fan speed
AGTF30_LP_INERTIA = 23.6  # [kg·m²] whole LP spool referred to LP speed
AGTF30_HP_INERTIA = 2.52  # [kg·m²]
AGTF30_GEAR_RATIO = 3.1
AGTF30_W_TOC = 820.44 * LBM  # [kg/s] the N+3/AGTF30 inlet flow at top of climb
AGTF30_BPR_TOC = 23.7


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class SpoolInertias:
    """I_L LP spool with the fan, referred to LP speed [kg·m²]; I_H HP spool [kg·m²]."""

    I_L: jax.Array
    I_H: jax.Array


def scaled_inertias(design: GTFDesign) -> SpoolInertias:
    """AGTF30 inertias scaled to this GTF by the W^2.5 law (module docstring)."""
    W = design.Wc2_des * (design.Pt2_des / 101325.0) / jnp.sqrt(design.Tt2_des / 288.15)
    W_core = W / (1.0 + design.BPR_des)
    ref_core = AGTF30_W_TOC / (1.0 + AGTF30_BPR_TOC)
    fan_ref = AGTF30_FAN_INERTIA / AGTF30_GEAR_RATIO**2
    fan = fan_ref * (W / AGTF30_W_TOC) ** 2.5
    lp_rest = (AGTF30_LP_INERTIA - fan_ref) * (W_core / ref_core) ** 2.5
    return SpoolInertias(I_L=fan + lp_rest, I_H=AGTF30_HP_INERTIA * (W_core / ref_core) ** 2.5)


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class GTFPlant:
    """Everything the GTF transient needs besides inputs: the design and the inertias."""

    design: GTFDesign
    inertias: SpoolInertias


def gtf_plant(params: GTFPlant, x, s, u: GTFInputs):
    """Plant function for solvers.transient: x the 7 flow independents, s = (ω_L, ω_H)."""
    r, torques, out = evaluate(params.design, u, x, s[0], s[1])
    return r, torques / jnp.stack([params.inertias.I_L, params.inertias.I_H]), out


LINEAR_INPUTS = ("Wf", "VBV", "VAFN", "P_LP_ext")
LINEAR_OUTPUTS = ("Nfc_pct", "Fn", "SM_fan", "SM_LPC", "SM_HPC", "T4", "EGT", "Ps3")


def gtf_linear_fn(params: GTFPlant, base: GTFInputs):
    """fn(x, s, u) -> (r, ds, y) on flat vectors for solvers.linearize: u = LINEAR_INPUTS
    replacing those fields of `base`, y = LINEAR_OUTPUTS."""

    def fn(x, s, u):
        inputs = dataclasses.replace(base, **{k: u[i] for i, k in enumerate(LINEAR_INPUTS)})
        r, ds, out = gtf_plant(params, x, s, inputs)
        return r, ds, jnp.stack([getattr(out, k) for k in LINEAR_OUTPUTS])

    return fn


def input_vector(u: GTFInputs):
    """The LINEAR_INPUTS of an operating point as a flat vector."""
    return jnp.stack([jnp.asarray(getattr(u, k), float) for k in LINEAR_INPUTS])
