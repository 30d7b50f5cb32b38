"""The HTML report as a results page: numbers to meaningful digits with their units (and the
field's English units beside SI), readable headers, a contents bar, and the findings'
verdicts with links that lead to the paragraph explaining each difference. Small synthetic
pages and summaries only: nothing here runs a study."""

import copy
import importlib
import inspect
from html.parser import HTMLParser
from types import SimpleNamespace

import pytest

from turboelectric.report.html import broken_links, fmt, header, quantity, write_report
from turboelectric.studies.paper import findings_rows
from turboelectric.studies.summary_types import PaperSummary

# the definitions, not the package's constants
LBF_N = 4.4482216152605
FT_M = 0.3048
HP_W = 550 * FT_M * LBF_N
PSI_PA = LBF_N / (0.0254**2)
LBM_KG = 0.45359237


class Page(HTMLParser):
    """What a reader of the page meets: headings with their ids, the contents bar's links,
    every link with its text, and every id."""

    def __init__(self, text):
        super().__init__()
        self.h2, self.nav, self.links, self.ids, self.cells = [], [], [], set(), []
        self._in = []
        self._link = None
        self.feed(text)

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        self._in.append(tag)
        if a.get("id"):
            self.ids.add(a["id"])
        if tag == "h2":
            self.h2.append(a.get("id"))
        if tag == "a":
            self._link = [a.get("href"), ""]
            if "nav" in self._in:
                self.nav.append(a.get("href"))
        if tag == "td":
            self.cells.append("")

    def handle_endtag(self, tag):
        if tag == "a" and self._link is not None:
            self.links.append(tuple(self._link))
            self._link = None
        while self._in and self._in.pop() != tag:
            pass

    def handle_data(self, data):
        if self._link is not None:
            self._link[1] += data
        if "td" in self._in and self.cells:
            self.cells[-1] += data


@pytest.mark.parametrize("value, text", [
    (0.000123456, "1.235e-4"),      # small: scientific, four significant digits
    (1.2345678, "1.235"),
    (123.456, "123.5"),
    (0.5, "0.5"),                   # no padding zeros
    (3.0, "3"),
    (35000.0, "35,000"),            # thousands separated, whole once four digits are whole
    (48908.4, "48,908"),
    (-3.14159, "-3.142"),
    (2.5e9, "2.5e9"),
    (726, "726"),                   # integers stay integers
    (1234567, "1,234,567"),
    (0, "0"),
    (float("inf"), "∞"),
    (None, "–"),
])
def test_numbers_to_meaningful_digits(value, text):
    assert fmt(value) == text


def test_si_values_carry_the_english_unit_beside():
    # 48908.4 N / 4.4482216152605 N per lbf = 10994.97 lbf
    assert round(48908.4 / LBF_N) == 10995
    assert quantity(48908.4, "N") == "48,908 N (10,995 lbf)"
    assert quantity(35000 * FT_M, "m") == "10,668 m (35,000 ft)"
    # 1.44 MW / 745.6999 W per hp = 1931.07 hp
    assert round(1.44e6 / HP_W) == 1931
    assert quantity(1.44e6, "W") == "1,440,000 W (1,931 hp)"
    assert quantity(1800.0, "K") == "1,800 K (3,240 °R)"  # × 9/5
    # standard sea-level pressure is 14.696 psia
    assert round(101325.0 / PSI_PA, 2) == 14.70
    assert quantity(101325.0, "Pa") == "101,325 Pa (14.7 psia)"
    # 1 lbm/(lbf·h) = 0.45359237 kg / (4.4482216152605 N · 3600 s) = 2.8325e-5 kg/(N·s)
    assert round(1.55e-5 / (LBM_KG / (LBF_N * 3600.0)), 4) == 0.5472
    assert quantity(1.55e-5, "kg/(N·s)") == "1.55e-5 kg/(N·s) (0.5472 lbm/(lbf·h))"
    assert quantity(12.5, "%") == "12.5 %" and quantity(2.61, "s") == "2.61 s"


