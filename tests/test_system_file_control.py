"""The rest of the system in its file: the healths the studies fly ([health_new],
[health_eol]), the FADEC limits' margins ([limits]), the controller's design options
([controller_design]), the motor rating and the bus voltage ([strings]). Each reaches what
it must change, checked against what the rule or the physics says it changes; the
controller tables' fingerprint tells systems that differ only in them apart."""

import json
import types

import numpy as np
import pytest
from typer.testing import CliRunner

from turboelectric.api import starc_steady_point, steady_point
from turboelectric.cli import app
from turboelectric.control import design
from turboelectric.control.controller_tables import system_fingerprint
from turboelectric.control.limits import gtf_limits
from turboelectric.electrical.network import solve_string
from turboelectric.errors import InputError, LimitError
from turboelectric.systems.control_inputs import LimitMargins
from turboelectric.systems.defaults import build_system, default_system
from turboelectric.systems.parameters import END_OF_LIFE, NEW_ENGINE
from turboelectric.systems.spec import SystemSpec
from turboelectric.systems.system_file import read_system_file

from test_system_file import _edited

runner = CliRunner()


def test_the_embedded_file_builds_the_embedded_healths_margins_and_options(tmp_path):
    system = build_system(read_system_file(_edited(tmp_path, {})))
    assert system.health.new == NEW_ENGINE and system.health.eol == END_OF_LIFE
    assert system.limits == default_system().limits and system.design_options == default_system().design_options
    assert system_fingerprint(system) == system_fingerprint(default_system())


def test_a_worn_hpc_in_the_file_is_the_eol_engine_the_commands_fly(tmp_path):
    # an HPC that has lost more efficiency needs more work for the same pressure ratio: at
    # the same corrected fan speed the end-of-life core runs hotter
    system = build_system(read_system_file(_edited(tmp_path, {"health_eol.hpc_eff": "0.95"})))
    assert system.health.eol.hpc.eff == 0.95 and system.health.eol.lpc == END_OF_LIFE.lpc
    assert system.health.new == NEW_ENGINE
    assert system.health.pair("mixed") == (NEW_ENGINE, system.health.eol)
    embedded = steady_point(0.0, 0.0, nfc_pct=95.0, health="eol")
    worn = steady_point(0.0, 0.0, nfc_pct=95.0, health="eol", system=system)
    new = steady_point(0.0, 0.0, nfc_pct=95.0, health="new", system=system)
    assert worn["EGT_K"] > embedded["EGT_K"] + 5.0
    assert new["EGT_K"] == pytest.approx(steady_point(0.0, 0.0, nfc_pct=95.0)["EGT_K"], rel=1e-12)
    # the controller tables of the embedded system are not this one's
    assert system_fingerprint(system) != system_fingerprint(default_system())


def test_the_limits_keep_the_files_margins_over_the_envelope():
    """control.limits' rule with another set of margins: each limit moves by the ratio of
    its margin's factors over the same envelope."""
    rng = np.random.default_rng(7)
    n = 726
    outputs = types.SimpleNamespace(**{k: rng.uniform(1.0, 2.0, n) for k in ("N_L", "N_H", "Ps3", "EGT", "Wf")})
    env = types.SimpleNamespace(outputs=outputs)
    base, other = LimitMargins(), LimitMargins(speed_margin=0.05, Ps3_margin=0.10, Ps3_min_fraction=0.5,
                                               EGT_margin=0.06, t_accel_s=4.0, t_decel_s=6.0, RU_band_low=0.4,
                                               RU_band_high=2.0, Wf_min_fraction=0.1, Wf_max_factor=3.0)
    a, b = gtf_limits(env, base), gtf_limits(env, other)
    r = lambda k: float(getattr(b, k)) / float(getattr(a, k))  # noqa: E731
    assert r("N_L_max") == pytest.approx(1.05 / 1.03, rel=1e-14) and r("N_H_max") == pytest.approx(1.05 / 1.03)
    assert r("Ps3_max") == pytest.approx(1.10 / 1.05, rel=1e-14) and r("Ps3_min") == pytest.approx(0.5 / 0.6)
    assert r("EGT_max") == pytest.approx(1.06 / 1.03, rel=1e-14)
    assert r("Ndot_max") == pytest.approx(0.5, rel=1e-14) and r("Ndot_min") == pytest.approx(0.5, rel=1e-14)
    assert r("RU_min") == pytest.approx(0.8) and r("RU_max") == pytest.approx(2.0 / 1.6)
    assert r("Wf_min") == pytest.approx(0.5) and r("Wf_max") == pytest.approx(2.0)


def test_the_design_is_run_on_the_files_healths_and_options(tmp_path, monkeypatch):
    """design_controller takes the healths, the idle opening and the stall-margin floor from
    the system: the end-of-life schedules (the first solve) get the file's end of life and
    opening."""
    system = build_system(read_system_file(_edited(tmp_path, {"health_eol.lpc_flow": "0.95",
                                                              "controller_design.vbv_idle_opening": "0.2"})))
    seen = {}

    class Stop(Exception):
        pass

    def first_solve(gtf, tailfan, health, opening, **kwargs):
        seen.update(health=health, opening=opening)
        raise Stop

    monkeypatch.setattr(design, "solve_schedule_points", first_solve)
    with pytest.raises(Stop):
        design.design_controller(system)
    assert seen == {"health": system.health.eol, "opening": 0.2}
    assert system.health.eol.lpc.flow == 0.95


