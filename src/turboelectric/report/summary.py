"""The base of the typed summaries the studies and the validation hand on (studies.
summary_types has the studies' own): a record's JSON is `report.writer.jsonable` of it,
its fields in order under their own names (or a `json_name`); a field declared with
`optional()` is left out of the JSON while it is None (a part a run did not compute, not a
value it did not reach: an unreached time is inf, and null in the JSON).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Generic, TypeVar

__all__ = ["ByHealth", "PerGTF", "PerMachine", "Record", "Spread", "optional"]

T = TypeVar("T")


def optional():
    """A field a run may leave out (module notes): None by default, absent from the JSON
    while None."""
    return field(default=None, metadata={"json_omit_none": True})


class Record:
    """Base of the summary types: their named fields as (name, value) pairs, for tables."""

    def items(self):
        return [(f.name, getattr(self, f.name)) for f in dataclasses.fields(self)
                if not (f.metadata.get("json_omit_none") and getattr(self, f.name) is None)]

    def values(self):
        return [v for _, v in self.items()]


@dataclass(frozen=True)
class PerGTF(Record, Generic[T]):
    """One figure of each GTF."""

    GTF1: T
    GTF2: T


@dataclass(frozen=True)
class PerMachine(Record):
    """One figure of each GTF and of the tail fan."""

    GTF1: float
    GTF2: float
    tailfan: float


@dataclass(frozen=True)
class Spread(Record):
    """Least, median and largest of a figure over a set."""

    min: float
    median: float
    max: float


@dataclass(frozen=True)
class ByHealth(Record, Generic[T]):
    """One figure of the new and of the end-of-life engine."""

    new: T
    eol: T
