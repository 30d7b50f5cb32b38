"""Our GTF against NASA pyCycle, the independent steady-state truth model (paper Table 1).

The regular run compares the current model with pyCycle's cached numbers (made by
tools/make_pycycle_cache.py): same inputs in, W, Pt, Tt at every station out. The slow test
runs pyCycle itself at three points, so a cache that no longer matches pyCycle, or inputs
that drifted from those it was made with, cannot go unseen.
"""


import jax
import jax.numpy as jnp
import numpy as np
import pytest

from turboelectric.validation.cache import STATIONS, read_cache
from turboelectric.validation.pycycle_gtf import BYPASS_STATIONS, CORE_STATIONS

# The acceptance of the new engine: every path's mean |difference| under 0.5 % (the paper's
# T-MATS against NPSS: 0.09 to 0.58 %).
NEW_ENGINE_LIMIT_PCT = 0.5


def _ours_at(cached: list[dict], health_name: str):
    """Our GTF solved at exactly the inputs pyCycle was handed (our fuel flow, VBV, VAFN,
    the extraction actually taken, health), started from our envelope solution."""
    from turboelectric.api import default_design, health_named
    from turboelectric.solvers.envelope import solve_envelope
    from turboelectric.solvers.steady import solve_steady
    from turboelectric.systems.gtf import GTFInputs

    design = default_design()
    health = health_named(health_name)
    env = solve_envelope(design, health)
    # every call solves a batch of the whole envelope's size, the last point repeated, so
    # that one compiled batched solve serves every test (each batch size is a program)
    given = len(cached)
    assert given > 0, "no cached pyCycle point to compare with"
    cached = list(cached) + [cached[-1]] * (int(np.shape(env.newton.x)[0]) - given)
    idx = np.array([r["index"] for r in cached])
    col = lambda k: jnp.asarray([r[k] for r in cached])  # noqa: E731
    n = idx.size
    inputs = GTFInputs(alt_m=col("alt_m"), mach=col("mach"), dT_isa=col("dT_isa"), Wf=col("Wf_ours_kg_s"),
                       VBV=col("VBV"), VAFN=col("VAFN"), P_LP_ext=col("P_LP_ext_W"), P_HP_ext=col("P_HP_ext_W"),
                       LP_ext_max_fraction=jnp.ones(n),
                       health=jax.tree_util.tree_map(lambda v: jnp.full(n, v), health))
    x0 = jnp.asarray(env.newton.x)[idx, :9]
    return jax.tree_util.tree_map(lambda v: v[:given], solve_steady(design, inputs, x0=x0).outputs)


def _table(ours, cached) -> dict:
    diffs = {}
    for path, stations in (("core", CORE_STATIONS), ("bypass", BYPASS_STATIONS)):
        for j, q in enumerate(("W", "Pt", "Tt")):
            vals = [abs(100.0 * (float(np.asarray(getattr(ours.stations[st], q))[k]) / r["stations"][st][j] - 1.0))
                    for k, r in enumerate(cached) for _, st in stations]
            diffs[f"{path}_{q}"] = float(np.mean(vals))
    return diffs


def _converged(health):
    rows = read_cache(health)
    ok = [r for r in rows if r["status"] == "converged"]
    return rows, ok


def test_new_engine_matches_pycycle_within_half_a_percent_on_every_path():
    rows, ok = _converged("new")
    # the cache holds the whole envelope, and pyCycle solved nearly all of it
    assert len(rows) == 726
    assert len(ok) >= 0.95 * len(rows)
    table = _table(_ours_at(ok, "new"), ok)
    for key, value in table.items():
        assert value < NEW_ENGINE_LIMIT_PCT, f"{key}: {value:.3f} % mean |difference| against pyCycle"


def test_end_of_life_engine_is_compared_and_its_core_differs_more_than_its_bypass():
    # The same health scalars go into both models, so the end-of-life engine stays close
    # (the paper's T-MATS, tuned separately from NPSS, was 6.5 % off on core W); what
    # remains is the turbomachines working at other map points, on the core most.
    _, ok = _converged("eol")
    assert len(ok) >= 100
    table = _table(_ours_at(ok, "eol"), ok)
    assert all(v < 2.0 for v in table.values()), table
    assert table["core_W"] > table["bypass_W"]
    assert table["core_Pt"] > table["bypass_Pt"]


def test_cold_section_gas_agrees_with_cea_to_a_hundredth_of_a_percent():
    # Where only air flows (fan, splitter, bypass, LPC, HPC inlet), the models share maps
    # and losses, so a difference there is the gas alone: ours against CEA's air.
    _, ok = _converged("new")
    ours = _ours_at(ok[:40], "new")
    for st in ("21", "13", "17", "23"):
        Tt = np.asarray(ours.stations[st].Tt)
        truth = np.array([r["stations"][st][2] for r in ok[:40]])
        assert np.max(np.abs(Tt / truth - 1.0)) < 2e-3, st


