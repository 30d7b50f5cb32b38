"""The system as a file a user can read and edit: a `SystemSpec` written to TOML
(`turboelectric config dump`) and read back (`--system-file FILE` on every command).

    kind = "turboelectric system"
    [gtf]      GTFDesignInputs (systems/parameters.py): one GTF at its design point
    [tailfan]  TailFanDesignInputs (systems/tailfan_parameters.py)
    [strings]  StringEfficiencies (electrical/network.py): each string's efficiencies at its
               rating, the motor's rating and the bus voltage
    [battery]  BatteryInputs (electrical/battery.py): the battery on each DC bus, none by default
    [health_new], [health_eol]  HealthInputs (systems/parameters.py): the healths the
               controller is designed for and the studies fly
    [limits]   LimitMargins (systems/control_inputs.py): the FADEC limits' margins
    [controller_design]  ControllerDesignOptions (systems/control_inputs.py)
    [maps]     fan, lpc, hpc, hpt, lpt, tailfan: "embedded" or an NPSS/T-MATS map file,
               a path relative to the system file's folder

The dump writes every value in SI with its unit, the range a file may give it and its
source as a comment on its line. A key left out keeps the embedded value; an unknown key, a
value that is not a number, or one outside its range is refused with the file, the line,
the key, the value and the range. The ranges bound what the models are built for (an
efficiency in 0.5..1, a design altitude inside the atmosphere model), not what converges:
a design that cannot be closed is refused by the design itself.
"""

from __future__ import annotations

import dataclasses
import difflib
import json
import math
import re
import tomllib
from pathlib import Path
from typing import NamedTuple

from turboelectric.errors import InputError
from turboelectric.gas.atmosphere import ALT_MAX, ALT_MIN
from turboelectric.systems.spec import EMBEDDED, MapFiles, SystemSpec

__all__ = ["FIELDS", "FILE_KIND", "SECTIONS", "did_you_mean", "dump_system", "read_system_file", "read_user_toml", "spec_differences"]

FILE_KIND = "turboelectric system"


class Field(NamedTuple):
    unit: str
    lo: float
    hi: float
    note: str


_EFF = (0.5, 1.0)
_LOSS = (0.0, 0.2)
_ALT = (ALT_MIN, ALT_MAX)  # the design point must lie in the atmosphere model


def _f(unit, bounds, note):
    return Field(unit, bounds[0], bounds[1], note)


