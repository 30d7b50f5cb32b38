"""Maps layer: shipped data vs pyCycle, NPSS I/O, interpolation, lookups, scaling, stall margin."""

import importlib.util
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import turboelectric  # noqa: F401  (enables float64)
from turboelectric.maps import (
    MAP_NAMES,
    CompressorMap,
    MapFormatError,
    MapScalars,
    TurbineMap,
    compressor_lookup,
    compressor_scalars,
    format_npss_map,
    interp1d,
    interp2d,
    load_map,
    read_npss_map,
    scaled_compressor,
    scaled_turbine,
    stall_line,
    stall_margin_pct,
    surge_PR_at_Wc,
    turbine_lookup,
    turbine_scalars,
    write_npss_map,
)

REPO = Path(__file__).resolve().parents[1]
DATA = REPO / "src" / "turboelectric" / "maps" / "data"

PYCYCLE = {
    "fan": ("pycycle.maps.Fan_map", "FanMap"),
    "lpc": ("pycycle.maps.LPC_map", "LPCMap"),
    "hpc": ("pycycle.maps.HPC_map", "HPCMap"),
    "hpt": ("pycycle.maps.HPT_map", "HPTMap"),
    "lpt": ("pycycle.maps.LPT_map", "LPTMap"),
}
COMPRESSORS = ("fan", "lpc", "hpc")
TURBINES = ("hpt", "lpt")


def _pycycle(name):
    module = pytest.importorskip(PYCYCLE[name][0])
    return getattr(module, PYCYCLE[name][1])


def _alpha_slice(src):
    return int(np.flatnonzero(np.asarray(src.alphaMap) == src.defaults["alphaMap"])[0])


# --- shipped data: the independent source is pyCycle itself ----------------------------------


@pytest.mark.parametrize("name", COMPRESSORS)
def test_compressor_data_equals_pycycle(name):
    src, m = _pycycle(name), load_map(name)
    ia = _alpha_slice(src)
    assert isinstance(m, CompressorMap) and m.name == name
    np.testing.assert_array_equal(m.Nc, src.NcMap)
    np.testing.assert_array_equal(m.Rline, src.RlineMap)
    np.testing.assert_array_equal(m.Wc, src.WcMap[ia])
    np.testing.assert_array_equal(m.PR, src.PRmap[ia])
    np.testing.assert_array_equal(m.eff, src.effMap[ia])
    assert float(m.Rline_stall) == src.RlineStall
    assert float(m.NcMap_des) == src.defaults["NcMap"]
    assert float(m.RlineMap_des) == src.defaults["RlineMap"]
    assert "pyCycle" in m.provenance and "alphaMap = 0.0" in m.provenance


@pytest.mark.parametrize("name", TURBINES)
def test_turbine_data_equals_pycycle(name):
    src, m = _pycycle(name), load_map(name)
    ia = _alpha_slice(src)
    assert ia == 0 and src.defaults["alphaMap"] == 1.0  # the alpha = 2 slice is not used
    assert isinstance(m, TurbineMap) and m.name == name
    np.testing.assert_array_equal(m.Nc, src.NpMap)
    np.testing.assert_array_equal(m.PR, src.PRmap)
    np.testing.assert_array_equal(m.Wp, src.WpMap[ia])
    np.testing.assert_array_equal(m.eff, src.effMap[ia])
    assert float(m.NcMap_des) == src.defaults["NpMap"]
    assert float(m.PRmap_des) == src.defaults["PRmap"]


def test_data_files_are_what_the_converter_writes(tmp_path):
    pytest.importorskip("pycycle")
    spec = importlib.util.spec_from_file_location(
        "convert_pycycle_maps", REPO / "tools" / "convert_pycycle_maps.py")
    tool = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(tool)
    tool.main(["--out", str(tmp_path)])
    for name in MAP_NAMES:
        assert (tmp_path / f"{name}.map").read_text() == (DATA / f"{name}.map").read_text(), name
    assert "Apache License, Version 2.0" in (DATA / "NOTICE").read_text()


def test_load_map_is_cached_and_checks_names():
    assert load_map("fan") is load_map("fan")
    with pytest.raises(ValueError, match="unknown map 'ipc'"):
        load_map("ipc")


