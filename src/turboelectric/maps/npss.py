"""Read and write turbomachinery maps in the NPSS / T-MATS text table format.

This module is the reader's face: the format, its errors and the building of a map from
the parsed tables. The text is tokenized and parsed in `npss_parser`; the writer is
`npss_writer`, its functions re-exported here.

Syntax accepted (a subset of NPSS's input language, enough for map files)::

    // name = fan                          <- header metadata, see below
    // provenance = NASA pyCycle ...
    Subelement CompressorRlineMap S_map {  <- optional wrapper (any type and instance name)
      alphaMapDes = 0.0;                   <- scalar attributes: number or "string", ';'-ended
      NcMapDes = 0.99;
      RlineMapDes = 2.2;
      RlineStall = 1.0;
      Table TB_Wc(real alphaMap, real NcMap, real RlineMap) {
        alphaMap = 0.0 {                   <- one block per breakpoint of each outer argument
          NcMap = 0.3 {
            RlineMap = { 1.0, 1.2, 1.4 }   <- innermost argument: its breakpoints...
            WcMap    = { 121.797, 150.895, <- ...and the dependent values; arrays may span
                         179.422 }            lines inside their braces
          }
          NcMap = 0.4 { ... }
        }
        NcMap.interp = "lagrange3";        <- per-argument attributes: parsed and ignored
      }
      Table TB_PR(...) { ... }
      Table TB_eff(...) { ... }
    }

* Comments: `// ...` to end of line and `/* ... */` (may span lines, not nest).
* Numbers: decimal with optional sign, fraction and exponent (`-1.5e-3`).
* A table has one or more arguments (levels); outer levels hold `arg = value { ... }` blocks
  with strictly increasing values, the innermost level an `arg = { ... }` array followed by
  one dependent `name = { ... }` array of the same length.  The grid must be rectilinear: the
  innermost breakpoints are the same in every block.  Scalar statements may also appear at
  top level, outside any Subelement.
* Leading arguments beyond the two a map needs (e.g. `alphaMap`, the variable-vane angle) are
  selectors: each must have one breakpoint, or the file must give `<arg>Des` (e.g.
  `alphaMapDes`) and that breakpoint is taken.

Map contents:

* Compressor: tables TB_Wc, TB_PR and TB_eff over ([alpha,] Nc, Rline) on identical axes,
  plus scalars NcMapDes, RlineMapDes and RlineStall.
* Turbine (no TB_PR present): tables TB_Wp (or TB_Wc) and TB_eff over ([alpha,] Nc, PR), plus
  scalars NcMapDes (or NpMapDes, the NPSS name) and PRmapDes.

Header metadata: the `//` comment lines before the first statement may carry `key = value`
pairs.  `name` sets the map name (default: the file stem); each `provenance` line adds a line
to the provenance text; any of the design scalars above may be given there too (a value in
the Subelement/top level takes precedence).  Other header keys and free text are ignored.

Every syntax or content error raises `MapFormatError` naming the source, the line and what
was expected.
"""

import os
import re
from pathlib import Path

import numpy as np

# the error is the parser's, raised by both: re-exported here, where users read maps
from turboelectric.maps.npss_parser import MapFormatError, _Parser, _tokenize
from turboelectric.maps.npss_writer import format_npss_map, write_npss_map
from turboelectric.maps.types import CompressorMap, TurbineMap

__all__ = ["MapFormatError", "read_npss_map", "write_npss_map", "format_npss_map"]


# --- from tables to maps ---------------------------------------------------------------------


def _header_metadata(header):
    meta, provenance = {}, []
    for line, text in header:
        m = re.match(r"\s*([A-Za-z_]\w*)\s*=\s*(.*?)\s*$", text)
        if not m:
            continue
        key, value = m.groups()
        if key == "provenance":
            provenance.append(value)
        else:
            meta[key] = (value, line)
    return meta, "\n".join(provenance)


def _scalar(parser, header_meta, keys, what):
    """A design scalar from the attribute block, else from the header comments."""
    for key in keys:
        if key in parser.scalars:
            value, line = parser.scalars[key]
            if not isinstance(value, float):
                raise MapFormatError(parser.source, line,
                                     f"expected a number for {key!r}, got {value!r}")
            return value
    for key in keys:
        if key in header_meta:
            value, line = header_meta[key]
            try:
                return float(value)
            except ValueError:
                raise MapFormatError(parser.source, line,
                                     f"expected a number for {key!r} in the header, "
                                     f"got {value!r}") from None
    last = parser.toks[-1].line
    alts = " or ".join(repr(k) for k in keys)
    raise MapFormatError(parser.source, last,
                         f"missing {what}: expected a scalar {alts} (e.g. '{keys[0]} = 1.0;')")


