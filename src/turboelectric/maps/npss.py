"""Read and write turbomachinery maps in the NPSS / T-MATS text table format.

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
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from turboelectric.errors import InputError
from turboelectric.maps.types import CompressorMap, TurbineMap

__all__ = ["MapFormatError", "read_npss_map", "write_npss_map", "format_npss_map"]


class MapFormatError(InputError):
    """A map file could not be read: `source` (file or '<text>'), `line` (1-based), `reason`."""

    def __init__(self, source, line, reason):
        self.source = source
        self.line = line
        self.reason = reason
        super().__init__(f"{source}:{line}: {reason}")


# --- tokenizer -------------------------------------------------------------------------------

_NUMBER = r"[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?"
_TOKEN = re.compile(
    rf"(?P<ws>[ \t\r\f\v]+)|(?P<nl>\n)|(?P<lc>//[^\n]*)|(?P<bc>/\*)"
    # Atomic number group: "1.2x0" must fail as a whole word, not split into "1." + "2x0".
    rf"|(?P<num>(?>{_NUMBER}))(?![A-Za-z0-9_.])|(?P<id>[A-Za-z_][A-Za-z0-9_.]*)"
    rf"|(?P<str>\"[^\"\n]*\")|(?P<punct>[{{}}(),;=])"
)


_BAD = re.compile(r"[^\s{}(),;=]+|.")


@dataclass(frozen=True)
class _Tok:
    kind: str  # 'num', 'id', 'str', 'punct', 'bad' (unparseable word), 'eof'
    text: str
    line: int

    def describe(self):
        return "end of file" if self.kind == "eof" else repr(self.text)


def _tokenize(text, source):
    """Tokens with line numbers, plus the `//` comment lines that precede the first token."""
    toks, header = [], []
    pos, line = 0, 1
    while pos < len(text):
        m = _TOKEN.match(text, pos)
        if m is None:
            # Handed to the parser as one bad word, so the error can say what was expected
            # there ("a number in the 'WcMap' array") rather than just "bad character".
            m = _BAD.match(text, pos)
            toks.append(_Tok("bad", m.group(0), line))
            pos = m.end()
            continue
        kind = m.lastgroup
        if kind == "nl":
            line += 1
        elif kind == "lc":
            if not toks:
                header.append((line, m.group(0)[2:]))
        elif kind == "bc":
            end = text.find("*/", m.end())
            if end < 0:
                raise MapFormatError(source, line, "unterminated '/*' comment; expected '*/'")
            line += text.count("\n", m.end(), end)
            pos = end + 2
            continue
        elif kind != "ws":
            toks.append(_Tok(kind, m.group(0), line))
        pos = m.end()
    # End-of-file errors name the last line of the file, not the empty one after its newline.
    last_line = max(1, text.count("\n") + (0 if text.endswith("\n") else 1))
    toks.append(_Tok("eof", "", last_line))
    return toks, header


# --- parser ----------------------------------------------------------------------------------


@dataclass
class _Table:
    name: str
    args: list
    line: int
    axes: list = field(default_factory=list)  # one np.ndarray per argument
    values: np.ndarray = None  # shape = tuple(len(a) for a in axes)
    out_name: str = ""
    axis_lines: list = field(default_factory=list)  # line of each axis' first breakpoint
    attrs: dict = field(default_factory=dict)


class _Parser:
    def __init__(self, toks, source):
        self.toks = toks
        self.i = 0
        self.source = source
        self.scalars = {}  # name -> (value, line)
        self.tables = {}  # name -> _Table

    # token helpers
    def peek(self, k=0):
        return self.toks[min(self.i + k, len(self.toks) - 1)]

    def next(self):
        tok = self.peek()
        self.i += 1
        return tok

    def fail(self, tok, expected, context=""):
        where = f" {context}" if context else ""
        prev = self.toks[self.i - 2] if self.i >= 2 else None
        if context.startswith("after") and prev is not None and prev.line != tok.line:
            # A missing delimiter is only noticed at the next token, possibly lines later.
            where += f" (line {prev.line})"
        raise MapFormatError(self.source, tok.line,
                             f"expected {expected}{where}, got {tok.describe()}")

    def expect(self, text, context=""):
        tok = self.next()
        if tok.text != text or tok.kind not in ("punct", "id"):
            self.fail(tok, repr(text), context)
        return tok

    def expect_kind(self, kind, what, context=""):
        tok = self.next()
        if tok.kind != kind:
            self.fail(tok, what, context)
        return tok

    # grammar
    def parse_file(self):
        self.parse_statements(top=True)
        return self

    def parse_statements(self, top, opener=None, what=""):
        while True:
            tok = self.peek()
            if tok.kind == "eof":
                if top:
                    return
                raise MapFormatError(self.source, tok.line,
                                     f"unexpected end of file; expected '}}' to close {what} "
                                     f"opened at line {opener.line}")
            if tok.kind == "punct" and tok.text == "}":
                if top:
                    raise MapFormatError(self.source, tok.line,
                                         "unbalanced '}' at top level: more '}' than '{' "
                                         "(some block closed early); expected a statement")
                self.next()
                return
            if tok.kind != "id":
                self.fail(tok, "a statement ('Subelement', 'Table' or 'name = value;')"
                          + ("" if top else f" or '}}' closing {what} of line {opener.line}"))
            if tok.text == "Subelement":
                self.parse_subelement()
            elif tok.text == "Table":
                self.parse_table()
            else:
                self.parse_scalar()

    def parse_subelement(self):
        kw = self.next()
        typ = self.expect_kind("id", "a Subelement type name", "after 'Subelement'")
        inst = self.expect_kind("id", "a Subelement instance name", f"after '{typ.text}'")
        self.expect("{", f"to open Subelement {inst.text}")
        self.parse_statements(top=False, opener=kw,
                              what=f"'Subelement {typ.text} {inst.text}'")

    def parse_value(self, context):
        tok = self.next()
        if tok.kind == "num":
            return float(tok.text)
        if tok.kind == "str":
            return tok.text[1:-1]
        self.fail(tok, "a number or a \"string\"", context)

    def parse_scalar(self):
        name = self.next()
        self.expect("=", f"after {name.text!r}")
        value = self.parse_value(f"as the value of {name.text!r}")
        self.expect(";", f"after the value of {name.text!r}")
        self.scalars[name.text] = (value, name.line)

    def parse_array(self, name_tok):
        opener = self.expect("{", f"to open the {name_tok.text!r} array")
        vals = []
        while True:
            tok = self.next()
            if tok.kind != "num":
                self.fail(tok, "a number", f"in the {name_tok.text!r} array (line {opener.line})")
            vals.append(float(tok.text))
            sep = self.next()
            if sep.kind == "punct" and sep.text == "}":
                break
            if not (sep.kind == "punct" and sep.text == ","):
                self.fail(sep, "',' or '}'", f"after a number in the {name_tok.text!r} array "
                          f"opened at line {opener.line}")
        if self.peek().text == ";" and self.peek().kind == "punct":
            self.next()
        return np.array(vals), opener.line

    def parse_table(self):
        kw = self.next()
        name = self.expect_kind("id", "a table name", "after 'Table'")
        if name.text in self.tables:
            raise MapFormatError(self.source, name.line,
                                 f"table {name.text!r} defined twice (first at line "
                                 f"{self.tables[name.text].line}); expected one definition")
        self.expect("(", f"after 'Table {name.text}'")
        args = []
        while True:
            typ = self.next()
            if typ.kind != "id" or typ.text != "real":
                self.fail(typ, "'real'", f"in the argument list of table {name.text!r}")
            arg = self.expect_kind("id", "an argument name", f"in table {name.text!r}")
            args.append(arg.text)
            sep = self.next()
            if sep.text == ")":
                break
            if sep.text != ",":
                self.fail(sep, "',' or ')'", f"in the argument list of table {name.text!r}")
        opener = self.expect("{", f"to open table {name.text!r}")
        table = _Table(name.text, args, kw.line)
        table.axis_lines = [None] * len(args)
        grid = self.parse_level(table, 0, opener, f"table {name.text!r}", top=True)
        table.values = grid
        self.tables[name.text] = table

    def parse_table_attr(self, table):
        name = self.next()
        self.expect("=", f"after {name.text!r}")
        value = self.parse_value(f"as the value of {name.text!r}")
        self.expect(";", f"after the value of {name.text!r}")
        table.attrs[name.text] = value

    def parse_level(self, table, depth, opener, what, top=False):
        """Parse the blocks of argument `depth` up to the closing '}' of `opener`."""
        arg = table.args[depth]
        innermost = depth == len(table.args) - 1
        keys, subs = [], []
        result = None
        while True:
            tok = self.peek()
            if tok.kind == "punct" and tok.text == "}":
                self.next()
                break
            if tok.kind == "eof":
                raise MapFormatError(self.source, tok.line,
                                     f"unexpected end of file; expected '}}' to close {what} "
                                     f"opened at line {opener.line}")
            if top and tok.kind == "id" and "." in tok.text:
                self.parse_table_attr(table)
                continue
            if tok.kind != "id" or tok.text != arg:
                if not innermost:
                    exp = f"'{arg} = <value> {{' or '}}'"
                elif result is None:
                    exp = f"'{arg} = {{ ... }}'"
                else:
                    exp = "'}'"
                self.fail(tok, exp, f"in {what} (opened at line {opener.line})")
            self.next()
            self.expect("=", f"after {arg!r}")
            if innermost:
                if result is not None:
                    self.fail(tok, "'}'", f"in {what}: {arg!r} given twice")
                xs, xline = self.parse_array(tok)
                out = self.expect_kind("id", "the dependent array 'name = { ... }'",
                                       f"after the {arg!r} array in {what}")
                self.expect("=", f"after {out.text!r}")
                ys, yline = self.parse_array(out)
                self._check_increasing(xs, arg, xline)
                if ys.size != xs.size:
                    raise MapFormatError(
                        self.source, yline,
                        f"{out.text!r} has {ys.size} values; expected {xs.size} to match the "
                        f"{arg!r} breakpoints of line {xline}")
                if table.out_name and out.text != table.out_name:
                    raise MapFormatError(self.source, out.line,
                                         f"expected dependent array {table.out_name!r} as in "
                                         f"the rest of table {table.name!r}, got {out.text!r}")
                table.out_name = out.text
                result = self._merge_axis(table, depth, xs, xline), ys
            else:
                key = self.expect_kind("num", f"a number as the {arg!r} breakpoint",
                                       f"after '{arg} ='")
                block = self.expect("{", f"after '{arg} = {key.text}'")
                sub = self.parse_level(table, depth + 1, block, f"block '{arg} = {key.text}'")
                if keys and float(key.text) <= keys[-1][0]:
                    raise MapFormatError(
                        self.source, key.line,
                        f"{arg!r} breakpoints must be strictly increasing; expected a value "
                        f"above {keys[-1][0]!r} (line {keys[-1][1]}), got {key.text}")
                keys.append((float(key.text), key.line))
                subs.append(sub)
        if innermost:
            if result is None:
                raise MapFormatError(self.source, opener.line,
                                     f"{what} is empty; expected '{arg} = {{ ... }}' and a "
                                     "dependent array")
            return result[1]
        if not keys:
            raise MapFormatError(self.source, opener.line,
                                 f"{what} is empty; expected '{arg} = <value> {{ ... }}' blocks")
        self._merge_axis(table, depth, np.array([k for k, _ in keys]), keys[0][1])
        return np.stack(subs)

    def _check_increasing(self, xs, arg, line):
        steps = np.diff(xs)
        if np.any(steps <= 0):
            k = int(np.argmax(steps <= 0))
            raise MapFormatError(self.source, line,
                                 f"{arg!r} breakpoints must be strictly increasing; expected a "
                                 f"value above {float(xs[k])!r}, got {float(xs[k + 1])!r} (position {k + 2})")

    def _merge_axis(self, table, depth, values, line):
        """Record an axis, or check it against the one already seen (rectilinear grid)."""
        arg = table.args[depth]
        while len(table.axes) <= depth:
            table.axes.append(None)
        seen = table.axes[depth]
        if seen is None:
            table.axes[depth] = values
            table.axis_lines[depth] = line
        elif seen.shape != values.shape or not np.array_equal(seen, values):
            raise MapFormatError(
                self.source, line,
                f"{arg!r} breakpoints {values.tolist()} differ from those at line "
                f"{table.axis_lines[depth]} ({seen.tolist()}); expected a rectilinear grid "
                f"with the same breakpoints in every block of table {table.name!r}")
        return values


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


# --- writer ----------------------------------------------------------------------------------


def _fmt(v):
    # repr round-trips a float64 exactly and keeps tabulated values as short as they were.
    return repr(float(v))


def _array_lines(label, values, indent, per_line):
    head = f"{indent}{label} = {{ "
    pad = " " * len(head)
    chunks = [", ".join(_fmt(v) for v in values[k:k + per_line])
              for k in range(0, len(values), per_line)]
    lines = [head + chunks[0]]
    for c in chunks[1:]:
        lines[-1] += ","
        lines.append(pad + c)
    lines[-1] += " }"
    return lines


def _table_lines(tname, args, axes, values, out_name, selector, indent, per_line):
    """Lines of one table; `selector` = (arg, value) adds a single-valued outer level."""
    sig = ", ".join(f"real {a}" for a in ([selector[0]] if selector else []) + list(args))
    lines = [f"{indent}Table {tname}({sig}) {{"]
    inner = indent + "  "
    if selector:
        lines.append(f"{inner}{selector[0]} = {_fmt(selector[1])} {{")
        inner += "  "
    width = max(len(args[1]), len(out_name))
    for k, key in enumerate(axes[0]):
        lines.append(f"{inner}{args[0]} = {_fmt(key)} {{")
        lines += _array_lines(args[1].ljust(width), axes[1], inner + "  ", per_line)
        lines += _array_lines(out_name.ljust(width), values[k], inner + "  ", per_line)
        lines.append(f"{inner}}}")
    if selector:
        lines.append(f"{indent}  }}")
    lines.append(f"{indent}}}")
    return lines


def format_npss_map(m: CompressorMap | TurbineMap, *, alpha=None, comments=(),
                    per_line=8) -> str:
    """NPSS-format text of a map (the inverse of `read_npss_map`).

    alpha: if given, the tables get a single-valued outer `alphaMap` level at this vane angle
        [deg] and the attribute block an `alphaMapDes`, as in NPSS files.
    comments: extra free-text header lines (written as `//` comments after the metadata).
    per_line: numbers per line before an array continues on the next line.
    """
    out = [f"// name = {m.name}"]
    out += [f"// provenance = {p}" for p in m.provenance.splitlines()]
    out += [f"// {c}" if c else "//" for c in comments]
    sel = ("alphaMap", alpha) if alpha is not None else None
    if isinstance(m, CompressorMap):
        out.append("Subelement CompressorRlineMap S_map {")
        if alpha is not None:
            out.append(f"  alphaMapDes = {_fmt(alpha)};")
        out += [f"  NcMapDes = {_fmt(m.NcMap_des)};",
                f"  RlineMapDes = {_fmt(m.RlineMap_des)};",
                f"  RlineStall = {_fmt(m.Rline_stall)};"]
        args, axes = ("NcMap", "RlineMap"), (m.Nc, m.Rline)
        tables = (("TB_Wc", "WcMap", m.Wc), ("TB_PR", "PRmap", m.PR), ("TB_eff", "effMap", m.eff))
    elif isinstance(m, TurbineMap):
        out.append("Subelement TurbinePRmap S_map {")
        if alpha is not None:
            out.append(f"  alphaMapDes = {_fmt(alpha)};")
        out += [f"  NpMapDes = {_fmt(m.NcMap_des)};",
                f"  PRmapDes = {_fmt(m.PRmap_des)};"]
        args, axes = ("NpMap", "PRmap"), (m.Nc, m.PR)
        tables = (("TB_Wp", "WpMap", m.Wp), ("TB_eff", "effMap", m.eff))
    else:
        raise TypeError(f"expected a CompressorMap or TurbineMap, got {type(m).__name__}")
    for tname, out_name, values in tables:
        out.append("")
        out += _table_lines(tname, args, axes, np.asarray(values), out_name, sel, "  ",
                            per_line)
    out.append("}")
    return "\n".join(out) + "\n"


def write_npss_map(m: CompressorMap | TurbineMap, path, **kwargs) -> None:
    """Write `format_npss_map(m, **kwargs)` to `path`."""
    Path(path).write_text(format_npss_map(m, **kwargs))