# --- NPSS reader / writer ---------------------------------------------------------------------


@pytest.mark.parametrize("name", MAP_NAMES)
def test_round_trip_shipped_maps(name, tmp_path):
    m = load_map(name)
    path = tmp_path / "x.map"
    write_npss_map(m, path, per_line=3)
    back = read_npss_map(path)
    assert type(back) is type(m) and back.name == m.name and back.provenance == m.provenance
    for leaf_a, leaf_b in zip(jax.tree_util.tree_leaves(m), jax.tree_util.tree_leaves(back)):
        np.testing.assert_array_equal(leaf_a, leaf_b)


def test_round_trip_awkward_numbers():
    rng = np.random.default_rng(3)
    Nc = np.array([1e-3, 0.5, 2.0, 7.5e2])
    PR = np.array([1.0, 1.0 + 1e-9, 3.0])
    Wp = rng.uniform(1e-7, 1e7, (4, 3))
    eff = rng.uniform(0.0, 1.0, (4, 3))
    m = TurbineMap("odd", Nc, PR, Wp, eff, NcMap_des=0.5, PRmap_des=2.5,
                   provenance="line one\nline two = with equals")
    back = read_npss_map(format_npss_map(m, alpha=1.0, comments=("free text", "")))
    np.testing.assert_array_equal(back.Wp, Wp)
    np.testing.assert_array_equal(back.Nc, Nc)
    np.testing.assert_array_equal(back.PR, PR)
    assert back.provenance == m.provenance and back.name == "odd"


HAND_WRITTEN = """\
//name = tiny
// RlineStall = 1.0
//provenance=by hand
/* a block comment
   over two lines, with { braces } that must be ignored */
NcMapDes = 1.0;  RlineMapDes = 2.0;   // design scalars outside any Subelement
alphaMapDes = 5;
Table TB_Wc(real alphaMap, real NcMap, real RlineMap) {
  alphaMap = 0 { NcMap = 0.5 { RlineMap = { 1, 2, 3 } WcMap = { 1.0e1, 1.1E+1, 12 } }
                 NcMap = 1.5 { RlineMap = { 1, 2, 3 } WcMap = { 20, 21, 22 }; } }
  alphaMap = 5 {
    NcMap = 0.5 { RlineMap = { 1, 2,
                               3 }
                  WcMap = { 11, 12,
                            13 } }
    NcMap = 1.5 { RlineMap = { 1, 2, 3 } WcMap = { 21, 22, 23 } }
  }
  NcMap.interp = "lagrange3";  RlineMap.extrap = "linear";
}
Table TB_PR(real NcMap, real RlineMap) {
  NcMap = 0.5 { RlineMap = { 1, 2, 3 } PRmap = { 1.5, 1.4, 1.3 } }
  NcMap = 1.5 { RlineMap = { 1, 2, 3 } PRmap = { 2.5, 2.4, 2.3 } }
}
Table TB_eff(real NcMap, real RlineMap) {
  NcMap = 0.5 { RlineMap = { 1, 2, 3 } effMap = { .8, .85, 8e-1 } }
  NcMap = 1.5 { RlineMap = { 1, 2, 3 } effMap = { 0.8, 0.85, 0.8 } }
}
"""


def test_reader_syntax_variants():
    m = read_npss_map(HAND_WRITTEN)
    # header keys with and without a space after the comment's slashes
    assert m.name == "tiny" and float(m.Rline_stall) == 1.0 and m.provenance == "by hand"
    np.testing.assert_array_equal(m.Wc, [[11, 12, 13], [21, 22, 23]])  # alphaMap = 5 slice
    np.testing.assert_array_equal(m.eff[0], [0.8, 0.85, 0.8])
    np.testing.assert_array_equal(m.PR[1], [2.5, 2.4, 2.3])


def _fan_lines():
    return (DATA / "fan.map").read_text().splitlines(keepends=True)


def _line_of(lines, needle, start=0):
    return next(k for k in range(start, len(lines)) if needle in lines[k])