@pytest.mark.parametrize("key, text", [
    ("Fn_N", "Fn [N]"), ("T4_K", "T4 [K]"), ("alt_ft", "alt [ft]"), ("SM_LPC_pct", "SM LPC [%]"),
    ("t95_s", "t95 [s]"), ("TSFC_kg_per_N_s", "TSFC [kg/(N·s)]"), ("Wf_kg_s", "Wf [kg/s]"), ("N_L_rpm", "N_L [rpm]"),
    ("SM_HPC_min_pct", "SM HPC min [%]"), ("mach", "mach"), ("max transient diff [%]", "max transient diff [%]"),
])
def test_data_keys_become_headers_with_units(key, text):
    assert header(key) == text


def test_every_section_has_an_id_in_the_contents_bar(tmp_path):
    sections = [{"title": "Design point", "tables": [[{"Fn_N": 48908.4, "T4_K": 1800.0, "alt_ft": 35000.0}]]},
                {"title": "Design point", "text": "the same title twice"},
                {"title": "Values", "tables": [[{"quantity": "Fn_N", "value": 48908.4},
                                                {"quantity": "t95 GTF1 [s]", "value": 2.6138}]]},
                {"title": "Stage", "links": [("its page", "stage/index.html")]}]
    page_text = write_report(tmp_path, "A report", sections).read_text()
    page = Page(page_text)
    assert len(page.h2) == len(sections) and all(page.h2)
    assert len(set(page.h2)) == len(page.h2)
    assert page.nav == [f"#{i}" for i in page.h2]
    # units in the headers, the English unit beside the SI value
    assert "<th>Fn [N]</th>" in page_text and "<th>alt [ft]</th>" in page_text
    assert "48,908 (10,995 lbf)" in page.cells and "1,800 (3,240 °R)" in page.cells
    assert "48,908 N (10,995 lbf)" in page.cells and "2.614 s" in page.cells
    # self-contained: nothing to fetch from elsewhere
    for outside in ("http:", "https:", "<link", "src=\"http", "@import", "url("):
        assert outside not in page_text
    assert broken_links(tmp_path / "index.html") == ["stage/index.html"]  # that page was never written


def test_a_link_to_an_id_the_page_lacks_is_an_error(tmp_path):
    rows = [{"finding": "x", "verdict": "differs", "verdict_href": "#nowhere"}]
    with pytest.raises(ValueError, match="nowhere"):
        write_report(tmp_path, "A report", [{"title": "Findings", "tables": [rows]}])


INF = float("inf")


