"""Tokenizer and parser of the NPSS / T-MATS map syntax: text to scalar statements and
tables (axes and values with the line of each), every syntax error a `MapFormatError`.

The grammar is described in `turboelectric.maps.npss`, which turns the tables into maps.
"""

import re
from dataclasses import dataclass, field

import numpy as np

from turboelectric.errors import InputError

# the reader in npss.py is this module's one caller; nothing else here is public API (the
# error is, as turboelectric.maps.npss.MapFormatError)
__all__ = ["MapFormatError", "_Parser", "_Table", "_Tok", "_tokenize"]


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
