"""Flat, JSON-ready records of solved operating points, in SI with rpm for speeds."""

import numpy as np

from turboelectric.systems.gtf import GTFOutputs
from turboelectric.units import RAD_S_TO_RPM


def _pick(value, index):
    v = np.asarray(value)
    return float(v if index is None else v.reshape(-1)[index])


def gtf_point_record(out: GTFOutputs, index=None, *, stations=True) -> dict:
    """One operating point as a flat dict; `index` selects a point of a batched result."""
    p = lambda v: _pick(v, index)  # noqa: E731
    st2 = out.stations["2"]
    rec = {
        "Fn_N": p(out.Fn), "TSFC_kg_per_N_s": p(out.TSFC), "W_kg_s": p(st2.W), "Wf_kg_s": p(out.Wf),
        "BPR": p(out.BPR), "OPR": p(out.OPR), "T4_K": p(out.T4), "T41_K": p(out.T41), "EGT_K": p(out.EGT),
        "Ps3_Pa": p(out.Ps3), "N_fan_rpm": p(out.N_fan) * RAD_S_TO_RPM,
        "N_L_rpm": p(out.N_L) * RAD_S_TO_RPM, "N_H_rpm": p(out.N_H) * RAD_S_TO_RPM,
        "Nfc_pct": p(out.Nfc_pct), "SM_fan_pct": p(out.SM_fan), "SM_LPC_pct": p(out.SM_LPC),
        "SM_HPC_pct": p(out.SM_HPC), "PR_fan": p(out.PR_fan), "PR_LPC": p(out.PR_LPC),
        "PR_HPC": p(out.PR_HPC), "PR_HPT": p(out.PR_HPT), "PR_LPT": p(out.PR_LPT),
        "LP_extraction_W": p(out.P_LP_ext), "HP_extraction_W": p(out.P_HP_ext),
        "LP_extraction_fraction_of_LPT": p(out.P_LP_ext) / p(out.P_LPT),
        "P_LPT_W": p(out.P_LPT), "P_HPT_W": p(out.P_HPT), "W_VBV_kg_s": p(out.W_VBV),
        "Rline_fan": p(out.Rline_fan), "Rline_LPC": p(out.Rline_LPC), "Rline_HPC": p(out.Rline_HPC),
    }
    if stations:
        rec["stations"] = {name: {"W_kg_s": p(s.W), "Pt_Pa": p(s.Pt), "Tt_K": p(s.Tt)}
                           for name, s in out.stations.items()}
    return rec