# every field of each section: its unit, its range and where its embedded value comes from
# ([N3] NASA N+3 reference cycle, [P] the paper, [SPEC] ../shared/SPEC.md, [AGTF30],
# *assumed*: see the parameter modules for the reasoning behind each)
FIELDS: dict[str, dict[str, Field]] = {
    "gtf": {
        "alt_m": _f("m", _ALT, "design altitude, top of climb 35,000 ft [N3]"),
        "mach": _f("-", (0.0, 0.95), "design flight Mach number [N3]"),
        "dT_isa": _f("K", (-40.0, 40.0), "design day ISA deviation [N3]"),
        "FPR": _f("-", (1.05, 2.5), "fan pressure ratio [SPEC]/[N3]"),
        "LPC_PR": _f("-", (1.0, 8.0), "LPC pressure ratio [N3]"),
        "HPC_PR": _f("-", (2.0, 40.0), "HPC pressure ratio [N3]"),
        "T4_K": _f("K", (1000.0, 2200.0), "burner exit temperature, 3150 degR [N3]"),
        "BPR": _f("-", (1.0, 50.0), "bypass ratio of the [N3] cycle without extraction; with it, solved [N3]"),
        "N_fan_rpm": _f("rpm", (500.0, 10000.0), "fan speed at design [N3]"),
        "N_L_rpm": _f("rpm", (1000.0, 30000.0), "LP spool speed at design [N3]"),
        "N_H_rpm": _f("rpm", (5000.0, 60000.0), "HP spool speed at design [N3]"),
        "eff_fan": _f("-", _EFF, "fan adiabatic efficiency (0.97 polytropic) [N3]"),
        "eff_LPC": _f("-", _EFF, "LPC adiabatic efficiency (0.905 polytropic) [N3]"),
        "eff_HPC": _f("-", _EFF, "HPC adiabatic efficiency (0.91 polytropic) *assumed*"),
        "eff_HPT": _f("-", _EFF, "HPT adiabatic efficiency (0.91 polytropic) [N3]"),
        "eff_LPT": _f("-", _EFF, "LPT adiabatic efficiency (0.92 polytropic) [N3]"),
        "ram_recovery": _f("-", (0.9, 1.0), "inlet total-pressure recovery [N3]"),
        "dPqP_core_duct": _f("-", _LOSS, "splitter to LPC pressure loss [N3]"),
        "dPqP_LPC_HPC": _f("-", _LOSS, "LPC to HPC duct pressure loss [N3]"),
        "dPqP_burner": _f("-", _LOSS, "burner pressure loss [N3]"),
        "dPqP_HPT_LPT": _f("-", _LOSS, "HPT to LPT duct pressure loss [N3]"),
        "dPqP_LPT_exit": _f("-", _LOSS, "LPT exit duct pressure loss [N3]"),
        "dPqP_bypass": _f("-", _LOSS, "bypass duct pressure loss [N3]"),
        "Cv_core": _f("-", (0.9, 1.0), "core nozzle velocity coefficient [N3]"),
        "Cv_bypass": _f("-", (0.9, 1.0), "bypass nozzle velocity coefficient [N3]"),
        "LHV_J_kg": _f("J/kg", (1.0e7, 1.5e8), "fuel lower heating value, Jet-A (CRC handbook)"),
        "burner_eff": _f("-", (0.9, 1.0), "combustion efficiency *assumed*"),
        "cool_HPT_inlet": _f("-", (0.0, 0.3), "HPT nozzle cooling, of HPC exit flow [N3]"),
        "cool_HPT_exit": _f("-", (0.0, 0.3), "HPT rotor cooling, of HPC exit flow [N3]"),
        "bleed_LPT_exit": _f("-", (0.0, 0.2), "HPC bleed to LPT exit, of HPC exit flow [N3]"),
        "customer_bleed": _f("-", (0.0, 0.2), "customer bleed, of HPC exit flow [N3]"),
        "gear_eff": _f("-", (0.9, 1.0), "fan gearbox efficiency [N3]"),
        "HP_extraction_W": _f("W", (0.0, 2.0e6), "HP spool cabin generator, 350 hp [N3]"),
        "LP_extraction_W": _f("W", (0.0, 2.0e6), "LP generator shaft power: half of 3,500 hp over the Table 2 chain [P]"),
        "LP_extraction_ratio": _f("-", (0.01, 0.9), "LP extraction over LPT power at design, sizes the core [P §V.C]"),
        "mach_HPC_exit": _f("-", (0.05, 0.6), "HPC exit Mach number, for Ps3 [N3]"),
        "W_if_no_extraction_kg_s": _f("kg/s", (10.0, 2000.0), "inlet flow when LP_extraction_W is 0 [N3]"),
    },
    "tailfan": {
        "alt_m": _f("m", _ALT, "design altitude, top of climb [P §V.D]"),
        "mach": _f("-", (0.0, 0.95), "design flight Mach number [N3]"),
        "dT_isa": _f("K", (-40.0, 40.0), "design day ISA deviation"),
        # up to a little past the two motors' 2.6 MW rating (electrical/network.py), which
        # the controller's limits cap the motors at: the embedded design power is already
        # just past it
        "shaft_power_W": _f("W", (1.0e5, 3.0e6), "both motors' shaft power at design, 3,500 hp [P §V.D]"),
        "FPR": _f("-", (1.05, 2.0), "fan pressure ratio [SPEC §1.2] *assumed*"),
        "eff_fan": _f("-", _EFF, "fan adiabatic efficiency, the GTF fan's [N3]"),
        "k_BLI": _f("-", (0.0, 0.6), "ingested impact-pressure deficit, 1/7-power boundary layer *assumed*"),
        "dPqP_duct": _f("-", _LOSS, "fan exit to nozzle pressure loss [N3] duct17"),
        "Cv": _f("-", (0.9, 1.0), "nozzle velocity coefficient [N3]"),
        "fan_face_mach": _f("-", (0.3, 0.8), "fan face Mach number the annulus is sized with [N3]"),
        "hub_tip_ratio": _f("-", (0.1, 0.8), "hub/tip radius ratio, the tail cone *assumed*"),
        "reference_W_kg_s": _f("kg/s", (10.0, 2000.0), "reference [N3] fan flow, sets tip speed and inertia"),
        "reference_ram_recovery": _f("-", (0.9, 1.0), "reference fan's inlet recovery [N3]"),
        "reference_hub_tip_ratio": _f("-", (0.1, 0.8), "reference fan's hub/tip ratio [N3]"),
        "reference_N_rpm": _f("rpm", (500.0, 10000.0), "reference fan's speed [N3]"),
        "reference_inertia_kg_m2": _f("kg*m^2", (1.0, 2000.0), "reference fan's inertia [AGTF30]"),
        "motor_torque_per_rotor_volume": _f("N*m/m^3", (1.0e3, 5.0e5), "motor rotor torque density *assumed*"),
        "motor_length_over_diameter": _f("-", (0.1, 10.0), "motor rotor length over diameter *assumed*"),
        "motor_rotor_density": _f("kg/m^3", (1000.0, 20000.0), "motor rotor density, iron and NdFeB *assumed*"),
    },
    "strings": {
        "eff_generator": _f("-", _EFF, "generator, electrical out over shaft in [P Table 2]"),
        "eff_rectifier": _f("-", _EFF, "rectifier, DC out over AC in [P Table 2]"),
        "eff_cable": _f("-", (0.9, 1.0), "DC cable at the rated motor's current [P Table 2]"),
        "eff_inverter": _f("-", _EFF, "inverter, AC out over DC in [P Table 2]"),
        "eff_motor": _f("-", _EFF, "motor, shaft out over electrical in [P Table 2]"),
        # the tail fan's two motors: the controller caps the tail fan at twice this, and the
        # cable is sized at the current it draws
        "P_motor_rated_W": _f("W", (1.0e4, 1.0e7), "each motor's rated shaft power, 1.3 MW [P Table 2]"),
        "V_bus_nominal": _f("V", (100.0, 1.0e4), "DC bus voltage the rectifier holds, 1 kV [SPEC]"),
    },
    # the cell [30Q]: Samsung SDI INR18650-30Q specification of product v1.0 (2015)
    "battery": {
        "energy_kWh": _f("kWh", (0.0, 5000.0), "usable pack energy (SOC window) on each DC bus, 0: no battery [P §IV]"),
        "power_kW": _f("kW", (0.0, 5000.0), "pack power sustained at SOC_min on each DC bus, rates the DC/DC; 0: no battery"),
        "V_pack_nominal": _f("V", (50.0, 3000.0), "nominal pack voltage, sets the cells in series *assumed*"),
        "cell_mass_fraction": _f("-", (0.2, 1.0), "cells' share of the pack mass *assumed*"),
        "SOC_min": _f("-", (0.0, 1.0), "lowest state of charge used *assumed*"),
        "SOC_max": _f("-", (0.0, 1.0), "highest state of charge used *assumed*"),
        "T_cell_max_K": _f("K", (280.0, 400.0), "cell temperature limit, 60 degC *assumed*"),
        "G_cell_structure": _f("W/K", (1.0e-3, 100.0), "cell to pack structure conductance, per cell *assumed*"),
        "G_structure_coolant": _f("W/K", (0.0, 100.0), "structure to coolant conductance, per cell *assumed*"),
        "structure_heat_capacity_J_per_K": _f("J/K", (0.1, 1.0e4), "pack structure thermal mass, per cell *assumed*"),
        "converter_eff": _f("-", _EFF, "DC/DC converter efficiency both ways, Table 2's rectifier's *assumed*"),
        "cell_capacity_Ah": _f("A*h", (0.05, 500.0), "cell capacity, minimum at 0.2 C [30Q]"),
        "cell_V_nominal": _f("V", (1.0, 5.0), "cell nominal voltage [30Q]"),
        "cell_V_min": _f("V", (1.0, 5.0), "cell discharge cut-off voltage [30Q]"),
        "cell_V_max": _f("V", (1.0, 5.0), "cell charge voltage [30Q]"),
        "cell_I_discharge_max_A": _f("A", (0.01, 2000.0), "cell maximum continuous discharge current [30Q]"),
        "cell_I_charge_max_A": _f("A", (0.01, 2000.0), "cell rated charge current [30Q]"),
        "cell_mass_kg": _f("kg", (1.0e-3, 10.0), "cell mass, maximum [30Q]"),
        "cell_R0_ohm": _f("ohm", (1.0e-5, 1.0), "cell series resistance *assumed*"),
        "cell_R1_ohm": _f("ohm", (1.0e-5, 1.0), "cell first RC pair resistance *assumed*"),
        "cell_tau1_s": _f("s", (1.0e-3, 1.0e5), "cell first RC pair time constant *assumed*"),
        "cell_R2_ohm": _f("ohm", (1.0e-5, 1.0), "cell second RC pair resistance *assumed*"),
        "cell_tau2_s": _f("s", (1.0e-3, 1.0e5), "cell second RC pair time constant *assumed*"),
        "cell_dOCV_dT": _f("V/K", (-1.0e-3, 1.0e-3), "cell entropic coefficient *assumed*"),
        "cell_heat_capacity_J_per_K": _f("J/K", (0.01, 1.0e5), "cell heat capacity, 0.9 J/(g*K) *assumed*"),
        "ems_ramp_W_per_s": _f("W/s", (1.0e3, 1.0e8), "fastest rise of the generators' share of the tail fan's "
                                                        "power on each bus, the packs give the rest *assumed*"),
        "ems_recharge_kW": _f("kW", (0.0, 5000.0), "bus-side recharge power at low lever, towards ems_SOC_target "
                                                   "*assumed*"),
        "ems_SOC_initial": _f("-", (0.0, 1.0), "the packs' state of charge at the start of every run *assumed*"),
        "ems_SOC_target": _f("-", (0.0, 1.0), "state of charge the packs recharge towards *assumed*"),
        "ems_pla_recharge_max_deg": _f("deg", (51.0, 80.0), "highest lever at which the packs recharge (idle, "
                                                            "descent, taxi) *assumed*"),
    },
}


