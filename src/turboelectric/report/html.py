"""The HTML report: one self-contained page, figures inline, read as a results page.

Numbers are shown to meaningful digits (`fmt`), with their unit in the column header or
beside the value; an SI value the field usually quotes in English units gets those beside
it (`quantity`, ENGLISH). Column names that are data keys with a unit suffix (`Fn_N`,
`SM_LPC_pct`) become readable headers with the unit (`header`: "Fn [N]"). Every section's
heading has an id (`anchor`) and the contents bar at the top of the page links to each.
A column named "verdict" ("agrees" / "differs") is marked in colour; a row's
`<column>_href` entry makes that column's cell a link (to the paragraph that explains a
difference, say) and is not shown as a column of its own. No external CSS, JS or fonts:
the page opens offline.
"""

from __future__ import annotations

import base64
import html
import math
import numbers
import re
from html.parser import HTMLParser
from pathlib import Path

import numpy as np

from turboelectric.units import FT, HP, LBF, PSI, RANKINE, TSFC_IMPERIAL

SIGNIFICANT = 4

# SI unit → (the field's English unit, the SI value of one of it): the units the STARC-ABL
# literature quotes beside SI (altitude in ft, thrust in lbf, shaft power in hp, absolute
# temperature in °R, TSFC in lbm/(lbf·h), pressure in psia).
ENGLISH = {
    "m": ("ft", FT),
    "N": ("lbf", LBF),
    "W": ("hp", HP),
    "K": ("°R", RANKINE),
    "kg/(N·s)": ("lbm/(lbf·h)", TSFC_IMPERIAL),
    "Pa": ("psia", PSI),
}

# data-key suffix → unit, longest first so that `_kg_per_N_s` wins over `_s`. Absent on
# purpose: `_min` (minimum, not minutes) and `_h` (enthalpy as often as hours).
_SUFFIXES = (
    ("_kg_per_N_s", "kg/(N·s)"), ("_kg_N_s", "kg/(N·s)"), ("_kg_s", "kg/s"), ("_rad_s", "rad/s"),
    ("_deg_s", "°/s"), ("_m_s", "m/s"), ("_pct", "%"), ("_rpm", "rpm"), ("_deg", "°"), ("_nmi", "nmi"),
    ("_ft", "ft"), ("_hp", "hp"), ("_lbf", "lbf"), ("_MW", "MW"), ("_kW", "kW"), ("_kN", "kN"), ("_Pa", "Pa"),
    ("_kg", "kg"), ("_Hz", "Hz"), ("_m", "m"), ("_N", "N"), ("_K", "K"), ("_W", "W"), ("_V", "V"), ("_J", "J"),
    ("_s", "s"),
)
_BRACKETED = re.compile(r"^(.*\S)\s*\[([^\]]+)\]$")


def fmt(v, sig: int = SIGNIFICANT) -> str:
    """A value as a results page shows it: integers whole with thousands separators;
    floats to `sig` significant digits (trailing zeros dropped), whole numbers once the
    integer part has `sig` digits or more, scientific below 1e-3 and from 1e9 on
    ("1.235e-4"); inf as ∞, NaN and None as a dash; anything else as str()."""
    if v is None:
        return "–"
    if isinstance(v, (bool, np.bool_)):
        return "yes" if v else "no"
    if isinstance(v, numbers.Integral):
        return f"{int(v):,}"
    if not isinstance(v, numbers.Real):
        return str(v)
    v = float(v)
    if math.isnan(v):
        return "–"
    if math.isinf(v):
        return "∞" if v > 0 else "-∞"
    if v == 0.0:
        return "0"
    a = abs(v)
    if a < 1e-3 or a >= 1e9:
        mantissa, exponent = f"{v:.{sig - 1}e}".split("e")
        if "." in mantissa:
            mantissa = mantissa.rstrip("0").rstrip(".")
        return f"{mantissa}e{int(exponent)}"
    decimals = sig - 1 - math.floor(math.log10(a))
    if decimals <= 0:
        return f"{v:,.0f}"
    s = f"{v:,.{decimals}f}"
    s = s.rstrip("0").rstrip(".") if "." in s else s
    return "0" if s in ("-0", "0") else s


def english(value, unit: str):
    """(value, unit) in the field's English unit for an SI `unit` of ENGLISH, else None."""
    if unit not in ENGLISH or not isinstance(value, numbers.Real) or isinstance(value, (bool, np.bool_)):
        return None
    name, si = ENGLISH[unit]
    return float(value) / si, name


