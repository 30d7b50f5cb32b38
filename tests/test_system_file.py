"""The system as a file (systems.system_file, `turboelectric config`, --system-file): the
embedded system survives the round trip to the last bit, a file's values reach the design
(checked against what physics says they must change), and a bad file is refused naming the
line, the key, the value and the range."""

import dataclasses
import json
import math
import tomllib

import jax
import numpy as np
import pytest
from typer.testing import CliRunner

from turboelectric.cli import app
from turboelectric.errors import InputError
from turboelectric.maps.library import load_map
from turboelectric.maps.npss import write_npss_map
from turboelectric.studies.powersplit import case_setups
from turboelectric.systems.defaults import build_system, default_system
from turboelectric.systems.spec import SystemSpec
from turboelectric.systems.system_file import FIELDS, FILE_KIND, dump_system, read_system_file

runner = CliRunner()


def _leaves_equal(a, b) -> bool:
    la, lb = jax.tree_util.tree_leaves(a), jax.tree_util.tree_leaves(b)
    return len(la) == len(lb) and all(np.array_equal(np.asarray(x), np.asarray(y)) for x, y in zip(la, lb))


def _edited(tmp_path, edits: dict, name="system.toml"):
    """The embedded dump with `section.key` lines replaced (a user's edit in an editor)."""
    lines, section = [], ""
    for line in dump_system().splitlines():
        if line.startswith("["):
            section = line.strip("[]")
        key = line.split("=", 1)[0].strip()
        if f"{section}.{key}" in edits:
            line = f"{key} = {edits[f'{section}.{key}']}"
        lines.append(line)
    path = tmp_path / name
    path.write_text("\n".join(lines) + "\n")
    return path


def test_every_input_has_a_unit_a_range_and_a_source_and_sits_inside_its_range():
    spec = SystemSpec()
    for section, fields in FIELDS.items():
        names = [f.name for f in dataclasses.fields(getattr(spec, section))]
        assert list(fields) == names, f"[{section}] of the file and its dataclass list different inputs"
        for name, fd in fields.items():
            value = getattr(getattr(spec, section), name)
            assert fd.unit and fd.note and fd.lo < fd.hi, (section, name)
            assert fd.lo <= value <= fd.hi, (section, name, value)


def test_the_dump_reads_back_to_the_embedded_system_to_the_last_bit(tmp_path):
    path = tmp_path / "starc.toml"
    path.write_text(dump_system())
    spec = read_system_file(path)
    assert spec == SystemSpec()
    assert _leaves_equal(build_system(spec), default_system())


def test_the_command_line_dump_is_that_file():
    r = runner.invoke(app, ["config", "dump"])
    assert r.exit_code == 0, r.output
    data = tomllib.loads(r.stdout)
    assert data["kind"] == FILE_KIND
    assert data["gtf"]["T4_K"] == SystemSpec().gtf.T4_K
    # every value line carries its unit and range
    for line in r.stdout.splitlines():
        if "=" in line and not line.startswith(("#", "kind", "fan", "lpc", "hpc", "hpt", "lpt", "tailfan")):
            assert "# [" in line and ".." in line, line


def test_machines_at_098_in_a_file_are_the_power_split_studys_better_machines(tmp_path):
    path = _edited(tmp_path, {"strings.eff_generator": "0.98", "strings.eff_motor": "0.98"})
    better, _ = case_setups(default_system())["machines_0.98"]
    assert _leaves_equal(build_system(read_system_file(path)), better)


def test_a_ten_percent_larger_tail_fan_moves_its_design_as_the_sizing_rule_says(tmp_path):
    # fixed FPR, efficiency and inlet: the fan's specific work is fixed, so its flow scales
    # with its shaft power, its annulus with the flow, its tip diameter with the root of that,
    # and at the reference tip speed its shaft speed with the inverse
    base = default_system().tailfan
    power = SystemSpec().tailfan.shaft_power_W * 1.1
    path = _edited(tmp_path, {"tailfan.shaft_power_W": repr(power)})
    big = build_system(read_system_file(path)).tailfan
    assert float(big.W_des) / float(base.W_des) == pytest.approx(1.1, rel=1e-12)
    assert float(big.diameter) / float(base.diameter) == pytest.approx(math.sqrt(1.1), rel=1e-12)
    assert float(big.N_des) / float(base.N_des) == pytest.approx(1 / math.sqrt(1.1), rel=1e-12)
    assert default_system().gtf is build_system(read_system_file(path)).gtf  # the GTF is untouched


def test_a_typo_is_refused_with_its_line_and_the_key_meant(tmp_path):
    path = tmp_path / "typo.toml"
    path.write_text(f'kind = "{FILE_KIND}"\n\n[gtf]\nT4_K = 1750.0\neff_fna = 0.96\n')
    with pytest.raises(InputError, match=r"line 5: unknown key gtf\.eff_fna \(did you mean 'eff_fan'\?\)"):
        read_system_file(path)
    path.write_text(f'kind = "{FILE_KIND}"\n[gtff]\nT4_K = 1750.0\n')
    with pytest.raises(InputError, match=r"line 2: unknown section or key 'gtff' \(did you mean 'gtf'\?\)"):
        read_system_file(path)