def _expect_error(lines, lineno, *fragments):
    with pytest.raises(MapFormatError) as info:
        read_npss_map("".join(lines), source="bad.map")
    err = info.value
    assert err.source == "bad.map" and err.line == lineno, str(err)
    assert str(err).startswith(f"bad.map:{lineno}: ")
    for f in fragments:
        assert f in str(err), (f, str(err))


def test_malformed_non_number():
    lines = _fan_lines()
    k = _line_of(lines, "WcMap    = {")
    lines[k] = lines[k].replace("150.895", "150.8x95")
    _expect_error(lines, k + 1, "expected a number", "WcMap")


def test_malformed_bad_separator():
    lines = _fan_lines()
    k = _line_of(lines, "WcMap    = {")
    lines[k] = lines[k].replace("150.895,", "150.895;")
    _expect_error(lines, k + 1, "expected ',' or '}'")


def test_malformed_missing_closing_brace():
    lines = _fan_lines()
    k = _line_of(lines, "NcMap = 0.3 {")
    close = _line_of(lines, "      }", k)
    del lines[close]  # the next 'NcMap = 0.4 {' now appears inside the 0.3 block
    _expect_error(lines, close + 1, "expected '}'", f"opened at line {k + 1}", "'NcMap'")


def test_malformed_missing_opening_brace():
    lines = _fan_lines()
    k = _line_of(lines, "NcMap = 0.4 {")
    lines[k] = lines[k].replace("{", "")
    _expect_error(lines, k + 2, "expected '{'", f"'NcMap = 0.4' (line {k + 1})")


def test_malformed_extra_closing_brace():
    lines = _fan_lines()
    k = _line_of(lines, "RlineStall")
    lines[k] = lines[k].rstrip("\n") + " }\n"
    _expect_error(lines, len(lines), "unbalanced '}'")


def test_malformed_unbalanced_at_end_of_file():
    lines = _fan_lines()
    assert lines[-1].strip() == "}"
    del lines[-1]
    opener = _line_of(lines, "Subelement")
    _expect_error(lines, len(lines), "unexpected end of file", f"opened at line {opener + 1}")


def test_malformed_ragged_row():
    lines = _fan_lines()
    k = _line_of(lines, "WcMap    = {", _line_of(lines, "NcMap = 0.5 {"))
    lines[k] = lines[k].replace(" 265.64,", "")
    _expect_error(lines, k + 1, "'WcMap' has 10 values; expected 11")


def test_a_table_needs_speed_and_a_second_argument():
    a, b = HAND_WRITTEN.index("Table TB_PR"), HAND_WRITTEN.index("Table TB_eff")
    one_argument = "Table TB_PR(real NcMap) {\n  NcMap = { 0.5, 1.5 } PRmap = { 1.5, 2.5 }\n}\n"
    with pytest.raises(MapFormatError) as info:
        read_npss_map(HAND_WRITTEN[:a] + one_argument + HAND_WRITTEN[b:], source="t.map")
    assert str(info.value) == "t.map:20: table 'TB_PR' has 1 argument(s); expected at least 2 (speed and R-line/PR)"


def test_end_of_file_errors_name_the_last_line_with_or_without_a_final_newline():
    for text in ("x = 3;\ny = ", "x = 3;\ny = \n"):
        with pytest.raises(MapFormatError) as info:
            read_npss_map(text, source="t.map")
        assert str(info.value).startswith("t.map:2: "), str(info.value)


def test_a_stray_token_inside_a_block_is_named_with_the_block():
    # only '}' closes a block: any other punctuation where a breakpoint or a value belongs is an error
    cases = (("Table TB_PR(real NcMap, real RlineMap) {", "Table TB_PR(real NcMap, real RlineMap) { ;",
              "t.map:20: expected 'NcMap = <value> {' or '}' in table 'TB_PR' (opened at line 20), got ';'"),
             ("NcMap = 0.5 { RlineMap = { 1, 2, 3 } PRmap", "NcMap = 0.5 { , RlineMap = { 1, 2, 3 } PRmap",
              "t.map:21: expected 'RlineMap = { ... }' in block 'NcMap = 0.5' (opened at line 21), got ','"))
    for old, new, message in cases:
        with pytest.raises(MapFormatError) as info:
            read_npss_map(HAND_WRITTEN.replace(old, new), source="t.map")
        assert str(info.value) == message


