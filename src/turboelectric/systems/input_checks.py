"""Eager input checks at the API edge: the first offending element, named with its value and
the limit it breaks. Plain numpy; never called under jit."""

import numpy as np

from turboelectric.errors import InputError, LimitError


def first_bad(name, value, bad, limit, error=InputError) -> None:
    """Raise `error` "<name>[i] = <value> <limit>" for the first element where `bad`."""
    v = np.atleast_1d(np.asarray(value, float))
    b = np.broadcast_to(np.atleast_1d(bad), v.shape)
    if b.any():
        i = int(np.flatnonzero(b)[0])
        where = f"[{i}]" if v.size > 1 else ""
        raise error(f"{name}{where} = {v.reshape(-1)[i]:g} {limit}")


def finite_in(name, value, lo, hi, unit="", why="") -> None:
    """Reject non-finite values and values outside lo..hi [unit]; `why` explains the limit."""
    v = np.asarray(value, float)
    first_bad(name, v, ~np.isfinite(v), "is not a finite number")
    first_bad(name, v, (v < lo) | (v > hi), f"is outside {lo:g}..{hi:g}{unit}{why}", LimitError)