def _summary_within():
    """A summary that meets every finding's criterion."""
    def case(**kw):
        return {"limit_violations": [], "SM_LPC_min_pct": 20.0, "SM_LPC_min_phase": "cruise", **kw}

    def split(pct, hp, vs):
        return {"optimum": {"TSFC_change_pct": pct, "tailfan_offset_deg": -3.0, "extraction_change_per_string_hp": hp},
                "baseline_TSFC_vs_nominal_pct": vs, "gradient_optimum": None}

    return {
        # median ≤ 3 s, max ≤ 5 s, none over 5 s; 4 of 726 below 10 % HPC SM (about 5)
        "envelope_response": {"points": 726, "rise_time_s": {"median": 1.2, "p95": 2.8, "max": 4.1},
                              "count_rise_over_3s": 20, "count_rise_over_5s": 0, "count_never_rising": 0,
                              "count_SM_HPC_below_10pct": 4},
        # within 3 % in the transient and 1 % in steady state
        "electrical_compare": {"paper": {"max_transient_diff_pct": 3.0, "steady_diff_pct": 1.0},
                               **{q: {"max_transient_diff_pct": 2.1, "steady_diff_pct": -0.4}
                                  for q in ("generator_power", "tailfan_required_power", "motor_power")}},
        # t95 under 3 s; LPC SM held ≥ 10 as scheduled, below 10 on the baseline rule; the designed
        # EGT limit holds the end-of-life engine short of 95 %
        "takeoff": {"cases": {"mixed": {"t95_s": {"GTF1": 2.1, "GTF2": 2.6},
                                        "SM_LPC_min_pct": {"GTF1": 12.0, "GTF2": 10.5},
                                        "SM_HPC_min_pct": {"GTF1": 18.0, "GTF2": 15.0},
                                        "SM_fan_min_pct": {"GTF1": 14.0, "GTF2": 13.0, "tailfan": 16.0}}},
                    "findings": {"EGT_designed_limit": {"t95_s": {"GTF2": INF},
                                                        "EGT_regulator_in_control": {"GTF1": False, "GTF2": True}},
                                 "VBV_baseline_rule": {"SM_LPC_min_pct": {"GTF1": 7.0, "GTF2": 1.0}}}},
        # -0.45 % and -180 hp (paper about -0.5 %, -200 hp), -1.8 % (about -2), +4.2 % (about +5)
        "powersplit": {"cases": {"nominal": {"35000 ft, M 0.75": split(-0.45, -180.0, 0.0),
                                             "35000 ft, M 0.78": split(-9.0, 900.0, 0.0)},
                                 "machines_0.98": {"35000 ft, M 0.80": split(-0.4, -150.0, -1.8)},
                                 "end_of_life": {"35000 ft, M 0.80": split(-0.6, -250.0, 4.2)}}},
        # within 25 % of -0.58, -8.5, -8.2, 2.6; tightest LPC at taxi; EGT 0.9 % short of its limit at takeoff
        "mission": {"paper": {"optimized": {"cruise_TSFC_change_pct": -0.58, "power_extracted_cruise_change_pct": -8.5},
                              "deteriorated": {"SM_HPC_mean_change_pct": -8.2, "power_extracted_mean_change_pct": 2.6}},
                    "cases": {"nominal": case(SM_LPC_min_pct=11.0, SM_LPC_min_phase="taxi-out"),
                              "deteriorated": case(SM_HPC_mean_change_pct=-7.0, power_extracted_mean_change_pct=2.4,
                                                   EGT_max_K=1090.0, EGT_limit_K=1100.0, EGT_max_phase="takeoff"),
                              "optimized": case(cruise_TSFC_change_pct=-0.62, power_extracted_cruise_change_pct=-9.0)}},
    }


def _summary_outside():
    """The same summary with every finding moved past its criterion."""
    s = copy.deepcopy(_summary_within())
    e = s["envelope_response"]
    e["rise_time_s"]["max"], e["count_rise_over_5s"], e["count_never_rising"] = INF, 12, 12
    e["rise_time_s"]["median"] = 3.2
    e["count_SM_HPC_below_10pct"] = 40
    for q in ("generator_power", "tailfan_required_power", "motor_power"):
        s["electrical_compare"][q] = {"max_transient_diff_pct": 3.6, "steady_diff_pct": 1.2}
    t = s["takeoff"]
    t["cases"]["mixed"]["t95_s"]["GTF2"] = 3.4
    t["cases"]["mixed"]["SM_LPC_min_pct"]["GTF2"] = 8.0
    t["findings"]["VBV_baseline_rule"]["SM_LPC_min_pct"] = {"GTF1": 12.0, "GTF2": 11.0}
    t["findings"]["EGT_designed_limit"] = {"t95_s": {"GTF2": 2.5}, "EGT_regulator_in_control": {"GTF2": False}}
    p = s["powersplit"]["cases"]
    p["nominal"]["35000 ft, M 0.75"]["optimum"]["TSFC_change_pct"] = -0.2   # 60 % short of -0.5
    p["machines_0.98"]["35000 ft, M 0.80"]["baseline_TSFC_vs_nominal_pct"] = -0.7
    p["end_of_life"]["35000 ft, M 0.80"]["baseline_TSFC_vs_nominal_pct"] = 1.5
    c = s["mission"]["cases"]
    c["optimized"].update(cruise_TSFC_change_pct=-0.3, power_extracted_cruise_change_pct=-12.9)  # 48 %, 52 % off
    c["deteriorated"].update(SM_HPC_mean_change_pct=-2.0, power_extracted_mean_change_pct=1.4,  # 76 %, 46 % off
                             EGT_max_K=1000.0, EGT_max_phase="climb")
    c["nominal"]["limit_violations"] = [{"limit": "EGT_max"}]
    c["nominal"]["SM_LPC_min_phase"] = "cruise"
    return s


