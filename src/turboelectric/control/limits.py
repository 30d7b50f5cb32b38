"""Operating limits of the GTF FADEC and the tail-fan controller, derived from the
steady-state envelope of the new engine (not typed in).

Rule (*assumed*, the paper gives no values; the margins below are the defaults of
`systems.control_inputs.LimitMargins`, which a system file may change): each maximum sits
a stated margin above the highest value the new engine reaches in steady state anywhere
in the 726-point envelope,
so a new engine at full power runs just inside its limits, and an end-of-life engine (which
runs hotter and faster for the same fan speed) can reach them — the paper's EGT finding.

- N_L_max, N_H_max: +3 % over the envelope maxima (a mechanical red line above max power);
- Ps3_max: +5 %; Ps3_min: 60 % of the envelope minimum (combustor pressure floor);
- EGT_max: 3 % over the new engine's EGT at sea-level static and maximum power (its
  takeoff EGT margin), times (1 + egt_raise). An end-of-life engine runs about 8 % hotter
  for the same fan speed, so it meets this limit in the takeoff (the paper's finding); the
  paper then raises its EGT limit 5 % for the later studies: `egt_raise=0.05`;
- ratio unit Wf/Ps3: the band [0.5, 1.6] × the envelope's steady range (lean flame-out
  below, rich blow-out / surge-side fuel spike above);
- HP spool acceleration: idle to maximum N_H at sea-level static in `t_accel` seconds
  (2 s: the FAA rule leaves 5 s to 95 % thrust) and back in `t_decel` (3 s), held as
  corrected rates Ndot/δ2 (δ2 = 1 at sea-level static; see control.fadec). The
  deceleration rate is what the FADEC holds; the acceleration rate only where a controller
  has no acceleration schedule (`ControllerDesign.accel`, designed from the stall-margin
  budget by `control.accel_design`), which the designed controller always has;
- fuel flow: 0.2 × the envelope's minimum to 1.5 × its maximum (metering valve range).
"""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np

from turboelectric.control.fadec import GTFLimits, TailFanLimits
from turboelectric.electrical.network import TAIL_FAN_RATED_W
from turboelectric.systems.control_inputs import SM_FLOOR_PCT, LimitMargins  # noqa: F401  (SM_FLOOR_PCT re-exported)
from turboelectric.systems.envelope import POWER_SETTINGS_NFC_PCT

EGT_MARGIN = LimitMargins().EGT_margin


def egt_limit(EGT_sls_max_K, *, EGT_margin=EGT_MARGIN, egt_raise=0.0):
    """EGT_max [K] from the new engine's EGT at sea-level static and maximum power (module notes)."""
    return EGT_sls_max_K * (1 + EGT_margin) * (1 + egt_raise)


def gtf_limits(envelope, margins: LimitMargins = LimitMargins(), *, egt_raise=0.0) -> GTFLimits:
    """GTFLimits from a solved 726-point envelope of the new engine (solvers.envelope), each
    at its margin (module notes; a system's own: `STARCDesign.limits`)."""
    m = margins
    o = envelope.outputs
    NL, NH, Ps3, EGT, Wf = (np.asarray(v, float) for v in (o.N_L, o.N_H, o.Ps3, o.EGT, o.Wf))
    ru = Wf / Ps3
    n_pow = POWER_SETTINGS_NFC_PCT.size
    # the first flight condition is sea-level static; its power settings run from maximum
    # down, so index 0 is SLS at maximum power
    NH_sls_max, NH_sls_idle = NH[0], NH[n_pow - 1]
    span = NH_sls_max - NH_sls_idle
    f = lambda v: jnp.asarray(float(v))  # noqa: E731
    return GTFLimits(
        N_L_max=f(NL.max() * (1 + m.speed_margin)), N_H_max=f(NH.max() * (1 + m.speed_margin)),
        Ps3_max=f(Ps3.max() * (1 + m.Ps3_margin)), Ps3_min=f(m.Ps3_min_fraction * Ps3.min()),
        EGT_max=f(egt_limit(EGT[0], EGT_margin=m.EGT_margin, egt_raise=egt_raise)),
        RU_max=f(m.RU_band_high * ru.max()), RU_min=f(m.RU_band_low * ru.min()),
        Ndot_max=f(span / m.t_accel_s), Ndot_min=f(-span / m.t_decel_s),
        Wf_min=f(m.Wf_min_fraction * Wf.min()), Wf_max=f(m.Wf_max_factor * Wf.max()))


def tailfan_limits(tailfan_design, schedules, motor_power_W=TAIL_FAN_RATED_W) -> TailFanLimits:
    """Tail-fan limits: its shaft speed limit, the two motors' rated power, and their torque
    limit. *assumed* motor sizing: the motors' base speed (the end of their constant-torque
    range; above it they are power-limited) is the tail fan's speed at sea-level static and
    maximum power on the schedules, so the full rated power is available at takeoff, where
    the fan turns slowest for that power (about 70 % of its design speed)."""
    P = float(motor_power_W)
    i_pow = int(np.argmax(np.asarray(schedules.nfc_pct)))
    nc_sls = float(np.asarray(schedules.tailfan_nc_pct)[0, 0, i_pow])  # first row, first Mach: SLS
    # sea-level static on a standard day: the fan face is at T_STD, so N = Nc
    N_base = nc_sls / 100.0 * float(tailfan_design.Nc_des)
    return TailFanLimits(N_max=jnp.asarray(tailfan_design.N_max, float), torque_max=jnp.asarray(P / N_base),
                         P_max=jnp.asarray(P), torque_min=jnp.asarray(0.0))