def test_tables_of_one_map_must_share_their_axes():
    text = HAND_WRITTEN.replace("{ RlineMap = { 1, 2, 3 } PRmap", "{ RlineMap = { 1, 2, 4 } PRmap")
    with pytest.raises(MapFormatError) as info:
        read_npss_map(text, source="t.map")
    assert str(info.value) == ("t.map:21: table 'TB_PR' 'RlineMap' breakpoints differ from table 'TB_Wc''s; "
                               "expected identical axes")


def test_malformed_table_argument_list():
    # a stray token between two argument names is named, with the table it is in
    for stray in ("(", '"x"'):
        text = HAND_WRITTEN.replace("Table TB_PR(real NcMap, real RlineMap)", f"Table TB_PR(real NcMap {stray} real RlineMap)")
        with pytest.raises(MapFormatError) as info:
            read_npss_map(text, source="t.map")
        assert str(info.value) == f"t.map:20: expected ',' or ')' in the argument list of table 'TB_PR', got {stray!r}"
    # every argument is declared real
    with pytest.raises(MapFormatError) as info:
        read_npss_map(HAND_WRITTEN.replace("Table TB_PR(real NcMap", "Table TB_PR(string NcMap"), source="t.map")
    assert str(info.value) == "t.map:20: expected 'real' in the argument list of table 'TB_PR', got 'string'"


def test_malformed_non_rectilinear():
    lines = _fan_lines()
    k = _line_of(lines, "RlineMap = {", _line_of(lines, "NcMap = 0.5 {"))
    lines[k] = lines[k].replace(" 1.2,", " 1.25,")
    _expect_error(lines, k + 1, "differ", "rectilinear")


def test_malformed_non_monotone_axes():
    lines = _fan_lines()
    k = _line_of(lines, "NcMap = 0.4 {")
    lines[k] = lines[k].replace("0.4", "0.3")
    _expect_error(lines, k + 1, "strictly increasing", "'NcMap'", "expected a value above 0.3 (line 16), got 0.3")
    lines = _fan_lines()
    k = _line_of(lines, "RlineMap = {")
    lines[k] = lines[k].replace(" 1.4,", " 1.1,")
    # the message names the breakpoint out of order, its neighbour and its place in the list
    _expect_error(lines, k + 1, "strictly increasing", "'RlineMap'",
                  "expected a value above 1.2, got 1.1 (position 3)")


def test_malformed_missing_table_and_scalar():
    lines = _fan_lines()
    start = _line_of(lines, "Table TB_eff")
    end = len(lines) - 1  # the Subelement's closing brace stays
    _expect_error(lines[:start] + lines[end:], start + 1, "expected table(s) TB_Wc, TB_PR, TB_eff",
                  "found TB_Wc, TB_PR")
    lines = _fan_lines()
    k = _line_of(lines, "RlineStall")
    del lines[k]
    _expect_error(lines, len(lines), "missing stall R-line", "'RlineStall'")


def test_malformed_comment_and_content():
    lines = _fan_lines()
    k = _line_of(lines, "NcMapDes")
    lines[k] = "  /* never closed\n"
    _expect_error(lines, k + 1, "unterminated '/*'")
    lines = _fan_lines()
    k = _line_of(lines, "effMap   = {")
    lines[k] = lines[k].replace("0.6931", "1.6931")
    table = _line_of(lines, "Table TB_Wc")
    _expect_error(lines, table + 1, "invalid map content", "'fan'", "'eff'", "<= 1.0")


def test_selector_level_needs_design_value():
    text = HAND_WRITTEN.replace("alphaMapDes = 5;", "")
    with pytest.raises(MapFormatError, match=r"<text>:9: .*'alphaMap' breakpoints \[0.0, 5.0\]"):
        read_npss_map(text)


# --- map types --------------------------------------------------------------------------------


