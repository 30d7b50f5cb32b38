"""Every number that defines the STARC-ABL electric tail fan, with its source.

Sources (as in parameters.py):
  [N3]  NASA N+3 reference geared turbofan, pyCycle example cycle "N+3ref" (N3ref.py).
  [SPEC] ../shared/SPEC.md.
  [P]   the paper (Chapman et al., STARC-ABL modeling and control).
  [AGTF30] NASA's AGTF30 dynamic model of the N+3 engine, through SPEC §1.1.
  *assumed*: ours, where no public source gives a number; each says why.
"""

from dataclasses import dataclass

from turboelectric.systems.parameters import GTFDesignInputs
from turboelectric.units import FT, HP

_GTF = GTFDesignInputs()


@dataclass(frozen=True)
class TailFanDesignInputs:
    """Design-point inputs of the tail fan at top of climb.

    Flight condition [m], [-], [K]; shaft_power_W both motors together [W]; FPR [-]; eff_fan
    adiabatic [-]; k_BLI fraction of the free-stream impact pressure Pt0 - Ps0 the ingested
    stream has lost [-]; dPqP_duct fan exit to nozzle [-]; Cv nozzle velocity coefficient
    [-]; fan_face_mach [-] and hub_tip_ratio [-] size the fan annulus; the reference_* fields
    describe the [N3] fan that sets tip speed and inertia; the motor_* fields size the two
    motor rotors for the shaft inertia.
    """

    # Design point: top of climb, where the paper's motor power is set [P §V.D], [N3].
    alt_m: float = 35000.0 * FT
    mach: float = 0.80
    dT_isa: float = 0.0
    # [P §V.D]: "the motor power is set to 3500 hp" (the 2.6 MW of §III, both motors).
    shaft_power_W: float = 3500.0 * HP
    # [SPEC §1.2] *assumed* ≈ 1.25–1.3 at cruise: the top of the range, as top of climb is the
    # highest-power cruise-altitude point.
    FPR: float = 1.30
    # Same fan technology as the GTF's fan ([N3] 0.97 polytropic → 0.967 adiabatic at PR 1.3).
    # A BLI fan loses one to two points to inflow distortion; none is booked here because the
    # paper gives no number and the map then keeps the GTF fan's shape.
    eff_fan: float = _GTF.eff_fan
    # *assumed* BLI deficit. A turbulent boundary layer with the 1/7-power velocity profile,
    # captured whole, carries a mass-averaged dynamic-head deficit of
    # 1 - ∫η^(3/7)dη / ∫η^(1/7)dη = 1 - (7/10)/(7/8) = 0.20 of the free stream's; on the
    # fuselage tail cone the boundary layer is thicker than the fan blade span, so the fan
    # swallows mostly boundary layer and 0.20 is the round value. At 35 kft / M 0.80 it gives a
    # fan-face recovery Pt2/Pt0 = 0.931, inside the 0.90–0.99 band of BLI inlets. It does not
    # reach the paper's 45 % thrust share at top of climb (§III); see the tail-fan design report.
    k_BLI: float = 0.20
    # [N3] duct17 (bypass duct to nozzle): the tail fan's exit guide vanes and short duct to
    # its nozzle are the same kind of flow path.
    dPqP_duct: float = _GTF.dPqP_bypass
    Cv: float = _GTF.Cv_bypass  # [N3] byp_nozz.Cv
    # [N3] inlet.MN = 0.625: the fan-face Mach number the N+3 fan is sized with.
    fan_face_mach: float = 0.625
    # *assumed*: the tail fan's hub is the fuselage tail cone, so its hub is far larger than a
    # podded fan's (0.3125 in [N3]); half the tip diameter leaves a blade span of the order of
    # the ingested boundary-layer thickness.
    hub_tip_ratio: float = 0.50
    # The [N3] fan sized the same way sets the tail fan's tip speed (both are FPR-1.30 fans,
    # and a fan's pressure ratio is set by its tip speed) and, through [AGTF30], its inertia.
    reference_W_kg_s: float = _GTF.W_if_no_extraction_kg_s  # [N3] inlet flow at top of climb
    reference_ram_recovery: float = _GTF.ram_recovery  # [N3]
    reference_hub_tip_ratio: float = 0.3125  # [N3] fan_dia.hub_tip
    reference_N_rpm: float = _GTF.N_fan_rpm  # [N3] Fan_Nmech
    reference_inertia_kg_m2: float = 131.7  # [AGTF30] fan alone, at fan speed
    # Motor rotors, one per motor, sized from the design torque. *assumed*: torque per unit
    # rotor volume 50 kN·m/m³, the middle of the tens of kN·m/m³ that liquid-cooled aerospace
    # permanent-magnet machines reach; length equal to diameter; solid rotor of iron and
    # NdFeB at 7,600 kg/m³. It makes each rotor's inertia of the order of the fan's: a
    # direct-drive motor at 3,000 rpm is a high-torque, heavy-rotor machine.
    motor_torque_per_rotor_volume: float = 50.0e3  # [N·m/m³]
    motor_length_over_diameter: float = 1.0
    motor_rotor_density: float = 7600.0  # [kg/m³]


# Limits on inputs, checked at the API edge.
# [P §IV.A]: the tail-fan VAFN "area change is reduced ... to be more aligned with expected
# actuator capabilities". *assumed*: −10 % to +40 % of the design area (the GTF's range is
# −30/+40 %): the opening is the GTF's, because at sea-level static idle the tail fan needs
# about +35 % to keep 10 % stall margin; the closing is reduced, as the paper says.
VAFN_RANGE = (0.9, 1.4)
# [SPEC §1.2]: only fan speed limits apply. *assumed*: the [AGTF30] fan limit ratio,
# 2,300 rpm over the 2,184.5 rpm design speed (105.3 %).
N_MAX_OVER_DESIGN = 2300.0 / 2184.5
# *assumed*: each motor may deliver up to 1.5 times its design torque (a transient overload
# typical of permanent-magnet machines, thermally limited) and brake at the same magnitude.
MOTOR_TORQUE_MAX_OVER_DESIGN = 1.5
# Corrected fan speed targets the fan map covers [% of design]: the map runs from 30 % to
# 115 % of its design speed line.
NC_TARGET_RANGE = (30.0, 110.0)
