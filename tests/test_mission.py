"""The 900 nmi mission's waypoint table and its sampling. The three cases flown closed loop
are tested on the main report's mission (tests/test_paper.py: one run per session)."""

import numpy as np
import pytest
from ambiance import Atmosphere
from typer.testing import CliRunner

from turboelectric.cli import app
from turboelectric.control.closed_loop import DT
from turboelectric.studies.mission import (DT_COARSE, FINE_WINDOW_S, PROFILE_FILE, ProfileError, read_waypoints,
                                           sample_times)

HEADER = "t_s,alt_ft,mach,PLA_deg,GTF_PLA_offset_deg,tailfan_PLA_offset_deg,phase"


def test_default_mission_is_900_nmi_in_still_air():
    # the distance the table flies, with the speed of sound of an independent ISA (ambiance)
    wp = read_waypoints()
    t, h = sample_times(wp)
    mid = t + 0.5 * h
    alt, mach = np.interp(mid, wp.t_s, wp.alt_m), np.interp(mid, wp.t_s, wp.mach)
    a = Atmosphere(alt).speed_of_sound
    assert np.sum(mach * a * h) / 1852.0 == pytest.approx(900.0, abs=5.0)
    # and it is the paper's shape: cruise at 35,000 ft, M 0.78, the power-split change near 50 min
    cruise = np.asarray(wp.phase) == "cruise"
    assert np.allclose(wp.alt_m[cruise], 35000 * 0.3048) and np.allclose(wp.mach[cruise], 0.78)
    on = np.flatnonzero(np.abs(wp.offset_tailfan_deg) > 0)[0]
    assert 45 * 60 <= wp.t_s[on] <= 55 * 60


def test_samples_cover_the_mission_fine_in_the_takeoff():
    wp = read_waypoints()
    t, h = sample_times(wp)
    assert t[0] == 0.0 and t[-1] + h[-1] == pytest.approx(wp.t_s[-1], abs=1e-9)
    assert np.allclose(t[1:], t[:-1] + h[:-1])
    slam = wp.t_s[np.flatnonzero(np.diff(wp.pla_deg) > 10)[0]]  # the takeoff lever advance
    inside = (t >= slam) & (t < slam + FINE_WINDOW_S)
    assert np.allclose(h[inside], DT, rtol=1e-9)
    assert np.all(h[(t > slam + FINE_WINDOW_S + 1) & (t < slam + 600)] > 0.9 * DT_COARSE)
    assert np.all(h <= DT_COARSE + 1e-12)


def _table(tmp_path, rows, header=HEADER):
    p = tmp_path / "m.csv"
    p.write_text("# a comment\n" + header + "\n" + "\n".join(rows) + "\n")
    return p


GOOD = ["0,0,0.0,51,0,0,taxi", "100,0,0.0,80,0,0,takeoff", "200,5000,0.3,75,0,0,climb"]


@pytest.mark.parametrize("edit, message", [
    (lambda r: [r[0], r[1].replace("80", "8O"), r[2]], "line 4, column PLA_deg: '8O' is not a number"),
    (lambda r: [r[0], r[1], "200,45000,0.8,75,0,0,climb"], "line 5, column alt_ft: 45000 ft is outside the envelope"),
    (lambda r: [r[0], r[1], "200,5000,0.9,75,0,0,climb"], "line 5, column mach: 0.9 is outside"),
    (lambda r: [r[0], r[1], "200,5000,0.3,75,0,6,climb"], "line 5, column tailfan_PLA_offset_deg"),
    (lambda r: [r[0], "0,0,0.0,80,0,0,takeoff", r[2]], "line 4, column t_s: 0 does not increase"),
    (lambda r: [r[0], r[1], "200,5000,0.3,50,0,0,climb"], "line 5, column PLA_deg: 50 deg is outside the power lever"),
    (lambda r: [r[0], r[1], "200,5000,0.3,75,0,climb"], "line 5: 6 fields, the header has 7"),
])
def test_bad_tables_name_row_and_column(tmp_path, edit, message):
    with pytest.raises(ProfileError, match=message.replace("(", r"\(").replace(")", r"\)")):
        read_waypoints(_table(tmp_path, edit(GOOD)))


def test_bad_header_and_first_time(tmp_path):
    with pytest.raises(ProfileError, match="missing phase"):
        read_waypoints(_table(tmp_path, [r.rsplit(",", 1)[0] for r in GOOD], header=HEADER.rsplit(",", 1)[0]))
    with pytest.raises(ProfileError, match="line 3, column t_s: 5 must be 0"):
        read_waypoints(_table(tmp_path, ["5" + GOOD[0][1:], *GOOD[1:]]))
    assert len(read_waypoints(_table(tmp_path, GOOD)).phase) == 3
    assert read_waypoints(PROFILE_FILE).t_s[-1] > 8000


def test_cli_rejects_a_bad_table_before_designing(tmp_path):
    bad = _table(tmp_path, [GOOD[0], GOOD[1].replace("80", "85"), GOOD[2]])
    res = CliRunner().invoke(app, ["mission", "--profile", str(bad), "--out", str(tmp_path / "o")])
    assert res.exit_code == 2
    assert "line 4, column PLA_deg: 85 deg is outside the power lever" in res.output
    assert not (tmp_path / "o").exists()

