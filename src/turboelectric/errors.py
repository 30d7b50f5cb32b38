"""The exceptions turboelectric raises on purpose, under one base.

`except TurboelectricError` catches what the package itself refuses or fails at (the
command line prints it as its one `error: ...` line) and lets a bug's exception through
with its traceback. Each class keeps the builtin it replaced as a second base, so code
written against `ValueError` or `RuntimeError` goes on catching what it caught.

A bottom-layer module: it imports nothing from turboelectric, so any module can import it.
"""

from __future__ import annotations


class TurboelectricError(Exception):
    """Base of every error turboelectric raises on purpose; not raised itself."""


# ValueError as a second base: callers and tests that predate this module catch it.
class InputError(TurboelectricError, ValueError):
    """An input refused: the message names the input, the value given and the range or form
    it must take."""


class LimitError(InputError):
    """An operating point or value outside a modelled range (the flight envelope, the
    atmosphere, the PLA range, a map's or the gas properties' range); the message names it
    and the range."""


# RuntimeError as a second base, for the same reason as InputError's ValueError.
class ConvergenceError(TurboelectricError, RuntimeError):
    """A solver did not converge, or its result went non-finite; the message names where
    (the point, case or time) and by how much when that is known."""


# FloatingPointError (an ArithmeticError) as a second base: the checks it replaced raised that.
class NonFiniteError(ConvergenceError, FloatingPointError):
    """A model's result went non-finite (NaN or inf) where it must not; the message names
    the quantity and where."""