def _health_fields(state: str, source: str) -> dict[str, Field]:
    names = {"fan": "fan", "lpc": "LPC", "hpc": "HPC", "hpt": "HPT", "lpt": "LPT"}
    flow = {"fan": "corrected flow", "lpc": "corrected flow", "hpc": "corrected flow", "hpt": "flow capacity",
            "lpt": "flow capacity"}
    return {f"{c}_{k}": _f("-", _HEALTH[k], f"{state} {name} {flow[c] if k == 'flow' else 'efficiency'} multiplier "
                                             f"{source}")
            for c, name in names.items() for k in ("flow", "eff")}


# a multiplier a deterioration (or a production scatter) can reach with the maps still
# meaning what they say
_HEALTH = {"flow": (0.8, 1.2), "eff": (0.8, 1.05)}
FIELDS["health_new"] = _health_fields("new engine's", "(1: the map as designed)")
FIELDS["health_eol"] = _health_fields("end-of-life", "*assumed*, of the order of C-MAPSS40k's end of life")
FIELDS["limits"] = {
    "speed_margin": _f("-", (0.0, 0.2), "N_L_max, N_H_max over the envelope's highest speeds *assumed*"),
    "Ps3_margin": _f("-", (0.0, 0.5), "Ps3_max over the envelope's highest Ps3 *assumed*"),
    "Ps3_min_fraction": _f("-", (0.1, 1.0), "Ps3_min over the envelope's lowest Ps3, combustor floor *assumed*"),
    "EGT_margin": _f("-", (0.0, 0.2), "EGT_max over the new engine's sea-level static maximum-power EGT *assumed*"),
    "t_accel_s": _f("s", (0.5, 20.0), "idle to maximum N_H at sea-level static, the HP acceleration limit *assumed*"),
    "t_decel_s": _f("s", (0.5, 20.0), "maximum to idle N_H, the deceleration limit the FADEC holds *assumed*"),
    "RU_band_low": _f("-", (0.05, 1.0), "Wf/Ps3 floor over the envelope's lowest, lean flame-out *assumed*"),
    "RU_band_high": _f("-", (1.0, 5.0), "Wf/Ps3 ceiling over the envelope's highest, rich blow-out *assumed*"),
    "Wf_min_fraction": _f("-", (0.0, 1.0), "fuel-flow floor over the envelope's lowest, metering valve *assumed*"),
    "Wf_max_factor": _f("-", (1.0, 5.0), "fuel-flow ceiling over the envelope's highest, metering valve *assumed*"),
}
FIELDS["controller_design"] = {
    "SM_floor_pct": _f("%", (0.0, 30.0), "stall-margin floor the acceleration schedule keeps, new and end of life "
                                          "[P §V.B.1]"),
    "vbv_idle_opening": _f("-", (0.0, 0.4), "bleed fraction the VBV schedule adds at idle, 10 % [P §V.B.1]"),
}
SECTIONS = {"gtf": "GTF design inputs (systems/parameters.py: GTFDesignInputs)",
            "tailfan": "tail-fan design inputs (systems/tailfan_parameters.py: TailFanDesignInputs)",
            "strings": "each generator-to-motor string at its rating (electrical/network.py: StringEfficiencies)",
            "battery": ("the battery on each DC bus, none in the STARC-ABL (electrical/battery.py: BatteryInputs; "
                        "the OCV curve is the embedded one); flown by turboelectric hybrid, which sizes its packs "
                        "from it"),
            "health_new": ("the new engine's health, the one the controller is scheduled on (systems/parameters.py: "
                           "NEW_ENGINE; components/health.py says what each multiplier scales)"),
            "health_eol": ("the end-of-life health: sets the VBV bleed and the acceleration schedule's budget, and "
                           "is what every command flies as eol (systems/parameters.py: END_OF_LIFE)"),
            "limits": ("the margins of the FADEC's limits over the new engine's steady envelope "
                       "(systems/control_inputs.py: LimitMargins; control/limits.py gives each rule)"),
            "controller_design": "options of the controller's design (systems/control_inputs.py: ControllerDesignOptions)",
            "maps": '"embedded" (the shipped NASA generic map) or an NPSS/T-MATS map file, relative to this file'}