def _small_cmap(**over):
    kw = dict(name="t", Nc=[0.5, 1.0], Rline=[1.0, 2.0, 3.0], Wc=[[1, 2, 3], [2, 3, 4]],
              PR=[[1.5, 1.4, 1.3], [2, 1.9, 1.8]], eff=[[0.8] * 3] * 2, Rline_stall=1.0,
              NcMap_des=1.0, RlineMap_des=2.0)
    kw.update(over)
    return CompressorMap(**kw)


@pytest.mark.parametrize("over, fld, what", [
    (dict(Nc=[1.0, 0.5]), "Nc", "strictly increasing; Nc[1]=0.5 follows Nc[0]=1.0"),
    (dict(Rline=[1.0, 2.0]), "Wc", "shape (2, 2)"),
    (dict(eff=[[0.8, 0.8, 1.2], [0.8] * 3]), "eff", "<= 1.0"),
    (dict(eff=[[0.8, -0.1, 0.8], [0.8] * 3]), "eff", ">= 0.0"),
    (dict(Wc=[[1, 0.0, 3], [2, 3, 4]]), "Wc", "> 0.0"),
    (dict(PR=[[1.5, 0.9, 1.3], [2, 1.9, 1.8]]), "PR", ">= 1.0"),
    (dict(Wc=[[1, np.nan, 3], [2, 3, 4]]), "Wc", "finite"),
    (dict(Rline_stall=0.5), "Rline_stall", "outside"),
    (dict(Wc=[[3, 2, 3], [2, 3, 4]]), "Wc", "stall line"),
])
def test_compressor_map_validation_names_map_and_field(over, fld, what):
    with pytest.raises(ValueError, match=f"CompressorMap 't': field '{fld}'") as info:
        _small_cmap(**over)
    assert what in str(info.value)


def test_turbine_map_validation():
    with pytest.raises(ValueError, match="TurbineMap 'x': field 'PR' must be >= 1.0"):
        TurbineMap("x", [1, 2], [0.5, 2.0], [[1, 1], [1, 1]], [[0.9] * 2] * 2, 1.5, 1.5)
    # an efficiency is a fraction: below 0 or above 1 is a typo in the map
    for eff, what in (([[0.9, -0.1], [0.9, 0.9]], ">= 0.0"), ([[0.9, 1.1], [0.9, 0.9]], "<= 1.0")):
        with pytest.raises(ValueError, match=f"TurbineMap 'x': field 'eff' must be {what}"):
            TurbineMap("x", [1, 2], [1.5, 2.0], [[1, 1], [1, 1]], eff, 1.5, 1.75)


def test_maps_are_pytrees():
    m = load_map("hpc")
    leaves, treedef = jax.tree_util.tree_flatten(m)
    assert len(leaves) == 8 and "hpc" in str(treedef)
    doubled = jax.tree_util.tree_map(lambda a: 2.0 * a, m)
    assert doubled.name == "hpc" and doubled.provenance == m.provenance
    np.testing.assert_array_equal(doubled.Wc, 2.0 * m.Wc)
    # passed as a traced argument, and rebuilt from tracers without tripping validation
    wc = jax.jit(lambda mm, n, r: compressor_lookup(mm, n, r)[0])(m, 0.9, 2.0)
    assert np.isfinite(wc)
    assert jax.jit(lambda w: _small_cmap(Wc=w).Wc.sum())(jnp.ones((2, 3))) == 6.0


# --- interpolation ----------------------------------------------------------------------------


def _grid(rng, n, lo, hi):
    x = np.sort(rng.uniform(lo, hi, n))
    x[0], x[-1] = lo, hi
    return x


def test_exact_at_nodes():
    rng = np.random.default_rng(0)
    x, y = _grid(rng, 9, -1.0, 2.0), _grid(rng, 7, 0.0, 5.0)
    z = rng.normal(size=(9, 7, 2))
    out = interp2d(x, y, z, x[:, None], y[None, :])
    np.testing.assert_array_equal(out, z)
    np.testing.assert_array_equal(interp1d(x, z[:, 3], x), z[:, 3])
    for name in MAP_NAMES:
        m = load_map(name)
        if isinstance(m, CompressorMap):
            got = compressor_lookup(m, m.Nc[:, None], m.Rline[None, :])
            want = (m.Wc, m.PR, m.eff)
        else:
            got = turbine_lookup(m, m.Nc[:, None], m.PR[None, :])
            want = (m.Wp, m.eff)
        for g, w in zip(got, want):
            np.testing.assert_array_equal(g, w)


