"""Power split at cruise (paper Fig. 14): the thrust-matched sweep holds the baseline's
total thrust, has an interior TSFC optimum at both cruise Machs, and shows the paper's
trends (less extraction: more HPC margin and a cooler T40; more extraction: more LPC
margin); end of life burns more, better machines less."""

import numpy as np
import pytest

from turboelectric.studies.powersplit import run_sweeps
from turboelectric.units import FT

CONDITIONS = ((35000 * FT, 0.75), (35000 * FT, 0.80))


@pytest.fixture(scope="module")
def sweeps(system, ctrl):
    return run_sweeps(system, ctrl, CONDITIONS)


@pytest.mark.slow
def test_sweep_holds_the_baseline_thrust_and_has_an_interior_optimum(sweeps):
    for key, e in sweeps["nominal"].items():
        F0 = e["baseline"]["Fn_total_N"]
        assert len(e["rows"]) >= 15, key
        for r in e["rows"]:
            assert r["Fn_total_N"] == pytest.approx(F0, rel=1e-6)
        opt = e["optimum"]
        assert opt["interior"], key
        # a real saving, with less power taken from the GTFs (the paper: -0.5 %, 200 hp less)
        assert -3.0 < opt["TSFC_change_pct"] < 0.0 and opt["extraction_change_per_string_hp"] < 0.0, (key, opt)


@pytest.mark.slow
def test_extraction_trends_are_the_papers(sweeps):
    for key, e in sweeps["nominal"].items():
        rows = sorted(e["rows"], key=lambda r: r["GTF_P_LP_ext_W"])
        p = np.array([r["GTF_P_LP_ext_W"] for r in rows])

        def trend(k):
            # Spearman's rank correlation with the extraction: the trends are monotonic,
            # not linear (T40 bends up sharply at high extraction)
            v = np.array([r[k] for r in rows])
            return np.corrcoef(np.argsort(np.argsort(p)), np.argsort(np.argsort(v)))[0, 1]

        assert trend("GTF_SM_HPC_pct") < -0.95 and trend("GTF_T4_K") > 0.95 and trend("GTF_SM_LPC_pct") > 0.95, key


@pytest.mark.slow
def test_end_of_life_burns_more_and_better_machines_less(sweeps):
    for key in sweeps["nominal"]:
        assert sweeps["end_of_life"][key]["baseline_TSFC_vs_nominal_pct"] > 1.0
        assert sweeps["machines_0.98"][key]["baseline_TSFC_vs_nominal_pct"] < -0.5


@pytest.mark.slow
def test_gradient_optimum_agrees_with_the_sweep(sweeps):
    # L-BFGS-B on the implicit-function-theorem gradient lands within one sweep step of
    # the sweep's best lever, and its TSFC is no worse than the sweep's best point
    for case, by in sweeps.items():
        for key, e in by.items():
            g, o = e["gradient_optimum"], e["optimum"]
            assert abs(g["offset_vs_sweep_deg"]) <= 1.0, (case, key, g)
            assert g["TSFC_change_pct"] <= o["TSFC_change_pct"] + 1e-6, (case, key, g, o)
            assert g["GTF_within_max"], (case, key)


@pytest.mark.slow
def test_gradient_is_the_derivative_of_the_thrust_matched_tsfc(system, ctrl, sweeps):
    # the IFT gradient against a central difference of two converged thrust-matched solves
    from turboelectric.studies.powersplit import _tsfc_with_gradient
    from turboelectric.systems.parameters import NEW_ENGINE

    key, e = next(iter(sweeps["nominal"].items()))
    b = e["baseline"]
    import jax.numpy as jnp

    w0 = jnp.concatenate([jnp.asarray(e["baseline_z"]), jnp.atleast_1d(b["GTF_Nfc_pct"] / 100.0)])
    args = (system, ctrl, e["alt_m"], e["mach"], NEW_ENGINE, b["Fn_total_N"], w0)
    p, h = b["tailfan_PLA_deg"] - 2.5, 1e-3  # between grid nodes of the schedules
    T0 = b["TSFC_kg_per_N_s"]
    T, g, _, _ = _tsfc_with_gradient(*args, p, T0)
    Tp, Tm = (float(_tsfc_with_gradient(*args, p + s * h, T0)[0]) for s in (1.0, -1.0))
    assert float(g) == pytest.approx((Tp - Tm) / (2 * h), rel=1e-4)


