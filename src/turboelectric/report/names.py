"""One naming scheme for every column of every CSV and every key of every JSON the package
writes, and its check.

    [case_][subject_]quantity_unit

- `quantity` in the field's words: Fn, Wf, TSFC, Nfc, N_L, N_H, Nc, SM_LPC, SM_HPC, SM_fan,
  EGT, T4, Ps3, P_LP_ext, V_bus, t95, ...;
- `unit` last, from UNITS (pct for %, rpm for shaft speeds, kg_s for kg/s, kg_per_N_s for
  TSFC, Nm for N·m); a dimensionless ratio carries no unit and is one of DIMENSIONLESS
  (mach, BPR, VBV, PR_fan, Rline_HPC, ...); text columns are TEXT;
- `subject`, where a quantity belongs to one machine, comes first: GTF1_, GTF2_,
  tailfan_, string1_, motor2_ (SUBJECTS) — GTF1_SM_LPC_pct, never SM_LPC1_pct or
  SM_LPC_GTF1_pct;
- `case`, where one table holds several cases side by side, comes before everything
  (CASES): nominal_GTF1_SM_HPC_pct.

A statistic may follow the unit where a requirement is written that way (GM_dB_min, the
smallest gain margin: STATISTICS). In a JSON record a number may also take its unit from the key above it
("t95_s": {"GTF1": 2.1}). Shaft speeds are written in rpm, corrected speeds in percent of
design, everything else in SI.
"""

from __future__ import annotations

from turboelectric.units import RAD_S_TO_RPM

# no "min": in a name it reads as "minimum" (SM_LPC_min_pct), so minutes are written in s
UNITS = ("pct", "rpm", "K", "Pa", "N", "kg_s", "kg", "kg_per_N_s", "W", "kW", "V", "A", "s", "deg", "m",
         "ft", "nmi", "Nm", "hp", "J", "kWh", "MB", "MiB", "bytes", "Hz", "rad_s", "rad_s2", "dB",
         # compound units, written out so that a ratio is not read as its last factor
         "kg_s_per_Pa", "kg_s_per_pct", "kg_s_per_pct_s")
STATISTICS = ("min", "max", "median", "mean")
DIMENSIONLESS = ("mach", "BPR", "OPR", "VBV", "VAFN", "recovery", "PR_fan", "PR_LPC", "PR_HPC", "PR_HPT", "PR_LPT",
                 "Rline_fan", "Rline_LPC", "Rline_HPC", "LP_extraction_fraction_of_LPT", "residual_norm",
                 "iterations", "count", "points", "samples", "index", "connected", "string", "fraction", "cases",
                 "egt_raise", "nodes", "steps", "calls", "held", "failed", "feasible_points", "limiter_active",
                 "chord_iterations", "rel_err", "tol", "weight")
TEXT = ("case", "phase", "condition", "station", "regulator", "health", "kind", "profile", "thermo", "note",
        "finding", "study", "ours", "paper", "verdict", "what", "assumed", "quantity", "value")
SUBJECTS = ("GTF", "GTF1", "GTF2", "tailfan", "string1", "string2", "motor1", "motor2", "generator1", "generator2")
CASES = ("nominal", "deteriorated", "optimized", "mixed", "new", "eol", "powerflow", "detailed", "designed", "tuned")


def _has_unit(name: str) -> bool:
    head, _, last = name.rpartition("_")
    if head and last in STATISTICS:
        # a quantity must stand before the unit: N_max is the maximum of N, not newtons
        return any(head.endswith("_" + u) for u in UNITS)
    return any(name == u or name.endswith("_" + u) for u in UNITS)


def _is_dimensionless(name: str) -> bool:
    # count_rise_over_3s: a count of something that has a unit
    return name.startswith("count_") or any(name == d or name.endswith("_" + d) for d in DIMENSIONLESS)