def test_reproduces_linear_and_bilinear_including_extrapolation():
    rng = np.random.default_rng(1)
    x, y = _grid(rng, 8, 0.0, 1.0), _grid(rng, 6, -2.0, 3.0)

    def f(a, b):
        return 0.3 - 1.7 * a + 2.2 * b + 0.9 * a * b

    z = f(x[:, None], y[None, :])
    xq, yq = rng.uniform(-0.5, 1.5, 2000), rng.uniform(-3.0, 4.0, 2000)  # incl. corners
    np.testing.assert_allclose(interp2d(x, y, z, xq, yq), f(xq, yq), rtol=0, atol=1e-12)
    np.testing.assert_allclose(interp1d(x, 2.0 - 3.0 * x, xq), 2.0 - 3.0 * xq, atol=1e-13)
    two = np.array([0.0, 1.0])  # two breakpoints: one cell, secant slopes
    np.testing.assert_allclose(interp2d(two, two, f(two[:, None], two[None, :]), xq, yq),
                               f(xq, yq), atol=1e-12)


def test_reproduces_quadratic_in_interior_cells():
    rng = np.random.default_rng(2)
    x = _grid(rng, 10, 0.0, 3.0)
    xq = rng.uniform(x[1], x[-2], 500)
    np.testing.assert_allclose(interp1d(x, x**2 - x, xq), xq**2 - xq, atol=1e-12)


def test_smooth_function_accuracy_and_convergence():
    # sin*cos plus a cubic term; grids with 20 % jitter.  Stated tolerances: 1e-2 overall
    # (end cells are second order), 5e-4 in interior cells (third order), at h = 0.1.
    def f(a, b):
        return np.sin(2 * a) * np.cos(1.5 * b) + 0.3 * a**3 * b

    rng = np.random.default_rng(4)
    xq, yq = rng.uniform(0, 2, 4000), rng.uniform(0, 1.5, 4000)
    errs = []
    for h in (0.1, 0.05):
        x = np.arange(0, 2 + 1e-9, h)
        y = np.arange(0, 1.5 + 1e-9, 0.8 * h)
        x[1:-1] += rng.uniform(-0.2, 0.2, x.size - 2) * h
        err = np.abs(np.asarray(interp2d(x, y, f(x[:, None], y[None, :]), xq, yq)) - f(xq, yq))
        inner = (xq > x[1]) & (xq < x[-2]) & (yq > y[1]) & (yq < y[-2])
        errs.append((err.max(), err[inner].max()))
    assert errs[0][0] < 1e-2 and errs[0][1] < 5e-4
    assert errs[0][1] / errs[1][1] > 6.0  # close to 2^3 in the interior


def test_c1_across_cell_boundaries_and_grid_edge():
    m = load_map("fan")

    def wc(nc, r):
        return compressor_lookup(m, nc, r)[0]

    grads = jax.jit(jax.grad(wc, argnums=(0, 1)))
    r0, n0 = 1.7, 0.83  # off-node in the other coordinate
    for k in range(m.Nc.size):  # every speed node, both grid edges included
        lo, hi = np.nextafter(m.Nc[k], -np.inf), np.nextafter(m.Nc[k], np.inf)
        for a, b in zip(grads(lo, r0), grads(hi, r0)):
            np.testing.assert_allclose(a, b, rtol=1e-9, atol=1e-9)
    for k in range(m.Rline.size):
        lo, hi = np.nextafter(m.Rline[k], -np.inf), np.nextafter(m.Rline[k], np.inf)
        for a, b in zip(grads(n0, lo), grads(n0, hi)):
            np.testing.assert_allclose(a, b, rtol=1e-9, atol=1e-9)