@pytest.mark.parametrize("value, message", [
    ("1.2", r"line \d+: gtf\.eff_fan = 1\.2 \[-\] is outside its range 0\.5\.\.1"),
    ('"high"', r"line \d+: gtf\.eff_fan = 'high' is not a finite number \[-\] within 0\.5\.\.1"),
    ("nan", r"gtf\.eff_fan = nan is not a finite number"),
    ("true", r"gtf\.eff_fan = True is not a finite number"),
])
def test_a_bad_value_is_refused_with_its_line_value_and_range(tmp_path, value, message):
    with pytest.raises(InputError, match=message):
        read_system_file(_edited(tmp_path, {"gtf.eff_fan": value}))


def test_bleeds_that_leave_no_core_are_refused(tmp_path):
    path = _edited(tmp_path, {"gtf.cool_HPT_inlet": "0.25", "gtf.cool_HPT_exit": "0.25"})
    with pytest.raises(InputError, match="bleeds add up to"):
        read_system_file(path)


def test_another_kind_of_file_is_refused(tmp_path):
    path = tmp_path / "controller.toml"
    path.write_text('kind = "turboelectric tuned controller"\n')
    with pytest.raises(InputError, match=r'kind must be "turboelectric system"'):
        read_system_file(path)
    path.write_bytes(b"\x89PNG\r\n\x1a\n\x00")
    with pytest.raises(InputError, match="not a UTF-8 TOML file"):
        read_system_file(path)


def test_a_map_file_beside_the_system_file_is_the_map_designed_on(tmp_path):
    # the shipped fan map written out and named by a relative path: the same map, so the
    # same design to the last bit, read from the user's file
    (tmp_path / "maps").mkdir()
    write_npss_map(load_map("fan"), tmp_path / "maps" / "my_fan.map")
    path = _edited(tmp_path, {"maps.fan": '"maps/my_fan.map"'})
    spec = read_system_file(path)
    assert spec.maps.fan == str((tmp_path / "maps" / "my_fan.map").resolve())
    assert _leaves_equal(build_system(spec), default_system())


def test_a_map_of_the_wrong_kind_or_a_missing_one_is_refused(tmp_path):
    write_npss_map(load_map("hpt"), tmp_path / "turbine.map")
    with pytest.raises(InputError, match=r"maps\.fan = .*turbine\.map.* is a TurbineMap, but the fan needs a "
                                         r"CompressorMap"):
        build_system(read_system_file(_edited(tmp_path, {"maps.fan": '"turbine.map"'})))
    with pytest.raises(InputError, match=r"line \d+: maps\.lpc = 'nowhere\.map' names .* which does not exist"):
        read_system_file(_edited(tmp_path, {"maps.lpc": '"nowhere.map"'}))


def test_the_command_line_refuses_a_bad_file_before_any_solve(tmp_path):
    path = _edited(tmp_path, {"gtf.T4_K": "2500.0"})
    r = runner.invoke(app, ["steady", "--alt-ft", "0", "--mach", "0", "--nfc-pct", "90", "--system-file", str(path)])
    assert r.exit_code == 2
    assert "gtf.T4_K = 2500.0 [K] is outside its range 1000..2200" in r.stderr
    r = runner.invoke(app, ["takeoff", "--out", str(tmp_path / "t"), "--system-file", str(path)])
    assert r.exit_code == 2 and "line " in r.stderr and not (tmp_path / "t").exists()


def test_better_machines_from_a_file_reach_the_steady_command(tmp_path):
    # the same tail-fan power through machines that lose less: each generator gives up less
    # shaft power, by about the ratio of the two chains' machine efficiencies
    args = ["steady", "--system", "starc-abl", "--alt-ft", "35000", "--mach", "0.78", "--nfc-pct", "90",
            "--tailfan-power-w", "2.0e6", "--json"]
    base = runner.invoke(app, args)
    path = _edited(tmp_path, {"strings.eff_generator": "0.98", "strings.eff_motor": "0.98"})
    better = runner.invoke(app, args + ["--system-file", str(path)])
    assert base.exit_code == 0 and better.exit_code == 0, better.output
    P0 = json.loads(base.stdout)["network"]["string1"]["P_generator_W"]
    P1 = json.loads(better.stdout)["network"]["string1"]["P_generator_W"]
    assert P1 / P0 == pytest.approx((0.96 / 0.98) ** 2, rel=5e-3)