@pytest.mark.slow
def test_better_machines_save_the_extraction_the_chain_efficiency_says(sweeps):
    # Table 2: generator and motor 0.96 each, the paper's better-machine case 0.98. At the
    # baseline both levers sit at the cruise PLA, so the tail fan turns the same way and
    # takes the same shaft power; each GTF's extraction is that power over its string's
    # chain efficiency, and only the two machines change (the cable is sized to its 0.996
    # at the rated motor power in each case, so it carries the same fraction of its rated
    # current and keeps the same efficiency). So the extractions stand in the ratio
    # (0.98 / 0.96)² exactly.
    chain_ratio = (0.98 / 0.96) ** 2
    # The fuel that saves: the shaft power no longer extracted over LHV times the core's
    # marginal thermal efficiency, which lies below the ideal Brayton cycle's at the design
    # OPR ≈ 53 (SPEC; γ = 1.4: 1 − 53^(−0.4/1.4) ≈ 0.68) and above a quarter. Jet-A's LHV
    # 43.2 MJ/kg (CRC Handbook of Aviation Fuel Properties).
    eta_ideal = 1.0 - 53.0 ** (-0.4 / 1.4)
    LHV = 43.2e6
    for key, better in sweeps["machines_0.98"].items():
        nominal = sweeps["nominal"][key]["baseline"]
        b = better["baseline"]
        assert nominal["GTF_P_LP_ext_W"] / b["GTF_P_LP_ext_W"] == pytest.approx(chain_ratio, rel=1e-6), key
        saved_W = 2.0 * (nominal["GTF_P_LP_ext_W"] - b["GTF_P_LP_ext_W"])
        saved_fuel = nominal["Wf_total_kg_s"] - b["Wf_total_kg_s"]
        assert saved_W / (eta_ideal * LHV) < saved_fuel < saved_W / (0.25 * LHV), (key, saved_W, saved_fuel)


@pytest.mark.slow
def test_the_optimum_saves_no_more_than_the_chain_losses_it_avoids(sweeps):
    # Turning the tail fan down moves shaft power off the strings: the fuel the optimum
    # saves is at most the electrical chain's losses on that power (Table 2: generator,
    # rectifier, cable, inverter, motor in series) burnt at the core's marginal efficiency,
    # since the GTF fan that takes the thrust over makes no more thrust per shaft watt
    # than the tail fan swallowing the fuselage's boundary layer (its benefit is what the
    # optimum gives up). The marginal efficiency is the one the better-machine case shows
    # at the same flight condition (test above): an independent pair of solves.
    eta_chain = 0.96 * 0.98 * 0.996 * 0.98 * 0.96
    LHV = 43.2e6
    for key, e in sweeps["nominal"].items():
        b = e["baseline"]
        best = min(e["rows"], key=lambda r: r["TSFC_kg_per_N_s"])
        better = sweeps["machines_0.98"][key]["baseline"]
        eta_marginal = (2.0 * (b["GTF_P_LP_ext_W"] - better["GTF_P_LP_ext_W"])
                        / ((b["Wf_total_kg_s"] - better["Wf_total_kg_s"]) * LHV))
        moved_W = 2.0 * (b["GTF_P_LP_ext_W"] - best["GTF_P_LP_ext_W"])
        saved = b["Wf_total_kg_s"] - best["Wf_total_kg_s"]
        assert moved_W > 0.0 and 0.0 < saved <= moved_W * (1.0 - eta_chain) / (eta_marginal * LHV), (key, saved)