def test_grad_matches_finite_differences():
    rng = np.random.default_rng(5)
    m = load_map("hpc")
    pts = np.stack([rng.uniform(0.45, 1.2, 20), rng.uniform(0.8, 3.2, 20)], -1)  # some outside

    def outs(p):
        return jnp.stack(compressor_lookup(m, p[0], p[1]))

    jac = jax.jit(jax.vmap(jax.jacfwd(outs)))(pts)
    h = 1e-6
    for d in range(2):
        e = np.zeros(2)
        e[d] = h
        fd = (jax.vmap(outs)(pts + e) - jax.vmap(outs)(pts - e)) / (2 * h)
        np.testing.assert_allclose(jac[:, :, d], fd, rtol=1e-6, atol=1e-6)
    g = jax.grad(lambda p: interp1d(m.Nc, m.Wc[:, 4], p))(0.93)
    fd = (interp1d(m.Nc, m.Wc[:, 4], 0.93 + h) - interp1d(m.Nc, m.Wc[:, 4], 0.93 - h)) / (2 * h)
    np.testing.assert_allclose(g, fd, rtol=1e-7)


def test_vmap_matches_broadcasting():
    m = load_map("lpt")
    rng = np.random.default_rng(6)
    n, p = rng.uniform(50, 130, 64), rng.uniform(2.5, 9.0, 64)
    a = jax.vmap(lambda s, q: turbine_lookup(m, s, q))(n, p)
    b = turbine_lookup(m, n, p)
    for u, v in zip(a, b):
        np.testing.assert_allclose(u, v, rtol=1e-15)
    assert turbine_lookup(m, n[:, None], p[None, :])[0].shape == (64, 64)


# --- scaling ----------------------------------------------------------------------------------


@pytest.mark.parametrize("name", COMPRESSORS)
def test_compressor_scaling_hits_design_point(name):
    m = load_map(name)
    Nc_des, Wc_des, PR_des, eff_des = 4321.0, 55.5, 1.9 if name != "hpc" else 14.0, 0.88
    sc = compressor_scalars(m, Nc_des, Wc_des, PR_des, eff_des)
    assert isinstance(sc, MapScalars)
    Wc, PR, eff, NcMap = scaled_compressor(m, sc, Nc_des, m.RlineMap_des)
    np.testing.assert_allclose([Wc, PR, eff], [Wc_des, PR_des, eff_des], rtol=1e-14)
    np.testing.assert_allclose(NcMap, m.NcMap_des, rtol=1e-15)


@pytest.mark.parametrize("name", TURBINES)
def test_turbine_scaling_hits_design_point(name):
    m = load_map(name)
    sc = turbine_scalars(m, 1234.0, 12.3, 4.2, 0.91)
    Wp, eff, NcMap, PRmap = scaled_turbine(m, sc, 1234.0, 4.2)
    np.testing.assert_allclose([Wp, eff], [12.3, 0.91], rtol=1e-14)
    np.testing.assert_allclose([NcMap, PRmap], [m.NcMap_des, m.PRmap_des], rtol=1e-14)
    # off design the scaled PR maps back onto the map's PR axis linearly in (PR - 1)
    _, _, _, PRmap = scaled_turbine(m, sc, 1000.0, 2.6)
    np.testing.assert_allclose(PRmap - 1.0, (2.6 - 1.0) / sc.s_PR, rtol=1e-14)


def test_scalars_are_pytrees_and_differentiable():
    m = load_map("fan")
    sc = compressor_scalars(m, 300.0, 400.0, 1.5, 0.9)
    assert len(jax.tree_util.tree_leaves(sc)) == 4
    dWc = jax.grad(lambda s: scaled_compressor(m, s, 290.0, 2.0)[0])(sc)
    assert np.isfinite(dWc.s_Nc) and dWc.s_Wc > 0


# --- surge line and stall margin --------------------------------------------------------------


@pytest.mark.parametrize("name", COMPRESSORS)
def test_stall_margin_zero_on_stall_line(name):
    m = load_map(name)
    wc_s, pr_s = stall_line(m)
    np.testing.assert_array_equal(wc_s, m.Wc[:, 0])  # Rline_stall = 1.0 is the first R-line
    np.testing.assert_array_equal(pr_s, m.PR[:, 0])
    nc = np.concatenate([m.Nc, np.linspace(m.Nc[0] - 0.1, m.Nc[-1] + 0.1, 301)])
    sm = stall_margin_pct(m, nc, m.Rline_stall)
    np.testing.assert_allclose(sm, 0.0, atol=1e-11)
    np.testing.assert_array_equal(surge_PR_at_Wc(m, m.Nc, m.Wc[:, 0]), m.PR[:, 0])


