"""What a system's controller is designed to, as inputs of the system (so that a system
file can change them): the margins its operating limits keep over the new engine's steady
envelope, and the options of its design. `control.limits` and `control.design` read them
from the built system (`STARCDesign.limits`, `STARCDesign.design_options`); the rules that
turn them into limits, and why each default is what it is, are `control.limits`' notes.
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["SM_FLOOR_PCT", "VBV_IDLE_OPENING", "ControllerDesignOptions", "LimitMargins"]

SM_FLOOR_PCT = 10.0  # the stall-margin floor the controller is designed to keep [P §V.B.1]
# [P §V.B.1]: "the VBV schedule was altered to have the valve open by 10 % during idle".
VBV_IDLE_OPENING = 0.10  # added bleed fraction [-]


@dataclass(frozen=True)
class LimitMargins:
    """Each limit of `control.limits.gtf_limits` relative to the new engine's steady envelope
    (all *assumed*: the paper gives no values; `control.limits` says why each):

    speed_margin       N_L_max, N_H_max over the envelope's highest speeds [-]
    Ps3_margin         Ps3_max over its highest Ps3 [-]
    Ps3_min_fraction   Ps3_min as a fraction of its lowest Ps3 [-]
    EGT_margin         EGT_max over the new engine's EGT at sea-level static maximum power [-]
    t_accel_s          idle to maximum N_H at sea-level static, the HP acceleration limit [s]
    t_decel_s          maximum to idle, the deceleration limit the FADEC holds [s]
    RU_band_low        Wf/Ps3 lower limit as a fraction of the envelope's lowest [-]
    RU_band_high       Wf/Ps3 upper limit as a multiple of the envelope's highest [-]
    Wf_min_fraction    fuel-flow floor as a fraction of the envelope's lowest [-]
    Wf_max_factor      fuel-flow ceiling as a multiple of the envelope's highest [-]
    """

    speed_margin: float = 0.03
    Ps3_margin: float = 0.05
    Ps3_min_fraction: float = 0.6
    EGT_margin: float = 0.03
    t_accel_s: float = 2.0
    t_decel_s: float = 3.0
    RU_band_low: float = 0.5
    RU_band_high: float = 1.6
    Wf_min_fraction: float = 0.2
    Wf_max_factor: float = 1.5


@dataclass(frozen=True)
class ControllerDesignOptions:
    """The options of `control.design.design_controller` that a system fixes:

    SM_floor_pct       the LPC/HPC stall-margin floor the acceleration schedule is designed to
                       keep, new and end of life [%] [P §V.B.1]
    vbv_idle_opening   the bleed fraction the VBV schedule adds at idle [-] [P §V.B.1]
    """

    SM_floor_pct: float = SM_FLOOR_PCT
    vbv_idle_opening: float = VBV_IDLE_OPENING
