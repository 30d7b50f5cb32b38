"""The variable-geometry rules of the open-loop schedules on (Nfc, Mach), before any floor
opens them further (step 1 of the procedure in `control.schedule_points`):

- VBV: the baseline rule of `systems.operating.baseline_VBV` plus the paper's idle opening
  (§V.B.1), a bleed fraction added at and below VBV_IDLE_NFC_PCT and tapering linearly to
  nothing at VBV_IDLE_TAPER_END_NFC_PCT, the sum within 0..VBV_MAX;
- tail-fan VAFN: TAILFAN_VAFN_STATIC (fully open) at Mach 0, closing linearly to 1.0 at
  TAILFAN_VAFN_CLOSED_MACH (the design Mach number). Opening the nozzle lowers the fan's
  operating line; closing it again by cruise keeps its corrected speed below the map's edge
  at high Mach and power.
"""

from __future__ import annotations

import jax.numpy as jnp

from turboelectric.systems.control_inputs import VBV_IDLE_OPENING  # re-exported: the default a system file may change
from turboelectric.systems.operating import baseline_VBV
from turboelectric.systems.parameters import VBV_MAX
from turboelectric.systems.tailfan_parameters import VAFN_RANGE as TAILFAN_VAFN_RANGE

__all__ = [
    "VBV_IDLE_OPENING",
    "VBV_IDLE_NFC_PCT",
    "VBV_IDLE_TAPER_END_NFC_PCT",
    "TAILFAN_VAFN_STATIC",
    "TAILFAN_VAFN_CLOSED_MACH",
    "scheduled_VBV",
    "scheduled_tailfan_VAFN",
]

VBV_IDLE_NFC_PCT = 60.0  # flight idle, the envelope's lowest power setting [% Nfc]
VBV_IDLE_TAPER_END_NFC_PCT = 76.0  # *assumed*: the idle opening is gone by 76 % Nfc
# *assumed* tail-fan nozzle rule (see the module notes): fully open at rest, design area
# from its design Mach number on.
# Fully open at rest. An opening of +10 % at rest, left to the fan floor to open further
# where the steady margin needs it, let the takeoff's transient take the tail fan 1.5 points
# below 10 %: during the spool-up it runs off its steady line.
TAILFAN_VAFN_STATIC = TAILFAN_VAFN_RANGE[1]
TAILFAN_VAFN_CLOSED_MACH = 0.80


def scheduled_VBV(nfc_pct, mach, vbv_idle_opening=VBV_IDLE_OPENING):
    """VBV bleed fraction [-] at nfc_pct [% Nfc], Mach [-]: the baseline rule plus the idle
    opening, tapered off by VBV_IDLE_TAPER_END_NFC_PCT, within 0..VBV_MAX."""
    taper = jnp.clip((VBV_IDLE_TAPER_END_NFC_PCT - nfc_pct) / (VBV_IDLE_TAPER_END_NFC_PCT - VBV_IDLE_NFC_PCT),
                     0.0, 1.0)
    return jnp.clip(baseline_VBV(nfc_pct, mach) + vbv_idle_opening * taper, 0.0, VBV_MAX)


def scheduled_tailfan_VAFN(mach):
    """Tail-fan nozzle area ratio [-] at flight Mach number [-] (see the module notes)."""
    return 1.0 + (TAILFAN_VAFN_STATIC - 1.0) * jnp.clip(1.0 - mach / TAILFAN_VAFN_CLOSED_MACH, 0.0, 1.0)