def misplaced_subject(name: str) -> str | None:
    """Why `name` breaks the subject-first rule (None when it keeps it)."""
    tokens = name.split("_")
    first = 1 if tokens[0] in CASES else 0  # where a subject may stand
    lowered = {s.lower(): s for s in SUBJECTS}
    for k, token in enumerate(tokens):
        if k != first and token.lower() in lowered:
            return f"the machine ({lowered[token.lower()]}) must come first, before the quantity"
        if k == first and token.lower() in lowered and token not in SUBJECTS:
            return f"the machine is written {lowered[token.lower()]}"
    if "tail_fan" in name:
        return "the tail fan is written tailfan"
    # station numbers belong to T4, T41, Ps3: a digit glued to those is a station, not a machine
    for q in ("SM_LPC", "SM_HPC", "SM_fan", "N_L", "N_H", "EGT", "T4", "Ps3", "Fn", "Nfc", "Nc", "Wf", "TSFC"):
        for digit in "12":
            glued = f"{q}{digit}" in name and q not in ("T4", "Ps3")
            if glued or f"{q}_{digit}_" in name:
                return f"a machine number is glued to the quantity {q}; write GTF{digit}_{q}"
    if any(t.lower().startswith("nfc") and not t.startswith("Nfc") for t in tokens):
        return "the corrected fan speed is written Nfc"
    if any(t in CASES for t in tokens[first + 1:]) and tokens[first] in SUBJECTS:
        return "the case comes first, before the machine"
    return None


def name_problem(name: str, *, unit_above: bool = False) -> str | None:
    """Why a column or key `name` breaks the scheme (None when it keeps it). `unit_above`:
    a JSON key under a key that already carries the unit (a machine or case name)."""
    why = misplaced_subject(name)
    if why is not None:
        return f"{name}: {why}"
    tokens = name.split("_")
    while len(tokens) > 1 and tokens[0] in SUBJECTS + CASES:
        tokens = tokens[1:]  # GTF1_regulator is a text column of GTF1
    if unit_above or _has_unit(name) or _is_dimensionless(name) or "_".join(tokens) in TEXT:
        return None
    return f"{name}: no unit; end it with one of {', '.join(UNITS)} (or add it to DIMENSIONLESS if it has none)"


def json_problems(record, path: str = "", unit_above: bool = False) -> list[str]:
    """Every number in a JSON record whose key path carries no unit, and every key breaking
    the subject-first rule, as 'path: why'."""
    problems = []
    if isinstance(record, dict):
        for key, value in record.items():
            key = str(key)
            here = f"{path}.{key}" if path else key
            why = misplaced_subject(key)
            if why is not None:
                problems.append(f"{here}: {why}")
                continue
            carries = unit_above or _has_unit(key) or _is_dimensionless(key) or key in TEXT
            numbers = isinstance(value, list) and any(isinstance(v, (int, float)) and not isinstance(v, bool)
                                                      for v in value)
            if numbers and not carries:
                problems.append(f"{here}: {name_problem(key)}")
            elif isinstance(value, (dict, list)):
                problems += json_problems(value, here, carries)
            elif isinstance(value, (int, float)) and not isinstance(value, bool):
                why = name_problem(key, unit_above=unit_above)
                if why is not None:
                    problems.append(f"{here}: {why}")
    elif isinstance(record, list):
        for k, value in enumerate(record):
            problems += json_problems(value, f"{path}[{k}]", unit_above)
    return problems


# the closed loop's recorded signals (control.closed_loop.RECORDED, TAILFAN_RECORDED, in
# the model's SI) as written: (name with its unit, factor from the model's unit)
GTF_SIGNALS = {"Nfc_pct": ("Nfc_pct", 1.0), "N_L": ("N_L_rpm", RAD_S_TO_RPM), "N_H": ("N_H_rpm", RAD_S_TO_RPM),
               "Ps3": ("Ps3_Pa", 1.0), "EGT": ("EGT_K", 1.0), "T4": ("T4_K", 1.0), "SM_LPC": ("SM_LPC_pct", 1.0),
               "SM_HPC": ("SM_HPC_pct", 1.0), "SM_fan": ("SM_fan_pct", 1.0), "Fn": ("Fn_N", 1.0),
               "Wf": ("Wf_kg_s", 1.0), "P_LP_ext": ("P_LP_ext_W", 1.0)}
TAILFAN_SIGNALS = {"Nc_pct": ("Nc_pct", 1.0), "N": ("N_rpm", RAD_S_TO_RPM), "P_motors": ("P_shaft_W", 1.0),
                   "SM_fan": ("SM_fan_pct", 1.0), "Fn": ("Fn_N", 1.0)}