def test_config_check_lists_what_differs(tmp_path):
    path = _edited(tmp_path, {"gtf.T4_K": "1800.0"})
    r = runner.invoke(app, ["config", "check", str(path), "--json"])
    assert r.exit_code == 0, r.output
    rec = json.loads(r.stdout)
    assert rec["differences"] == ["gtf.T4_K: 1750.0 -> 1800.0"]
    # a hotter design point at the same thrust-sizing rule burns more fuel per unit flow
    assert rec["design_point"]["T4_K"] == pytest.approx(1800.0, rel=1e-6)


def test_a_battery_in_the_file_is_the_pack_its_energy_and_power_size(tmp_path):
    """[battery]: none by default; a file's energy and power give the pack `size_pack`
    builds from the file's cell, its converter rated at that power; the dumped cell is the
    datasheet cell the battery module ships."""
    from turboelectric.electrical.battery import Cell, size_pack

    assert SystemSpec().battery.pack() is None
    dumped = tomllib.loads(dump_system())["battery"]
    cell = Cell.samsung_inr18650_30q()
    assert dumped["cell_capacity_Ah"] == cell.capacity_Ah and dumped["cell_V_max"] == cell.V_max
    assert dumped["cell_tau2_s"] == pytest.approx(float(cell.R_rc_ohm[1] * cell.C_rc_F[1]), rel=1e-12)
    path = _edited(tmp_path, {"battery.energy_kWh": "50.0", "battery.power_kW": "500.0",
                              "battery.cell_R0_ohm": "0.03"})
    b = read_system_file(path).battery
    pack = b.pack()
    expected = size_pack(b.cell(), 50.0, 500.0)
    assert (pack.n_series, pack.n_parallel, pack.mass_kg) == (expected.n_series, expected.n_parallel,
                                                              expected.mass_kg)
    assert float(pack.cell.R0_ohm) == 0.03
    assert b.converter(pack).P_rated_W == 5.0e5
    # the battery is not part of the built system yet: the design is the embedded one
    assert _leaves_equal(build_system(read_system_file(path)), default_system())


def test_the_energy_managements_settings_in_the_file_reach_its_rule(tmp_path):
    """[battery]'s ems_ keys are the EMS's settings (control.ems): the dumped defaults are
    the rule's own, and a file's values are what the rule flies with."""
    import dataclasses

    from turboelectric.control.ems import EMS, ems_from_inputs
    from turboelectric.electrical.network import StringParams

    string = StringParams.starc_abl()
    dumped = tomllib.loads(dump_system())["battery"]
    defaults = {f.name: f.default for f in dataclasses.fields(EMS) if f.default is not dataclasses.MISSING}
    assert dumped["ems_ramp_W_per_s"] == defaults["ramp_W_per_s"]
    assert 1e3 * dumped["ems_recharge_kW"] == defaults["recharge_W"]
    for k in ("SOC_initial", "SOC_target", "pla_recharge_max_deg"):
        assert dumped[f"ems_{k}"] == defaults[k], k
    path = _edited(tmp_path, {"battery.energy_kWh": "20.0", "battery.power_kW": "250.0",
                              "battery.ems_ramp_W_per_s": "250000.0", "battery.ems_recharge_kW": "40.0",
                              "battery.ems_SOC_initial": "0.6", "battery.ems_SOC_target": "0.7",
                              "battery.ems_pla_recharge_max_deg": "60.0"})
    ems = ems_from_inputs(read_system_file(path).battery, string)
    assert (ems.ramp_W_per_s, ems.recharge_W, ems.SOC_initial, ems.SOC_target, ems.pla_recharge_max_deg) == (
        2.5e5, 4.0e4, 0.6, 0.7, 60.0)
    # a setting given in the call is over the file's
    assert ems_from_inputs(read_system_file(path).battery, string, SOC_initial=0.5).SOC_initial == 0.5


@pytest.mark.parametrize("edits, message", [
    ({"battery.energy_kWh": "50.0"}, r"battery\.energy_kWh = 50 and battery\.power_kW = 0: give both"),
    ({"battery.SOC_min": "0.95"}, r"battery\.SOC_min = 0\.95 must lie below battery\.SOC_max = 0\.9"),
    ({"battery.cell_V_nominal": "4.3"}, r"cell_V_min < cell_V_nominal < cell_V_max, not 2\.5, 4\.3, 4\.2"),
    ({"battery.ems_SOC_initial": "0.95"}, r"battery\.ems_SOC_initial = 0\.95 must lie within the SOC window"),
    ({"battery.ems_SOC_target": "0.1"}, r"battery\.ems_SOC_target = 0\.1 must lie within the SOC window"),
    ({"battery.ems_pla_recharge_max_deg": "90.0"}, r"ems_pla_recharge_max_deg"),
])
def test_a_battery_that_cannot_be_is_refused_by_its_keys(tmp_path, edits, message):
    with pytest.raises(InputError, match=message):
        read_system_file(_edited(tmp_path, edits))
