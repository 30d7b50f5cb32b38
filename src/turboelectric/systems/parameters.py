"""Every number that defines the STARC-ABL geared turbofan, with its source.

Sources:
  [N3]  NASA N+3 reference geared turbofan as published with NASA pyCycle (example cycle
        "N+3ref"): design-point cycle, losses, bleeds, shaft speeds.
  [SPEC] ../shared/SPEC.md, the paper turned into numbers.
  [P]   the paper (Chapman et al., STARC-ABL modeling and control), §III, §V.C.
  *assumed*: ours, chosen where no public source gives a number; each says why.

Units are SI. English-unit literals are converted here, once, so the source value stays
readable next to its conversion.
"""

from dataclasses import dataclass, field

import jax

from turboelectric.components.health import TurbomachineHealth
from turboelectric.errors import InputError
# the English units the sources quote, from their exact definitions (re-exported: the
# systems and studies that read this module's numbers convert with the same constants)
from turboelectric.units import FT, HP, LBM, RANKINE


# Generator shaft → motor shaft efficiency of one string at rating [P Table 2]: generator
# 0.96, rectifier 0.98, cable 0.996, inverter 0.98, motor 0.96.
TABLE2_CHAIN_EFFICIENCY = 0.96 * 0.98 * 0.996 * 0.98 * 0.96


@dataclass(frozen=True)
class GTFDesignInputs:
    """Design-point inputs of one GTF at top of climb (the design point of [N3] and [SPEC]).

    Efficiencies are adiabatic; [N3] gives polytropic ones (fan 0.97, LPC 0.905, HPT 0.91,
    LPT 0.92) that convert to the adiabatic values below at the design pressure ratios. The
    HPC value is the adiabatic equivalent of a 0.91 polytropic efficiency at PR 14.1 (the
    [N3] cycle sizes it by a small-core correlation instead; *assumed*).
    """

    alt_m: float = 35000.0 * FT
    mach: float = 0.80
    dT_isa: float = 0.0
    # Cycle [SPEC] / [N3]
    FPR: float = 1.30
    LPC_PR: float = 3.0
    HPC_PR: float = 14.1
    T4_K: float = 3150.0 * RANKINE
    BPR: float = 23.7
    N_fan_rpm: float = 2184.5
    N_L_rpm: float = 6772.0
    N_H_rpm: float = 20871.0
    eff_fan: float = 0.967
    eff_LPC: float = 0.890
    eff_HPC: float = 0.874
    eff_HPT: float = 0.923
    eff_LPT: float = 0.939
    # Losses [N3]
    ram_recovery: float = 0.998
    dPqP_core_duct: float = 0.010  # splitter → LPC (duct2)
    dPqP_LPC_HPC: float = 0.015  # duct25
    dPqP_burner: float = 0.040
    dPqP_HPT_LPT: float = 0.005  # duct45
    dPqP_LPT_exit: float = 0.010  # duct5
    dPqP_bypass: float = 0.015  # duct17
    Cv_core: float = 0.9999
    Cv_bypass: float = 0.9975
    # Fuel: Jet-A, typical lower heating value 43.2 MJ/kg (CRC Handbook of Aviation Fuel
    # Properties; ASTM D1655 requires at least 42.8 MJ/kg).
    LHV_J_kg: float = 43.2e6
    burner_eff: float = 0.999  # *assumed*: combustion efficiency of a modern combustor at high power
    # Bleeds as fractions of HPC exit flow [N3]: HPT nozzle cooling (enters before the HPT
    # rotor), HPT rotor cooling (enters at HPT exit, reaches the LPT), HPC bleed to LPT exit.
    cool_HPT_inlet: float = 0.0637
    cool_HPT_exit: float = 0.0704
    bleed_LPT_exit: float = 0.020
    customer_bleed: float = 0.0
    # Gearbox and shafts
    gear_eff: float = 0.99  # [N3] LP shaft fracLoss 0.01 booked at the gear
    # Power extraction at the design point
    HP_extraction_W: float = 350.0 * HP  # [N3] cabin generator on the HP spool
    # The tail fan's design shaft power, 3,500 hp from both motors [P §V.C], taken half from
    # each GTF through its string at the Table 2 efficiencies (generator 0.96, rectifier
    # 0.98, cable 0.996, inverter 0.98, motor 0.96: 0.8816 in all) [P §IV.C.1]: 1.48 MW of
    # generator shaft power, the paper's "in excess of 1.44 MW" [P §III]. At top of climb
    # the extraction is 33 % of the LPT power [P §V.C]. Those two numbers size the
    # STARC-ABL GTF (its core flow) from the [N3] cycle.
    LP_extraction_W: float = 0.5 * 3500.0 * HP / TABLE2_CHAIN_EFFICIENCY
    LP_extraction_ratio: float = 0.33
    # Static pressure at HPC exit for Ps3: design Mach number there [N3] (hpc.MN 0.30).
    mach_HPC_exit: float = 0.30
    # Sizing when LP_extraction_W is zero: the [N3] inlet flow.
    W_if_no_extraction_kg_s: float = 820.44 * LBM


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class GTFHealth:
    """Health of all five turbomachines of one GTF."""

    fan: TurbomachineHealth = field(default_factory=TurbomachineHealth)
    lpc: TurbomachineHealth = field(default_factory=TurbomachineHealth)
    hpc: TurbomachineHealth = field(default_factory=TurbomachineHealth)
    hpt: TurbomachineHealth = field(default_factory=TurbomachineHealth)
    lpt: TurbomachineHealth = field(default_factory=TurbomachineHealth)