_MAP_ROLES = tuple(f.name for f in dataclasses.fields(MapFiles))


def dump_system(spec: SystemSpec = SystemSpec()) -> str:
    """The TOML text of a spec (module notes); reads back to an equal spec."""
    lines = ["# A turboelectric system: every input its design is built from, SI units. Edit any value",
             "# and pass the file to a command with --system-file; a key left out keeps the embedded value.",
             "# Each line says [unit] range; meaning [source].",
             f"kind = {json.dumps(FILE_KIND)}"]
    for section, fields in FIELDS.items():
        values = getattr(spec, section)
        lines += ["", f"[{section}]", f"# {SECTIONS[section]}"]
        for name, fd in fields.items():
            lines.append(f"{name} = {float(getattr(values, name))!r}  # [{fd.unit}] {fd.lo:g}..{fd.hi:g}; {fd.note}")
    lines += ["", "[maps]", f"# {SECTIONS['maps']}"]
    lines += [f"{role} = {json.dumps(getattr(spec.maps, role))}" for role in _MAP_ROLES]
    return "\n".join(lines) + "\n"


def _key_lines(text: str) -> dict[tuple[str, str], int]:
    """Line of each `key =` under its [section], for messages (tomllib gives no positions)."""
    where, section = {}, ""
    for n, raw in enumerate(text.splitlines(), 1):
        line = raw.split("#", 1)[0].strip()
        head = re.fullmatch(r"\[\s*([^\[\]]+?)\s*\]", line)
        if head:
            section = head.group(1)
            where.setdefault((section, ""), n)
            continue
        key = re.match(r"([A-Za-z0-9_\-]+|\"[^\"]*\")\s*=", line)
        if key:
            where.setdefault((section, key.group(1).strip('"')), n)
    return where