def quantity(value, unit: str | None, sig: int = SIGNIFICANT) -> str:
    """An SI value with its unit and, where the field uses one, the English unit beside it:
    quantity(48908.4, "N") is "48,908 N (10,995 lbf)"."""
    if not unit or not isinstance(value, numbers.Real) or isinstance(value, (bool, np.bool_)):
        return fmt(value, sig)
    text = f"{fmt(value, sig)}°" if unit == "°" else f"{fmt(value, sig)} {unit}"
    e = english(value, unit)
    if e is not None and math.isfinite(e[0]):
        text += f" ({fmt(e[0], sig)} {e[1]})"
    return text


def split_unit(key: str) -> tuple[str, str | None]:
    """(name, unit) of a column name: "T4 [K]" or a data key with a unit suffix ("T4_K");
    unit None where it has neither."""
    m = _BRACKETED.match(key)
    if m:
        return m.group(1), m.group(2)
    if " " not in key:
        for suffix, unit in _SUFFIXES:
            if key.endswith(suffix) and len(key) > len(suffix):
                return key[: -len(suffix)], unit
    return key, None


def _readable(name: str) -> str:
    # a spool or station subscript stays on its symbol (N_L, N_H); other underscores are spaces
    if " " in name:
        return name
    parts = name.split("_")
    out = parts[0]
    for prev, part in zip(parts, parts[1:]):
        sub = len(prev) == 1 and prev.isupper() and 0 < len(part) <= 2 and part.isupper()
        out += ("_" if sub else " ") + part
    return out


def header(key: str) -> str:
    """A column name as a header: "Fn_N" → "Fn [N]", "SM_LPC_pct" → "SM LPC [%]",
    "N_L_rpm" → "N_L [rpm]"; a name already in words stays as it is."""
    name, unit = split_unit(str(key))
    return f"{_readable(name)} [{unit}]" if unit else _readable(name)


def anchor(title: str) -> str:
    """The id a section's heading gets from its title (lower case, words joined by '-')."""
    return re.sub(r"[^a-z0-9]+", "-", str(title).lower()).strip("-") or "section"


def _img(path: Path) -> str:
    data = base64.b64encode(path.read_bytes()).decode("ascii")
    return f'<img alt="{html.escape(path.stem)}" src="data:image/png;base64,{data}">'


def _verdict(v) -> str:
    mark = {"agrees": "✔", "differs": "✘"}.get(str(v))
    if mark is None:
        return html.escape(fmt(v))
    return f'<span class="verdict {html.escape(str(v))}">{mark} {html.escape(str(v))}</span>'


def _cell(row: dict, key: str, unit_of_value: str | None) -> str:
    v = row.get(key, "")
    if key == "verdict":
        inner = _verdict(v)
        if row.get("verdict_href"):
            inner += " (why)"
    else:
        _, unit = split_unit(str(key))
        if key == "value" and unit_of_value:
            text = quantity(v, unit_of_value)
        elif isinstance(v, str):
            text = header(v) if key in ("quantity",) else v
        else:
            text = fmt(v)
            e = english(v, unit) if unit else None
            if e is not None and math.isfinite(e[0]):
                text += f" ({fmt(e[0])} {e[1]})"
        inner = html.escape(text)
    href = row.get(f"{key}_href")
    if href:
        inner = f'<a href="{html.escape(str(href))}">{inner}</a>'
    numeric = isinstance(v, numbers.Real) and not isinstance(v, (bool, np.bool_))
    return f'<td class="num">{inner}</td>' if numeric else f"<td>{inner}</td>"


def _table(rows: list[dict]) -> str:
    if not rows:
        return ""
    columns = list(dict.fromkeys(k for r in rows for k in r if not str(k).endswith("_href")))
    head = "".join(f"<th>{html.escape(header(k))}</th>" for k in columns)
    body = []
    for r in rows:
        # a quantity / value table: the value's unit is in the quantity's name
        label = r.get("quantity", r.get("finding"))
        unit = split_unit(label)[1] if isinstance(label, str) and "value" in r else None
        body.append("<tr>" + "".join(_cell(r, k, unit) for k in columns) + "</tr>")
    return f"<table><thead><tr>{head}</tr></thead><tbody>{''.join(body)}</tbody></table>"


def _paragraphs(text) -> list[str]:
    items = [text] if isinstance(text, (str, dict)) else list(text)
    out = []
    for p in items:
        if isinstance(p, dict):
            pid = f' id="{html.escape(p["id"])}"' if p.get("id") else ""
            out.append(f"<p{pid}>{html.escape(p['text'])}</p>")
        else:
            out.append(f"<p>{html.escape(p)}</p>")
    return out


