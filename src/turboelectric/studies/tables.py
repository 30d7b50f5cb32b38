"""Tables (CSV): a user's input tables, read one way for every study that takes one, and
the studies' own per-row outputs, written one way (`write_rows`).

UTF-8 with or without a byte-order mark (spreadsheets write one); spaces around fields
and names ignored; blank lines and lines starting with '#' are comments. Every row keeps
the line number it has in the file, so a message can name the line a user sees in their
editor and the value written there.
"""

from __future__ import annotations

import csv
from dataclasses import dataclass
from pathlib import Path

from turboelectric.errors import InputError


class TableError(InputError):
    """A user's table that cannot be read as asked; the message names the file and line."""


@dataclass(frozen=True)
class TableRow:
    """One data row: `line` its 1-based line number in the file, `fields` name → text."""

    line: int
    fields: dict


@dataclass(frozen=True)
class Table:
    """A table's column names (in file order) and its data rows."""

    path: Path
    columns: tuple
    rows: tuple

    def where(self, row: TableRow, column: str | None = None) -> str:
        """'FILE, line N[, column C]' for messages."""
        return f"{self.path}, line {row.line}" + (f", column {column}" if column else "")

    def number(self, row: TableRow, column: str) -> float:
        """The field as a finite float, or a TableError naming the line, column and text."""
        text = row.fields[column]
        try:
            x = float(text)
        except ValueError:
            raise TableError(f"{self.where(row, column)}: {text!r} is not a number") from None
        if x != x or x in (float("inf"), float("-inf")):
            raise TableError(f"{self.where(row, column)}: {text!r} is not a finite number")
        return x


def read_table(path, what: str = "table") -> Table:
    """Read a CSV table (module notes); `what` names it in messages ("mission profile")."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8-sig")
    except UnicodeDecodeError as err:
        raise TableError(f"{what} {path}: not UTF-8 text ({err.reason} at byte {err.start})") from None
    except OSError as err:
        raise TableError(f"{what} {path}: cannot be read ({err.strerror})") from None
    numbered = [(k, ln) for k, ln in enumerate(text.splitlines(), start=1)
                if ln.strip() and not ln.lstrip().startswith("#")]
    if not numbered:
        raise TableError(f"{what} {path}: no header and no rows")
    parsed = []
    for line, text in numbered:
        # line by line: an unbalanced quote must not swallow the lines after it
        try:
            parsed.append(next(csv.reader([text], skipinitialspace=True, strict=True)))
        except csv.Error as err:
            raise TableError(f"{what} {path}, line {line}: {err} in {text.strip()!r}") from None
    columns = tuple(h.strip() for h in parsed[0])
    if "" in columns:
        raise TableError(f"{what} {path}, line {numbered[0][0]}: column {columns.index('') + 1} of the header has no "
                         "name (a trailing comma?)")
    dupes = sorted({c for c in columns if columns.count(c) > 1})
    if dupes:
        raise TableError(f"{what} {path}, line {numbered[0][0]}: column {', '.join(dupes)} appears twice")
    rows = []
    for (line, _), fields in zip(numbered[1:], parsed[1:]):
        if len(fields) != len(columns):
            raise TableError(f"{what} {path}, line {line}: {len(fields)} fields, the header has {len(columns)}")
        rows.append(TableRow(line, {c: v.strip() for c, v in zip(columns, fields)}))
    return Table(path, columns, tuple(rows))


def write_rows(path: Path, rows: list[dict]) -> None:
    """Write row dicts as a CSV with the first row's keys as its header (the studies write
    into their atomic output folder, so no temporary file here)."""
    with Path(path).open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