def read_user_toml(path: Path, label: str, kind: str, hint: str):
    """A user's TOML file of `kind` read: (its data, at(section, key) naming the file as
    `label` and the key's line, for messages). An InputError naming the file for one that
    cannot be read, is not UTF-8 or TOML, or is of another kind (hint: what writes one)."""
    try:
        text = Path(path).read_text()
        data = tomllib.loads(text)
    except OSError as e:
        raise InputError(f"{label}: cannot be read ({e.strerror})") from None
    except UnicodeDecodeError as e:
        raise InputError(f"{label}: not a UTF-8 TOML file ({e.reason})") from None
    except tomllib.TOMLDecodeError as e:
        raise InputError(f"{label}: not a TOML file ({e})") from None
    lines = _key_lines(text)

    def at(section, key=""):
        n = lines.get((section, key))
        return label + (f", line {n}" if n else "")

    if data.get("kind") != kind:
        raise InputError(f'{at("", "kind")}: kind must be "{kind}", not {data.get("kind")!r} ({hint})')
    return data, at


def read_system_file(path) -> SystemSpec:
    """The SystemSpec a file says; an InputError naming the file, line, key, value and range
    for anything else (module notes)."""
    path = Path(path)
    data, at = read_user_toml(path, f"--system-file {path}", FILE_KIND, "turboelectric config dump writes a system file")
    sections = {*FIELDS, "maps"}
    for key in data:
        if key != "kind" and key not in sections:
            where = at(key) if isinstance(data[key], dict) else at("", key)  # a [table] or a bare key
            raise InputError(f"{where}: unknown section or key {key!r}{did_you_mean(key, sections)} "
                             f"(the sections are {', '.join(sorted(sections))})")
        if key != "kind" and not isinstance(data[key], dict):
            raise InputError(f"{at('', key)}: {key} must be a [{key}] table")
    spec = SystemSpec()
    changes = {}
    for section, fields in FIELDS.items():
        given = data.get(section, {})
        for key in given:
            if key not in fields:
                raise InputError(f"{at(section, key)}: unknown key {section}.{key}{did_you_mean(key, fields)} "
                                 f"(the keys of [{section}] are {', '.join(fields)})")
        values = {}
        for key, v in given.items():
            fd = fields[key]
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise InputError(f"{at(section, key)}: {section}.{key} = {v!r} is not a finite number "
                                 f"[{fd.unit}] within {fd.lo:g}..{fd.hi:g}")
            if not fd.lo <= v <= fd.hi:
                raise InputError(f"{at(section, key)}: {section}.{key} = {v!r} [{fd.unit}] is outside its range "
                                 f"{fd.lo:g}..{fd.hi:g} ({fd.note})")
            values[key] = float(v)
        changes[section] = dataclasses.replace(getattr(spec, section), **values)
    changes["maps"] = _read_maps(data.get("maps", {}), path, at)
    return _checked(dataclasses.replace(spec, **changes), at)


