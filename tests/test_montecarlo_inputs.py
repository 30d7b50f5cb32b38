"""The Monte Carlo study's inputs (studies.montecarlo_inputs): a seed draws the same cases,
the random stream's first cases do not depend on the case count, the Sobol points are
balanced, the drawn distributions are the spec's (checked against the spec's numbers, not
against a previous run), the health a case gives is new at zero wear and END_OF_LIFE at
full wear, and the study file round-trips and refuses a bad file naming line, key, value
and range."""

import dataclasses
import math

import numpy as np
import pytest

from turboelectric.components.health import TurbomachineHealth
from turboelectric.errors import InputError
from turboelectric.studies.montecarlo_inputs import (COMPONENTS, SCALARS, STUDY_FILE_KIND, FleetSamples,
                                                     MonteCarloSpec, draw_samples, dump_study_file,
                                                     read_study_file)
from turboelectric.systems.parameters import END_OF_LIFE, NEW_ENGINE, GTFHealth, HealthSets
from turboelectric.units import FT


def _fields(s: FleetSamples) -> dict:
    return {f.name: getattr(s, f.name) for f in dataclasses.fields(s)}


def _same(a: FleetSamples, b: FleetSamples) -> bool:
    return all(np.array_equal(x, y) for x, y in zip(_fields(a).values(), _fields(b).values()))


def test_the_names_are_the_components_then_flow_and_efficiency():
    assert COMPONENTS == ("fan", "lpc", "hpc", "hpt", "lpt")
    assert SCALARS == ("fan_flow", "fan_eff", "lpc_flow", "lpc_eff", "hpc_flow", "hpc_eff",
                       "hpt_flow", "hpt_eff", "lpt_flow", "lpt_eff")
    spec = MonteCarloSpec()
    assert hash(spec) == hash(MonteCarloSpec())
    assert spec.elevation_high_m == pytest.approx(2438.4)  # 8,000 ft
    for s in SCALARS:
        assert 0.002 <= getattr(spec, f"{s}_sd") <= 0.005


@pytest.mark.parametrize("sampling", ["random", "sobol"])
def test_a_seed_draws_the_same_cases_and_another_seed_others(sampling):
    a = draw_samples(MonteCarloSpec(sampling=sampling), 200)
    b = draw_samples(MonteCarloSpec(sampling=sampling), 200)
    c = draw_samples(MonteCarloSpec(sampling=sampling, seed=7), 200)
    assert _same(a, b)
    for x, y in zip(_fields(a).values(), _fields(c).values()):
        assert not np.any(x == y)


def test_the_random_stream_s_first_cases_do_not_depend_on_the_count():
    short = draw_samples(MonteCarloSpec(), 100)
    long = draw_samples(MonteCarloSpec(), 1000)
    assert long.n == 1000 and short.n == 100
    assert _same(short, long.take(slice(0, 100)))
    assert _same(short, long.take(np.arange(100)))