def test_the_motor_rating_and_bus_voltage_size_the_cable_and_cap_the_tail_fan(tmp_path):
    """The cable is sized to its efficiency at the rated motor's current, R = (1 - eff)·V²/P:
    at its own rating each string loses the same fraction in its cable, through the current
    P/V; the tail fan is capped at two motors' rating."""
    path = _edited(tmp_path, {"strings.P_motor_rated_W": "1.0e6", "strings.V_bus_nominal": "800.0"})
    system = build_system(read_system_file(path))
    s, s0 = system.string, default_system().string
    assert float(s.motor.P_rated_W) == 1.0e6 and float(s.bus.V_nominal) == 800.0
    assert float(s.cable.R_ohm) / float(s0.cable.R_ohm) == pytest.approx(0.8 ** 2 * 1.3, rel=1e-12)
    for string, P in ((s, 1.0e6), (s0, 1.3e6)):
        st = solve_string(string, P, 1.0, 1.0)
        assert float(st.V_recv / st.V_send) == pytest.approx(SystemSpec().strings.eff_cable, rel=2e-5)
        P_in = P / (0.96 * 0.98)  # the cable's receiving end carries the inverter's input
        assert float(st.I_cable) == pytest.approx(P_in / float(st.V_recv), rel=1e-9)
    with pytest.raises(LimitError, match=r"outside 0\.\.2e\+06 W"):
        starc_steady_point(0.0, 0.0, 90.0, tailfan_power_W=2.2e6, system=system)
    r = runner.invoke(app, ["steady", "--system", "starc-abl", "--alt-ft", "0", "--mach", "0", "--nfc-pct", "90",
                            "--tailfan-power-w", "2.2e6", "--system-file", str(path)])
    assert r.exit_code == 2 and "outside 0..2e+06 W" in r.stderr


def test_a_controller_designed_elsewhere_is_refused_for_other_margins(tmp_path):
    system = build_system(read_system_file(_edited(tmp_path, {"limits.EGT_margin": "0.05"})))
    assert system.limits.EGT_margin == 0.05
    assert system_fingerprint(system) != system_fingerprint(default_system())
    options = build_system(read_system_file(_edited(tmp_path, {"controller_design.SM_floor_pct": "12.0"},
                                                    name="floor.toml")))
    assert options.design_options.SM_floor_pct == 12.0
    assert len({system_fingerprint(x) for x in (system, options, default_system())}) == 3


@pytest.mark.parametrize("edits, message", [
    ({"limits.RU_band_low": "1.0", "limits.RU_band_high": "1.0"}, "limits.RU_band_low = 1 must lie below"),
    ({"health_eol.hpc_eff": "0.5"}, "health_eol.hpc_eff = 0.5 [-] is outside its range 0.8..1.05"),
    ({"controller_design.SM_floor_pct": "-1.0"}, "controller_design.SM_floor_pct = -1.0 [%] is outside"),
    ({"strings.V_bus_nominal": "0.0"}, "strings.V_bus_nominal = 0.0 [V] is outside its range"),
])
def test_a_bad_rest_of_the_system_is_refused_by_its_key_and_line(tmp_path, edits, message):
    with pytest.raises(InputError, match="line ") as err:
        read_system_file(_edited(tmp_path, edits))
    assert message in str(err.value)
    r = runner.invoke(app, ["config", "check", str(_edited(tmp_path, edits, name="again.toml")), "--json"])
    assert r.exit_code == 2 and message in r.stderr


def test_config_check_lists_the_rest_of_the_system(tmp_path):
    path = _edited(tmp_path, {"health_new.fan_eff": "0.99", "limits.t_accel_s": "2.5",
                              "strings.V_bus_nominal": "1200.0"})
    r = runner.invoke(app, ["config", "check", str(path), "--json"])
    assert r.exit_code == 0, r.output
    assert json.loads(r.stdout)["differences"] == ["strings.V_bus_nominal: 1000.0 -> 1200.0",
                                                   "health_new.fan_eff: 1.0 -> 0.99",
                                                   "limits.t_accel_s: 2.0 -> 2.5"]


def test_a_system_that_cannot_be_designed_is_one_error_line_whichever_command(tmp_path):
    # T4 far below the cycle's: the core cannot drive its fan and the extraction, so no
    # design bypass ratio exists; every command builds the system one way and says so alike
    path = _edited(tmp_path, {"gtf.T4_K": "1000.0"})
    lines = []
    for args in (["design"], ["takeoff", "--out", str(tmp_path / "t")]):
        r = runner.invoke(app, args + ["--system-file", str(path)])
        assert r.exit_code == 2, r.output
        errors = [ln for ln in r.stderr.splitlines() if ln.startswith("error:")]
        assert len(errors) == 1, r.stderr
        lines.append(errors[0])
    assert lines[0] == lines[1]
    assert "cannot be designed: design bypass ratio cannot be solved" in lines[0] and "T4_K 1000 K" in lines[0]
    assert not (tmp_path / "t").exists()


def test_the_open_loop_run_and_the_steady_stage_fly_the_files_new_engines(tmp_path):
    from turboelectric.studies.simulate import COLUMNS, _inputs_at

    system = build_system(read_system_file(_edited(tmp_path, {"health_new.fan_eff": "0.99"})))
    table = {k: np.full(2, 1.0 if default is None else default) for k, (default, _) in COLUMNS.items()}
    table["t_s"] = np.array([0.0, 1.0])
    u = _inputs_at(table, np.array([0.0, 0.5]), system)
    for gtf in (u.gtf1, u.gtf2):
        assert np.all(np.asarray(gtf.health.fan.eff) == 0.99) and np.all(np.asarray(gtf.health.hpc.eff) == 1.0)
    # the steady point of the new engine is the file's: a less efficient fan needs more
    # fuel for the same corrected fan speed
    assert steady_point(0.0, 0.0, nfc_pct=95.0, system=system)["Wf_kg_s"] > steady_point(0.0, 0.0, nfc_pct=95.0)["Wf_kg_s"]