def _read_maps(given: dict, path: Path, at) -> MapFiles:
    for key in given:
        if key not in _MAP_ROLES:
            raise InputError(f"{at('maps', key)}: unknown key maps.{key}{did_you_mean(key, _MAP_ROLES)} "
                             f"(the keys of [maps] are {', '.join(_MAP_ROLES)})")
    files = {}
    for role, v in given.items():
        if not isinstance(v, str) or not v:
            raise InputError(f'{at("maps", role)}: maps.{role} = {v!r} is not "{EMBEDDED}" or a map file name')
        if v != EMBEDDED:
            where = (path.parent / v).resolve()
            if not where.is_file():
                raise InputError(f"{at('maps', role)}: maps.{role} = {v!r} names {where}, which does not exist")
            v = str(where)
        files[role] = v
    return MapFiles(**files)


def _checked(spec: SystemSpec, at) -> SystemSpec:
    """What no single range can say: the flows bled off the HPC exit must leave a core; a
    battery has both an energy and a power or neither, a SOC window and a cell's voltages
    in order."""
    g = spec.gtf
    bled = g.cool_HPT_inlet + g.cool_HPT_exit + g.bleed_LPT_exit + g.customer_bleed
    if bled >= 0.5:
        raise InputError(f"{at('gtf')}: the HPC exit bleeds add up to {bled:g} of its flow (cool_HPT_inlet + "
                         "cool_HPT_exit + bleed_LPT_exit + customer_bleed), which must stay below 0.5")
    b = spec.battery
    if (b.energy_kWh == 0.0) != (b.power_kW == 0.0):
        raise InputError(f"{at('battery')}: battery.energy_kWh = {b.energy_kWh:g} and battery.power_kW = "
                         f"{b.power_kW:g}: give both (a battery) or neither (0 and 0, none)")
    if not b.SOC_min < b.SOC_max:
        raise InputError(f"{at('battery', 'SOC_min')}: battery.SOC_min = {b.SOC_min:g} must lie below "
                         f"battery.SOC_max = {b.SOC_max:g}")
    for key in ("ems_SOC_initial", "ems_SOC_target"):
        v = getattr(b, key)
        if not b.SOC_min < v <= b.SOC_max:
            raise InputError(f"{at('battery', key)}: battery.{key} = {v:g} must lie within the SOC window "
                             f"(SOC_min {b.SOC_min:g}, SOC_max {b.SOC_max:g}]")
    lm = spec.limits
    if not lm.RU_band_low < lm.RU_band_high:
        # the line of whichever of the two the file gives
        given = [at("limits", k) for k in ("RU_band_low", "RU_band_high")]
        where = next((w for w in given if ", line " in w), at("limits"))
        raise InputError(f"{where}: limits.RU_band_low = {lm.RU_band_low:g} must lie below "
                         f"limits.RU_band_high = {lm.RU_band_high:g}")
    if not b.cell_V_min < b.cell_V_nominal < b.cell_V_max:
        raise InputError(f"{at('battery', 'cell_V_nominal')}: the cell's voltages must rise cell_V_min < "
                         f"cell_V_nominal < cell_V_max, not {b.cell_V_min:g}, {b.cell_V_nominal:g}, {b.cell_V_max:g}")
    return spec


def did_you_mean(key: str, choices) -> str:
    close = difflib.get_close_matches(key, list(choices), n=1)
    return f" (did you mean {close[0]!r}?)" if close else ""


def spec_differences(spec: SystemSpec, base: SystemSpec = SystemSpec()) -> list[str]:
    """Each input where `spec` differs from `base`, as 'section.key: base -> value'."""
    out = []
    for section in (*FIELDS, "maps"):
        a, b = getattr(base, section), getattr(spec, section)
        for f in dataclasses.fields(a):
            if getattr(a, f.name) != getattr(b, f.name):
                out.append(f"{section}.{f.name}: {getattr(a, f.name)!r} -> {getattr(b, f.name)!r}")
    return out