def _links(links) -> str:
    items = ", ".join(f'<a href="{html.escape(href)}">{html.escape(label)}</a>' for label, href in links)
    return f'<p class="links">{items}</p>'


class _Ids(HTMLParser):
    def __init__(self):
        super().__init__()
        self.ids, self.hrefs = set(), []

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        if a.get("id"):
            self.ids.add(a["id"])
        if tag == "a" and a.get("href"):
            self.hrefs.append(a["href"])


def _parse(text: str) -> _Ids:
    p = _Ids()
    p.feed(text)
    return p


CSS = ("body{font-family:sans-serif;max-width:1100px;margin:0 auto 2em;color:#222}"
       "nav.contents{position:sticky;top:0;background:#fff;border-bottom:1px solid #ccc;padding:6px 0;"
       "font-size:90%;z-index:1;display:flex;flex-wrap:wrap;gap:.2em 1.2em}nav.contents a{white-space:nowrap}"
       "h1{margin-top:.6em}h2{scroll-margin-top:6em}"
       "table{border-collapse:collapse;margin:1em 0}td,th{border:1px solid #ccc;padding:3px 8px;"
       "text-align:left;vertical-align:top}th{background:#f3f3f3}td.num{text-align:right;white-space:nowrap}"
       ".verdict{font-weight:bold}td a{white-space:nowrap}.verdict.agrees{color:#1a7f37}.verdict.differs{color:#b35900}"
       "img{max-width:49%;margin:4px}")


def write_report(folder: Path, title: str, sections: list[dict]) -> Path:
    """Write index.html into `folder`. Each section: 'title'; optional 'id' (the heading's
    id, else `anchor(title)`; repeated ids get -2, -3, ...), 'text' (a paragraph, a list of
    them, or dicts {'text', 'id'} for paragraphs other pages link to), 'links' ((label,
    href) pairs), 'tables' (lists of row dicts; see the module notes) and 'figures' (PNG
    paths inside `folder`). A link to an id of the page itself that the page lacks is an
    error."""
    parts, nav, seen = [], [], set()
    for s in sections:
        sid = s.get("id") or anchor(s["title"])
        base, k = sid, 2
        while sid in seen:
            sid, k = f"{base}-{k}", k + 1
        seen.add(sid)
        nav.append(f'<a href="#{html.escape(sid)}">{html.escape(s["title"])}</a>')
        parts.append(f'<h2 id="{html.escape(sid)}">{html.escape(s["title"])}</h2>')
        if s.get("text"):
            parts.extend(_paragraphs(s["text"]))
        if s.get("links"):
            parts.append(_links(s["links"]))
        for t in s.get("tables", []):
            parts.append(_table(t))
        parts.extend(_img(folder / f) for f in s.get("figures", []))
    body = (f'<nav class="contents">{"".join(nav)}</nav>' if nav else "") + f"<h1>{html.escape(title)}</h1>"
    body += "".join(parts)
    parsed = _parse(body)
    missing = [h for h in parsed.hrefs if h.startswith("#") and h[1:] not in parsed.ids]
    if missing:
        raise ValueError(f"the report {title!r} links to ids it does not have: {', '.join(missing)}")
    page = (f"<!doctype html><html><head><meta charset='utf-8'><title>{html.escape(title)}</title>"
            f"<style>{CSS}</style></head><body>{body}</body></html>")
    path = Path(folder) / "index.html"
    path.write_text(page, encoding="utf-8")
    return path


def broken_links(page: Path) -> list[str]:
    """The links of a written page that lead nowhere: to a file beside it that does not
    exist, or to an id the target page lacks. Links with a scheme (http:, data:) are not
    followed."""
    page = Path(page)
    parsed = _parse(page.read_text(encoding="utf-8"))
    broken, cache = [], {page.resolve(): parsed.ids}
    for href in parsed.hrefs:
        if re.match(r"^[a-zA-Z][a-zA-Z0-9+.-]*:", href):
            continue
        path, _, fragment = href.partition("#")
        target = (page.parent / path).resolve() if path else page.resolve()
        if not target.is_file():
            broken.append(href)
            continue
        if fragment:
            if target not in cache:
                cache[target] = _parse(target.read_text(encoding="utf-8")).ids
            if fragment not in cache[target]:
                broken.append(href)
    return broken