NEW_ENGINE = GTFHealth()

# *assumed* end-of-life deterioration: magnitudes of the order of NASA C-MAPSS40k's
# end-of-life health profile (compressors lose flow and efficiency, the HPC most; turbines
# lose efficiency and gain flow capacity). The paper does not publish its scalars.
END_OF_LIFE = GTFHealth(
    fan=TurbomachineHealth(flow=0.985, eff=0.985),
    lpc=TurbomachineHealth(flow=0.975, eff=0.975),
    hpc=TurbomachineHealth(flow=0.960, eff=0.970),
    hpt=TurbomachineHealth(flow=1.020, eff=0.975),
    lpt=TurbomachineHealth(flow=1.010, eff=0.985),
)

HEALTH = {"new": NEW_ENGINE, "eol": END_OF_LIFE}
COMPONENTS = ("fan", "lpc", "hpc", "hpt", "lpt")
# the pair of healths (GTF1, GTF2) each named case flies
HEALTH_PAIRS = {"mixed": ("new", "eol"), "new": ("new", "new"), "eol": ("eol", "eol")}


@dataclass(frozen=True)
class HealthSets:
    """The two healths a system's studies fly its GTFs at: new (the maps as they are, by
    default) and end of life. Part of the built system (`STARCDesign.health`, a static
    field: its multipliers are Python floats, hashed with the system), so that a system
    file's deterioration reaches the controller's design and every study."""

    new: GTFHealth = NEW_ENGINE
    eol: GTFHealth = END_OF_LIFE

    def named(self, name: str) -> GTFHealth:
        """The health 'new' or 'eol'."""
        if name not in HEALTH:
            raise InputError(f"health {name!r} is not one of {sorted(HEALTH)}")
        return getattr(self, name)

    def pair(self, case: str) -> tuple[GTFHealth, GTFHealth]:
        """GTF1's and GTF2's health in a named case of HEALTH_PAIRS ('mixed': new and end of life)."""
        if case not in HEALTH_PAIRS:
            raise InputError(f"health case {case!r} is not one of {', '.join(HEALTH_PAIRS)}")
        return tuple(self.named(n) for n in HEALTH_PAIRS[case])


@dataclass(frozen=True)
class HealthInputs:
    """One GTF's health as the flat inputs a system file gives: each turbomachine's flow and
    efficiency multiplier (`components.health.TurbomachineHealth`) [-]."""

    fan_flow: float = 1.0
    fan_eff: float = 1.0
    lpc_flow: float = 1.0
    lpc_eff: float = 1.0
    hpc_flow: float = 1.0
    hpc_eff: float = 1.0
    hpt_flow: float = 1.0
    hpt_eff: float = 1.0
    lpt_flow: float = 1.0
    lpt_eff: float = 1.0

    @classmethod
    def of(cls, health: GTFHealth) -> "HealthInputs":
        return cls(**{f"{c}_{k}": float(getattr(getattr(health, c), k)) for c in COMPONENTS for k in ("flow", "eff")})

    def health(self) -> GTFHealth:
        """The GTFHealth these inputs say."""
        return GTFHealth(**{c: TurbomachineHealth(flow=getattr(self, f"{c}_flow"), eff=getattr(self, f"{c}_eff"))
                            for c in COMPONENTS})


def health_named(name: str) -> GTFHealth:
    """The embedded health 'new' or 'eol' (a built system's own: `STARCDesign.health.named`)."""
    return HealthSets().named(name)


# Limits on inputs, checked at the API edge.
VBV_MAX = 0.40  # largest bleed fraction of LPC exit flow the valve passes [-], *assumed*
VAFN_RANGE = (0.7, 1.4)  # bypass nozzle area over its design value [-], *assumed*