def _select_2d(parser, header_meta, table):
    """Reduce a table to its last two arguments, slicing the leading selector arguments."""
    n_sel = len(table.args) - 2
    if n_sel < 0:
        raise MapFormatError(parser.source, table.line,
                             f"table {table.name!r} has {len(table.args)} argument(s); "
                             "expected at least 2 (speed and R-line/PR)")
    values = table.values
    for d in range(n_sel):
        arg, ax = table.args[d], table.axes[d]
        if ax.size == 1:
            values = values[0]
            continue
        key = f"{arg}Des"
        want = None
        if key in parser.scalars or key in header_meta:
            want = _scalar(parser, header_meta, (key,), key)
        if want is None or not np.any(ax == want):
            raise MapFormatError(
                parser.source, table.axis_lines[d],
                f"table {table.name!r} has {ax.size} {arg!r} breakpoints {ax.tolist()}; expected "
                f"one, or a scalar '{arg}Des' equal to one of them"
                + ("" if want is None else f" (got {arg}Des = {want!r})"))
        values = values[int(np.flatnonzero(ax == want)[0])]
    return table.axes[-2], table.axes[-1], values


def _require(parser, names, any_of=False):
    found = [n for n in names if n in parser.tables]
    if (any_of and not found) or (not any_of and len(found) < len(names)):
        have = ", ".join(parser.tables) or "none"
        want = (" or " if any_of else ", ").join(names)
        raise MapFormatError(parser.source, parser.toks[-1].line,
                             f"expected table(s) {want}; found {have}")
    return found


def _same_axes(parser, ref, other, a_ref, a_other):
    for k, (x, y) in enumerate(zip(a_ref, a_other)):
        if x.shape != y.shape or not np.array_equal(x, y):
            arg = other.args[len(other.args) - 2 + k]
            raise MapFormatError(parser.source, other.axis_lines[len(other.args) - 2 + k],
                                 f"table {other.name!r} {arg!r} breakpoints differ from table "
                                 f"{ref.name!r}'s; expected identical axes")


def _build(parser, header, name):
    meta, provenance = _header_metadata(header)
    if "name" in meta:
        name = meta["name"][0]
    if "TB_PR" in parser.tables:
        _require(parser, ["TB_Wc", "TB_PR", "TB_eff"])
        tabs = [parser.tables[k] for k in ("TB_Wc", "TB_PR", "TB_eff")]
        grids = [_select_2d(parser, meta, t) for t in tabs]
        for t, g in zip(tabs[1:], grids[1:]):
            _same_axes(parser, tabs[0], t, grids[0][:2], g[:2])
        Nc, Rline = grids[0][:2]
        kwargs = dict(
            name=name, Nc=Nc, Rline=Rline, Wc=grids[0][2], PR=grids[1][2], eff=grids[2][2],
            Rline_stall=_scalar(parser, meta, ("RlineStall",), "stall R-line"),
            NcMap_des=_scalar(parser, meta, ("NcMapDes",), "design map speed"),
            RlineMap_des=_scalar(parser, meta, ("RlineMapDes",), "design R-line"),
            provenance=provenance)
        cls, line = CompressorMap, tabs[0].line
    else:
        flow = _require(parser, ["TB_Wp", "TB_Wc"], any_of=True)[0]
        _require(parser, [flow, "TB_eff"])
        tabs = [parser.tables[flow], parser.tables["TB_eff"]]
        grids = [_select_2d(parser, meta, t) for t in tabs]
        _same_axes(parser, tabs[0], tabs[1], grids[0][:2], grids[1][:2])
        Nc, PR = grids[0][:2]
        kwargs = dict(
            name=name, Nc=Nc, PR=PR, Wp=grids[0][2], eff=grids[1][2],
            NcMap_des=_scalar(parser, meta, ("NcMapDes", "NpMapDes"), "design map speed"),
            PRmap_des=_scalar(parser, meta, ("PRmapDes",), "design map pressure ratio"),
            provenance=provenance)
        cls, line = TurbineMap, tabs[0].line
    try:
        return cls(**kwargs)
    except ValueError as err:
        raise MapFormatError(parser.source, line, f"invalid map content: {err}") from None


def _looks_like_text(obj):
    return isinstance(obj, str) and ("\n" in obj or "{" in obj)


def read_npss_map(path_or_text, *, source=None, name=None) -> CompressorMap | TurbineMap:
    """Read a compressor or turbine map from an NPSS-format file or text.

    path_or_text: a path (str or os.PathLike), or the file contents (a str containing a
        newline or '{').
    source: label used in error messages (default: the path, or '<text>').
    name: map name when the header has no `name = ...` line (default: the file stem, or
        'map').
    Raises MapFormatError (a ValueError) on any syntax or content error.
    """
    if _looks_like_text(path_or_text):
        text = path_or_text
        source = source or "<text>"
        name = name or "map"
    else:
        path = Path(os.fspath(path_or_text))
        try:
            text = path.read_text()
        except UnicodeDecodeError as e:
            line = e.object[:e.start].count(b"\n") + 1
            raise MapFormatError(str(path), line, f"not a text map file ({e.reason})") from None
        source = source or str(path)
        name = name or path.stem
    toks, header = _tokenize(text, source)
    parser = _Parser(toks, source).parse_file()
    return _build(parser, header, name)