def _balanced(u: np.ndarray, bins=16) -> bool:
    return bool(np.all(np.bincount(np.floor(u * bins).astype(int), minlength=bins) == len(u) // bins))


def test_sobol_marginals_are_balanced_and_random_ones_are_not():
    spec = MonteCarloSpec(sampling="sobol")
    s = draw_samples(spec, 1024)
    r = draw_samples(MonteCarloSpec(), 1024)
    from scipy.special import ndtr

    def uniforms(x: FleetSamples):
        # back to the standard uniforms: the uniform draws by their range, a flow deviation
        # (the first of its Cholesky pair, so a plain normal) through the normal CDF
        out = [x.wear[:, 0], x.wear[:, 1], (x.dT_isa_K + 30.0) / 65.0, x.elevation_m / spec.elevation_high_m]
        return out + [ndtr(getattr(x, f"{c}_flow")[:, e] / spec.sd(f"{c}_flow")) for c in COMPONENTS for e in (0, 1)]

    assert all(_balanced(u) for u in uniforms(s))
    assert not any(_balanced(u) for u in uniforms(r))
    assert not np.array_equal(s.wear, r.wear)


def test_a_count_other_than_a_power_of_two_draws_sobol_points_without_a_warning(recwarn):
    s = draw_samples(MonteCarloSpec(sampling="sobol"), 1000)
    assert s.n == 1000 and not [w for w in recwarn if "Sobol" in str(w.message)]
    assert _same(s.take(slice(0, 512)), draw_samples(MonteCarloSpec(sampling="sobol"), 512))


@pytest.mark.parametrize("n", [0, -3, 2.0, True, "10"])
def test_a_case_count_that_is_not_a_positive_integer_is_refused(n):
    with pytest.raises(InputError, match="number of Monte Carlo cases"):
        draw_samples(MonteCarloSpec(), n)


@pytest.fixture(scope="module")
def many():
    return draw_samples(MonteCarloSpec(), 20000)


def test_each_scatter_has_the_spec_s_sd_and_correlation_and_the_engines_are_independent(many):
    spec = MonteCarloSpec()
    for s in SCALARS:
        for e in (0, 1):
            assert np.std(getattr(many, s)[:, e], ddof=1) == pytest.approx(spec.sd(s), rel=0.03), (s, e)
            assert abs(np.mean(getattr(many, s)[:, e])) < 4 * spec.sd(s) / math.sqrt(many.n)
        engines = np.corrcoef(getattr(many, s)[:, 0], getattr(many, s)[:, 1])[0, 1]
        assert abs(engines) < 0.03, s
    for c in COMPONENTS:
        for e in (0, 1):
            r = np.corrcoef(getattr(many, f"{c}_flow")[:, e], getattr(many, f"{c}_eff")[:, e])[0, 1]
            assert r == pytest.approx(spec.corr(c), abs=0.03), (c, e)
    # across components there is no correlation
    assert abs(np.corrcoef(many.fan_flow[:, 0], many.hpc_eff[:, 0])[0, 1]) < 0.03


def test_wear_and_the_day_are_uniform_in_their_ranges(many):
    spec = MonteCarloSpec()
    for lo, hi, x in ((spec.wear_low, spec.wear_high, many.wear[:, 0]),
                      (spec.wear_low, spec.wear_high, many.wear[:, 1]),
                      (spec.dT_isa_low_K, spec.dT_isa_high_K, many.dT_isa_K),
                      (spec.elevation_low_m, spec.elevation_high_m, many.elevation_m)):
        assert lo <= x.min() and x.max() <= hi
        assert np.mean(x) == pytest.approx(0.5 * (lo + hi), abs=0.01 * (hi - lo))
        # a uniform's standard deviation is its width over sqrt(12)
        assert np.std(x) == pytest.approx((hi - lo) / math.sqrt(12.0), rel=0.02)
    assert abs(np.corrcoef(many.wear[:, 0], many.wear[:, 1])[0, 1]) < 0.03
    assert abs(np.corrcoef(many.dT_isa_K, many.elevation_m)[0, 1]) < 0.03
    narrow = draw_samples(MonteCarloSpec(wear_low=0.2, wear_high=0.3, dT_isa_low_K=10.0, dT_isa_high_K=10.0), 500)
    assert narrow.wear.min() >= 0.2 and narrow.wear.max() <= 0.3 and np.all(narrow.dT_isa_K == 10.0)


def _by_hand(wear: float, deviation: float, n=3) -> FleetSamples:
    return FleetSamples(wear=np.full((n, 2), wear), dT_isa_K=np.zeros(n), elevation_m=np.zeros(n),
                        **{s: np.full((n, 2), deviation) for s in SCALARS})


def test_no_wear_is_a_new_engine_full_wear_end_of_life_and_the_deviation_adds():
    for engine in _by_hand(0.0, 0.0).health():
        for c in COMPONENTS:
            new = getattr(NEW_ENGINE, c)
            assert np.all(getattr(engine, c).flow == new.flow) and np.all(getattr(engine, c).eff == new.eff)
    for engine in _by_hand(1.0, 0.0).health():
        for c in COMPONENTS:
            eol = getattr(END_OF_LIFE, c)
            assert np.all(getattr(engine, c).flow == eol.flow) and np.all(getattr(engine, c).eff == eol.eff)
            assert getattr(engine, c).flow.shape == (3,)
    half = _by_hand(0.5, 0.002)
    gtf1, _ = half.health()
    assert np.allclose(gtf1.hpc.eff, 1.0 + 0.5 * (END_OF_LIFE.hpc.eff - 1.0) + 0.002, rtol=0, atol=1e-15)
    other = _by_hand(1.0, 0.0).health(HealthSets(eol=END_OF_LIFE.__class__(hpt=TurbomachineHealth(flow=1.05, eff=0.9))))
    assert np.all(other[1].hpt.flow == 1.05) and np.all(other[1].fan.eff == 1.0)
    # a system whose new engine is not the map as designed (a system file's [health_new]):
    # the wear runs from its new health to its end of life
    sets = HealthSets(new=GTFHealth(hpc=TurbomachineHealth(flow=1.0, eff=0.99)))
    new_gtf1, _ = _by_hand(0.0, 0.0).health(sets)
    worn_gtf1, _ = _by_hand(1.0, 0.0).health(sets)
    half_gtf1, _ = _by_hand(0.5, 0.0).health(sets)
    assert np.all(new_gtf1.hpc.eff == 0.99) and np.all(worn_gtf1.hpc.eff == END_OF_LIFE.hpc.eff)
    assert np.allclose(half_gtf1.hpc.eff, 0.5 * (0.99 + END_OF_LIFE.hpc.eff), rtol=0, atol=1e-15)
    cols = half.columns()
    assert np.allclose(cols["GTF1_hpc_eff"], gtf1.hpc.eff) and np.all(cols["wear_GTF2"] == 0.5)
    assert list(cols)[:3] == ["wear_GTF1", "wear_GTF2", "GTF1_fan_flow"] and "elevation_ft" in cols


def test_the_regression_inputs_are_the_independent_draws_and_the_day(many):
    inputs = many.regression_inputs()
    assert tuple(inputs) == many.input_names and len(inputs) == 24
    assert inputs["dT_isa_K"] is many.dT_isa_K and inputs["elevation_m"] is many.elevation_m
    assert np.array_equal(inputs["wear_GTF2"], many.wear[:, 1])
    assert np.array_equal(inputs["GTF2_lpt_eff_scatter"], many.lpt_eff[:, 1])
    # drawn independently: no two inputs correlated beyond sampling noise (20,000 cases),
    # except each component's flow with its efficiency, correlated by the spec
    r = np.corrcoef(np.stack(list(inputs.values())))
    names = list(inputs)
    for i in range(len(names)):
        for j in range(i):
            a, b = names[i].rsplit("_", 2)[0], names[j].rsplit("_", 2)[0]
            if not (a == b and names[i].endswith("_scatter")):
                assert abs(r[i, j]) < 0.03, (names[i], names[j])
    gtf1, gtf2 = many.health()
    cols = many.columns()
    assert np.array_equal(cols["GTF2_lpt_eff"], gtf2.lpt.eff) and np.array_equal(cols["GTF1_fan_flow"], gtf1.fan.flow)
    assert np.allclose(cols["elevation_ft"] * FT, many.elevation_m)


def test_the_samples_are_read_only_and_a_bad_shape_is_refused():
    s = _by_hand(0.5, 0.0)
    with pytest.raises(ValueError):
        s.wear[0, 0] = 1.0
    with pytest.raises(InputError, match="shape"):
        FleetSamples(**(_fields(s) | {"wear": np.zeros(3)}))


@pytest.mark.parametrize("change", [{"hpc_eff_sd": 0.06}, {"fan_corr": 0.995}, {"wear_low": 0.8, "wear_high": 0.5},
                                    {"elevation_high_m": 10001.0 * FT}, {"dT_isa_high_K": 41.0},
                                    {"sampling": "halton"}, {"seed": -1}, {"lpt_eff_sd": math.nan}])
def test_a_spec_out_of_range_is_refused(change):
    with pytest.raises(InputError, match=next(iter(change))):
        MonteCarloSpec(**change)


# --- the study file


def _write(tmp_path, text, name="study.toml"):
    path = tmp_path / name
    path.write_text(text)
    return path


def test_the_dump_reads_back_to_an_equal_spec(tmp_path):
    for spec in (MonteCarloSpec(), MonteCarloSpec(seed=3, sampling="sobol", hpc_eff_sd=0.0071, hpt_corr=-0.3,
                                                  wear_low=0.25, dT_isa_low_K=-12.5, elevation_low_m=1234.567,
                                                  elevation_high_m=3000.0)):
        text = dump_study_file(spec)
        assert f'kind = "{STUDY_FILE_KIND}"' in text
        assert read_study_file(_write(tmp_path, text)) == spec
    # every value line says its unit, its range and a meaning
    for line in dump_study_file().splitlines():
        if "=" in line and not line.startswith(("#", "kind")):
            assert "# [" in line and ";" in line, line
            assert ".." in line or line.startswith("sampling"), line
    assert "elevation_high_ft = 8000.0" in dump_study_file()


def test_a_key_left_out_keeps_its_default(tmp_path):
    path = _write(tmp_path, f'kind = "{STUDY_FILE_KIND}"\n[scatter]\nhpc_eff_sd = 0.01\n[ambient]\n'
                            'elevation_high_ft = 5000\n')
    assert read_study_file(path) == MonteCarloSpec(hpc_eff_sd=0.01, elevation_high_m=5000 * FT)
    assert read_study_file(_write(tmp_path, f'kind = "{STUDY_FILE_KIND}"\n')) == MonteCarloSpec()


def _line_of(text: str, start: str) -> int:
    return next(i for i, line in enumerate(text.splitlines(), 1) if line.startswith(start))


def test_a_typo_names_the_line_and_suggests_the_key(tmp_path):
    text = dump_study_file().replace("hpc_eff_sd =", "hpc_ef_sd =")
    with pytest.raises(InputError) as e:
        read_study_file(_write(tmp_path, text))
    assert f"line {_line_of(text, 'hpc_ef_sd')}" in str(e.value) and "'hpc_eff_sd'" in str(e.value)
    text = dump_study_file().replace("[scatter]", "[scater]")
    with pytest.raises(InputError, match=r"unknown section.*'scater'.*did you mean 'scatter'"):
        read_study_file(_write(tmp_path, text))


def test_an_unknown_section_or_top_key_is_refused(tmp_path):
    with pytest.raises(InputError, match=r"line 2: unknown section or key 'engines'"):
        read_study_file(_write(tmp_path, f'kind = "{STUDY_FILE_KIND}"\n[engines]\nn = 2\n'))
    with pytest.raises(InputError, match=r"line 2: unknown section or key 'sede'.*did you mean 'seed'"):
        read_study_file(_write(tmp_path, f'kind = "{STUDY_FILE_KIND}"\nsede = 3\n'))


def test_a_value_out_of_range_names_the_file_line_key_value_and_range(tmp_path):
    text = dump_study_file().replace("elevation_high_ft = 8000.0", "elevation_high_ft = 12000.0")
    path = _write(tmp_path, text)
    with pytest.raises(InputError) as e:
        read_study_file(path)
    msg = str(e.value)
    for part in (str(path), f"line {_line_of(text, 'elevation_high_ft')}", "ambient.elevation_high_ft", "12000.0",
                 "0..10000", "[ft]"):
        assert part in msg, (part, msg)
    text = dump_study_file().replace("fan_corr = 0.5", "fan_corr = 1.0")
    with pytest.raises(InputError, match=r"correlation\.fan_corr = 1\.0 \[-\] is outside its range -0\.99\.\.0\.99"):
        read_study_file(_write(tmp_path, text))
    text = dump_study_file().replace("low = 0.0", "low = 0.9").replace("high = 1.0", "high = 0.4")
    with pytest.raises(InputError, match=rf"line {_line_of(text, 'high =')}: wear.low = 0.9 is above wear.high = 0.4"):
        read_study_file(_write(tmp_path, text))


@pytest.mark.parametrize("value", ["true", "nan", "inf", '"0.003"', "[0.003]"])
def test_a_value_that_is_not_a_finite_number_is_refused(tmp_path, value):
    text = dump_study_file().replace("lpc_flow_sd = 0.003", f"lpc_flow_sd = {value}")
    with pytest.raises(InputError, match=rf"line {_line_of(text, 'lpc_flow_sd')}: scatter\.lpc_flow_sd = .* is not a "
                                         r"finite number \[-\] within 0\.\.0\.05"):
        read_study_file(_write(tmp_path, text))


@pytest.mark.parametrize("line, match", [("seed = 1.5", "seed = 1.5 is not an integer"),
                                         ("seed = true", "seed = True is not an integer"),
                                         ("seed = -4", "seed = -4 is not an integer within"),
                                         ('sampling = "sobl"', "did you mean 'sobol'"),
                                         ("sampling = 1", "sampling = 1 is not one of")])
def test_a_bad_seed_or_sampling_is_refused(tmp_path, line, match):
    key = line.split(" ")[0]
    text = "\n".join(line if raw.startswith(f"{key} =") else raw for raw in dump_study_file().splitlines())
    with pytest.raises(InputError, match=rf"line {_line_of(text, key)}: .*{match}"):
        read_study_file(_write(tmp_path, text))


def test_a_file_of_another_kind_or_no_file_is_refused(tmp_path):
    text = dump_study_file().replace(STUDY_FILE_KIND, "turboelectric system")
    with pytest.raises(InputError, match=r"line 4: kind must be \"turboelectric monte carlo\""):
        read_study_file(_write(tmp_path, text))
    with pytest.raises(InputError, match="cannot be read"):
        read_study_file(tmp_path / "missing.toml")
    with pytest.raises(InputError, match="not a TOML file"):
        read_study_file(_write(tmp_path, "kind = \n"))
    with pytest.raises(InputError, match=r"scatter must be a \[scatter\] table"):
        read_study_file(_write(tmp_path, f'kind = "{STUDY_FILE_KIND}"\nscatter = 1\n'))
