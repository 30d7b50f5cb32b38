"""Design point of the tail fan: size it and derive everything off-design keeps fixed.

Design inputs (TailFanDesignInputs): flight condition, shaft power, FPR, efficiency, BLI
deficit, losses, fan-face Mach number and hub-tip ratio, the [N3] reference fan, motor rotor
sizing.
Design outputs, fixed from then on: inlet flow (the shaft power over the specific work of
the fan), fan map scalars, nozzle throat area, fan diameter, design speed, inertia and the
design values that scale the off-design unknowns and residuals.

Sizing chain: the fan face carries the design flow at the fan-face Mach number through an
annulus of the given hub-tip ratio, which fixes the tip diameter; the tip speed is the [N3]
fan's (sized by the same rule at its own flow and speed), which fixes the shaft speed; the
fan inertia is the [AGTF30] fan's scaled by diameter⁵ (geometrically similar rotors: mass
∝ D³, radius² ∝ D²), and each motor rotor is sized from its share of the design torque.
"""

from __future__ import annotations

import jax.numpy as jnp

from turboelectric.components import area_at_mach, bli_inlet, convergent_nozzle, duct
from turboelectric.gas import thermo
from turboelectric.gas.atmosphere import flight_totals
from turboelectric.gas.station import FlowStation, T_STD
from turboelectric.maps.library import load_map
from turboelectric.maps.scaling import compressor_scalars
from turboelectric.maps.types import CompressorMap
from turboelectric.units import RPM
from turboelectric.systems.tailfan import TailFanDesign, TailFanInputs
from turboelectric.systems.tailfan_parameters import (MOTOR_TORQUE_MAX_OVER_DESIGN, N_MAX_OVER_DESIGN,
                                                      TailFanDesignInputs)
from turboelectric.systems.spec import recorded_inputs


def tip_diameter(area, hub_tip_ratio):
    """Tip diameter [m] of an annulus of `area` [m²] with hub/tip radius ratio [-]."""
    return 2.0 * jnp.sqrt(area / (jnp.pi * (1.0 - hub_tip_ratio**2)))


def reference_fan_diameter(p: TailFanDesignInputs = TailFanDesignInputs()):
    """Tip diameter [m] of the [N3] fan at its top-of-climb flow, by the same sizing rule."""
    fs = flight_totals(jnp.asarray(p.alt_m), jnp.asarray(p.mach), jnp.asarray(p.dT_isa))
    st2 = FlowStation.from_WTP(p.reference_W_kg_s, fs.Tt, fs.Pt * p.reference_ram_recovery, 0.0)
    return tip_diameter(area_at_mach(st2, p.fan_face_mach), p.reference_hub_tip_ratio)


def motor_rotor_inertia(torque, p: TailFanDesignInputs = TailFanDesignInputs()):
    """Inertia [kg·m²] of one solid motor rotor sized for `torque` [N·m] (parameters file)."""
    volume = torque / p.motor_torque_per_rotor_volume
    diameter = (4.0 * volume / (jnp.pi * p.motor_length_over_diameter)) ** (1.0 / 3.0)
    return 0.5 * p.motor_rotor_density * volume * (0.5 * diameter) ** 2


def design_tailfan(p: TailFanDesignInputs = TailFanDesignInputs(), fan_map: CompressorMap | None = None) -> TailFanDesign:
    """Size and design the tail fan on `fan_map` (default the shipped fan map, the GTF
    fan's); see the module docstring for what is fixed here."""
    fan_map = load_map("fan") if fan_map is None else fan_map
    fs = flight_totals(jnp.asarray(p.alt_m), jnp.asarray(p.mach), jnp.asarray(p.dT_isa))

    # Specific work of the fan from FPR and efficiency; the shaft power then sets the flow.
    unit, _, _ = bli_inlet(1.0, fs, p.k_BLI)
    T_ideal = thermo.T_isentropic(unit.Tt, unit.FAR, p.FPR)
    work = (thermo.h(T_ideal, unit.FAR) - unit.ht) / p.eff_fan  # [J/kg]
    W = p.shaft_power_W / work
    st2 = unit.with_W(W)
    st13 = FlowStation.from_WhP(W, st2.ht + work, st2.Pt * p.FPR, st2.FAR)
    st18 = duct(st13, p.dPqP_duct)
    # Nozzle capacity is proportional to throat area at fixed upstream state.
    A_nozzle = W / convergent_nozzle(st18, 1.0, fs.Ps, p.Cv).W_capacity

    D_ref = reference_fan_diameter(p)
    tip_speed = p.reference_N_rpm * RPM * 0.5 * D_ref  # [m/s]
    D = tip_diameter(area_at_mach(st2, p.fan_face_mach), p.hub_tip_ratio)
    N = tip_speed / (0.5 * D)
    torque = p.shaft_power_W / N
    inertia_fan = p.reference_inertia_kg_m2 * (D / D_ref) ** 5
    inertia_motors = 2.0 * motor_rotor_inertia(0.5 * torque, p)

    Nc = N / jnp.sqrt(st2.Tt / T_STD)
    fan_s = compressor_scalars(fan_map, Nc, st2.Wc(), p.FPR, p.eff_fan)
    f = lambda v: jnp.asarray(v, dtype=float)  # noqa: E731
    return TailFanDesign(
        fan_map=fan_map, fan_s=fan_s, A_nozzle=f(A_nozzle), k_BLI=f(p.k_BLI),
        dPqP_duct=f(p.dPqP_duct), Cv=f(p.Cv), Wc2_des=f(st2.Wc()), Rline_des=f(fan_map.RlineMap_des),
        N_des=f(N), Tt2_des=f(st2.Tt), Pt2_des=f(st2.Pt), Nc_des=f(Nc), W_des=f(W),
        P_des=f(p.shaft_power_W), torque_des=f(torque), diameter=f(D), hub_tip_ratio=f(p.hub_tip_ratio),
        inertia_fan=f(inertia_fan), inertia_motors=f(inertia_motors),
        inertia=f(inertia_fan + inertia_motors), N_max=f(N * N_MAX_OVER_DESIGN),
        torque_motor_max=f(0.5 * torque * MOTOR_TORQUE_MAX_OVER_DESIGN), inputs=recorded_inputs(p),
    )


def design_inputs_as_operating_point(p: TailFanDesignInputs, design: TailFanDesign) -> TailFanInputs:
    """The off-design inputs that hold the designed tail fan on its design point (the design
    torque split evenly between the motors)."""
    half = 0.5 * design.torque_des
    return TailFanInputs(alt_m=jnp.asarray(p.alt_m), mach=jnp.asarray(p.mach),
                         dT_isa=jnp.asarray(p.dT_isa), VAFN=jnp.asarray(1.0), tau_motor_1=half,
                         tau_motor_2=half)


def design_guess(design: TailFanDesign):
    """Scaled flow independents (Wc2/Wc2_des, Rline) at the design point."""
    return jnp.stack([jnp.ones(()), design.Rline_des])