@pytest.mark.parametrize("name", COMPRESSORS)
def test_stall_margin_positive_below_stall_line(name):
    m = load_map(name)
    # LPC's top speed line (Nc = 1.15) is inverted in the data: flow falls and PR rises
    # towards choke, so points on it sit above the surge line (see the next test).
    top = 1.1 if name == "lpc" else m.Nc[-1]
    nc = np.linspace(m.Nc[0], top, 80)[:, None]
    r = np.linspace(m.Rline_stall + 0.02, m.Rline[-1], 60)[None, :]
    sm = np.asarray(stall_margin_pct(m, nc, r))
    assert np.all(sm > 0.0)
    # deeper into the map means more margin along a speed line, near the surge line
    assert np.all(np.diff(sm[:, :5], axis=1) > 0.0)


@pytest.mark.parametrize("name, nc, rline", [("fan", 0.9, 2.6), ("lpc", 0.9, 2.6), ("hpc", 1.0, 2.6)])
def test_stall_margin_at_a_node_is_the_pressure_ratio_margin_at_constant_flow(name, nc, rline):
    # SM = 100·(PR_surge/PR − 1), PR_surge where the stall line has the point's corrected
    # flow: here along the tabulated stall line's nodes joined linearly (the model's smooth
    # line lies within a few hundredths of a point of it between neighbouring speed lines)
    m = load_map(name)
    j, k = int(np.argmin(abs(m.Nc - nc))), int(np.argmin(abs(m.Rline - rline)))
    ks = int(np.argmin(abs(m.Rline - m.Rline_stall)))
    assert m.Nc[j] == nc and m.Rline[k] == rline
    pr_surge = np.interp(m.Wc[j, k], m.Wc[:, ks], m.PR[:, ks])
    by_hand = 100.0 * (pr_surge / m.PR[j, k] - 1.0)
    assert by_hand > 15.0
    assert float(stall_margin_pct(m, nc, rline)) == pytest.approx(by_hand, abs=0.1)


def test_lpc_top_speed_line_is_inverted():
    m = load_map("lpc")
    assert np.all(np.diff(m.Wc[-1]) < 0) and np.all(np.diff(m.PR[-1]) > 0)
    assert stall_margin_pct(m, m.Nc[-1], m.Rline[-1]) < 0.0


def test_surge_PR_derivative_is_the_surge_line_slope():
    m = load_map("hpc")
    wc = jnp.linspace(10.0, 58.0, 9)
    d = jax.vmap(jax.grad(lambda w: surge_PR_at_Wc(m, 1.0, w)))(wc)
    h = 1e-5
    fd = (surge_PR_at_Wc(m, 1.0, wc + h) - surge_PR_at_Wc(m, 1.0, wc - h)) / (2 * h)
    np.testing.assert_allclose(d, fd, rtol=1e-6)
    assert np.all(d > 0)
    g = jax.jacfwd(lambda x: stall_margin_pct(m, x[0], x[1]))(jnp.array([0.95, 2.1]))
    assert np.all(np.isfinite(g)) and g[1] > 0


def test_a_missing_token_noticed_lines_later_names_where_it_was_wanted():
    # the reader only sees that the table name is missing at the end of the file, two lines
    # on: the message points back to the line of the 'Table' keyword
    with pytest.raises(MapFormatError) as info:
        read_npss_map("Table\n\n\n", source="t.map")
    assert str(info.value) == "t.map:3: expected a table name after 'Table' (line 1), got end of file"


def test_maps_are_immutable():
    # parameters are immutable pytrees: a map handed to a jitted function cannot change under it
    import dataclasses

    m = load_map("fan")
    with pytest.raises(dataclasses.FrozenInstanceError):
        m.Wc = m.Wc * 2.0
    t = load_map("hpt")
    with pytest.raises(dataclasses.FrozenInstanceError):
        t.eff = t.eff * 0.5