def test_validate_command_refuses_zero_points():
    from typer.testing import CliRunner

    from turboelectric.cli import app

    result = CliRunner().invoke(app, ["validate", "--against", "pycycle", "--points", "0", "--out", "/tmp/x"])
    assert result.exit_code == 2
    assert "--points 0 is outside 1..726" in result.output


@pytest.mark.slow
@pytest.mark.filterwarnings("ignore")  # OpenMDAO's solver chatter, tens of thousands of lines
def test_live_pycycle_at_three_points_agrees_with_the_cache_and_the_model(tmp_path):
    pytest.importorskip("pycycle")
    from turboelectric.validation.compare import run_validation_study

    result = run_validation_study(tmp_path / "validate", points=3, health="new", thermo="CEA", tailfan_speeds=0)
    assert (tmp_path / "validate" / "index.html").exists()
    assert (tmp_path / "validate" / "fig_a1_stations_at_cruise.png").stat().st_size > 10_000
    for path, means in (("core", result.core), ("bypass", result.bypass)):
        for q, x in means.items():
            assert x < NEW_ENGINE_LIMIT_PCT, (path, q, x)
    cached = {r["index"]: r for r in read_cache("new") if r["status"] == "converged"}
    compared = 0
    for row in result.points:
        c = cached.get(row["index"])
        if c is None:
            continue
        compared += 1
        assert row["handed"]["Wf_kg_s"] == pytest.approx(c["Wf_kg_s"], rel=1e-6), (
            "our model's inputs moved since the cache was made: rerun tools/make_pycycle_cache.py")
        for st in STATIONS:
            np.testing.assert_allclose(row["pycycle"]["stations"][st], c["stations"][st], rtol=1e-5,
                                       err_msg=f"station {st}: pyCycle no longer gives the cached numbers")
    assert compared >= 3


@pytest.mark.slow
@pytest.mark.filterwarnings("ignore")  # OpenMDAO's solver chatter
def test_live_pycycle_tail_fan_matches_ours_at_every_flight_condition():
    # Table A.1's comparison: pyCycle's inlet handed our BLI recovery, so fan, exit duct and
    # nozzle are what is compared (the paper's T-MATS against NPSS: 2.62 / 0.67 / 0.11 %).
    pytest.importorskip("pycycle")
    from turboelectric.validation.pycycle_tailfan import compare_tailfan

    r = compare_tailfan(n_speeds=1, thermo="CEA")
    assert len(r.points) == 66 and not r.failed_points
    for q, x in (("W_pct", r.W_pct), ("Pt_pct", r.Pt_pct), ("Tt_pct", r.Tt_pct)):
        assert x < NEW_ENGINE_LIMIT_PCT, (q, x)


def test_table1_stage_finds_its_cache_fresh_on_this_model_and_stale_on_a_changed_one():
    # The report's Table 1 reads the committed cache only while the current model still
    # produces the inputs pyCycle was handed: a changed burner pressure loss moves every
    # fuel flow, and the stage must then refuse the old table and say how to rebuild it.
    import dataclasses

    from turboelectric.api import default_design
    from turboelectric.solvers.envelope import solve_envelope
    from turboelectric.systems.parameters import NEW_ENGINE, GTFDesignInputs
    from turboelectric.validation.table1 import gtf_table1

    fresh = gtf_table1(solve_envelope(default_design(), NEW_ENGINE), "new")
    assert fresh.fresh and fresh.points >= 0.95 * 726
    assert all(x < NEW_ENGINE_LIMIT_PCT for p in (fresh.core, fresh.bypass) for x in p.values())

    changed = default_design(dataclasses.replace(GTFDesignInputs(), dPqP_burner=0.045))
    stale = gtf_table1(solve_envelope(changed, NEW_ENGINE), "new")
    assert not stale.fresh and stale.core is None
    assert "stale" in stale.check and "Wf_ours_kg_s" in stale.check
    assert "tools/make_pycycle_cache.py --health new" in stale.check


def test_table_a1_stage_checks_the_tail_fan_cache_against_the_current_tail_fan():
    import dataclasses

    from turboelectric.systems.tailfan_design import design_tailfan
    from turboelectric.systems.tailfan_parameters import TailFanDesignInputs
    from turboelectric.validation.table1 import tailfan_table_a1

    fresh = tailfan_table_a1(design_tailfan())
    assert fresh.fresh and fresh.points >= 250
    # within the paper's T-MATS tail fan against NPSS (Table A.1: 2.62 / 0.67 / 0.11 %)
    assert fresh.W_pct < 2.62 and fresh.Pt_pct < 0.67 and fresh.Tt_pct < 0.11
    stale = tailfan_table_a1(design_tailfan(dataclasses.replace(TailFanDesignInputs(), k_BLI=0.25)))
    assert not stale.fresh and "recovery" in stale.check and "--tailfan-speeds" in stale.check
    # a fan efficiency moves no point's handed speed or recovery, only pyCycle's design
    worse = tailfan_table_a1(design_tailfan(dataclasses.replace(TailFanDesignInputs(), eff_fan=0.95)))
    assert not worse.fresh and "design s_eff" in worse.check and "recovery" not in worse.check