class _Fields(SimpleNamespace):
    """A summary record's stand-in: the fields a test gives, by name."""

    def values(self):
        return list(vars(self).values())

    def items(self):
        return list(vars(self).items())


def _typed(d):
    """The paper's summary from the nested dicts above: records by attribute, the cases (and
    the power split's conditions under them) still by name: studies.summary_types' layout,
    only the fields findings_rows reads."""
    def walk(v, by_name=False):
        if not isinstance(v, dict):
            return v
        if by_name:  # a case's value is a record, or (the power split's) conditions by name
            return {k: walk(x, by_name=not x.keys().isdisjoint(CONDITIONS) if isinstance(x, dict) else False)
                    for k, x in v.items()}
        return _Fields(**{k: walk(x, by_name=k == "cases") for k, x in v.items()})

    return PaperSummary(**{k: walk(v) for k, v in d.items()})


CONDITIONS = {"35000 ft, M 0.75", "35000 ft, M 0.78", "35000 ft, M 0.80"}


def test_findings_agree_within_their_criterion_and_differ_outside():
    within, outside = findings_rows(_typed(_summary_within())), findings_rows(_typed(_summary_outside()))
    assert [r["finding"] for r in within] == [r["finding"] for r in outside]
    # one row per finding: 3 envelope, 3 electrical, 5 takeoff, 3 power split (the M 0.78 sweep is not
    # one of Fig. 14's), 7 mission
    assert len(within) == 21
    for r in within:
        assert r["verdict"] == "agrees" and "verdict_href" not in r and r["criterion"], r
    for r in outside:
        assert r["verdict"] == "differs" and r["verdict_href"], r


@pytest.mark.parametrize("pct, verdict", [(-0.3, "agrees"), (-0.74, "agrees"), (-0.24, "differs"), (-0.8, "differs"),
                                          (0.5, "differs")])
def test_power_split_optimum_agrees_within_half_the_papers_figure(pct, verdict):
    # the paper's "approximately 0.5 %" better: within ±50 % of -0.5 %, i.e. -0.25 to -0.75 %
    s = _summary_within()
    s["powersplit"]["cases"]["nominal"]["35000 ft, M 0.75"]["optimum"]["TSFC_change_pct"] = pct
    row = next(r for r in findings_rows(_typed(s)) if r["finding"] == "nominal, 35000 ft, M 0.75")
    assert row["verdict"] == verdict


# the section of each study's page that explains its differences, as that study titles it
EXPLAINED = {"envelope": ("turboelectric.studies.envelope_response",
                          "10 % PLA step at every envelope point (paper Fig. 10, 11)"),
             "electrical": ("turboelectric.studies.electrical_compare", "FAA takeoff"),
             "takeoff": ("turboelectric.studies.takeoff", "The paper's two findings (Fig. 12 case)"),
             "powersplit": ("turboelectric.studies.powersplit", "Thrust-matched sweep of the tail-fan lever"),
             "mission": ("turboelectric.studies.mission", "Operability of the three cases")}


def test_every_difference_links_to_its_explanation(tmp_path):
    for sub, (module, title) in EXPLAINED.items():
        assert f'"{title}"' in inspect.getsource(importlib.import_module(module)), (module, title)
        (tmp_path / sub).mkdir()
        write_report(tmp_path / sub, sub, [{"title": "Something else first"},
                                           {"title": title, "text": "why ours differs"}])
    rows = findings_rows(_typed(_summary_outside()))
    front = write_report(tmp_path, "front", [{"title": "Our figures next to the paper's", "tables": [rows]}])
    page = Page(front.read_text())
    linked = dict(page.links)
    for r in rows:
        href = r["verdict_href"]
        assert "differs" in linked[href]  # the verdict's word is the link's text
        path, fragment = href.split("#")
        target = Page((tmp_path / path).read_text())
        assert fragment in target.ids and fragment in target.h2, href
    assert broken_links(front) == []
