"""Compiled programs that several stages of a run share, kept across memory releases.

A long run drops JAX's caches between its stages (`report.writer.release_memory`) so
that each stage's programs do not pile up. The few programs every stage calls (the
closed loop, the STARC-ABL steady solve, the GTF point solve) would then be traced,
lowered and loaded again by each stage: 3 to 10 s apiece every time, even with the
compilation cache on disk. `kept` holds their compiled executables itself, keyed by the
arguments' shapes, dtypes and tree structure, so a later stage calls the program
directly: no tracing, no lowering, no loading.
"""

from __future__ import annotations

import jax
import numpy as np

# XLA options for a program that runs a handful of times per compile and whose compile
# time is mostly LLVM's (the power split's thrust-matched solve with its gradient, the
# PWLM's linearizations): optimization level 0 compiles it faster and runs it a few times
# slower, which such a program never notices. Where XLA's own passes dominate (the
# Newton solves of the trims) it buys nothing, and programs that step (the closed loop,
# the detailed electrical model, the envelope solves the schedule design repeats) keep
# XLA's default. benchmarks/bench_paper.py measures the whole run.
SHORT_RUN = {"xla_backend_optimization_level": 0}


def _signature(args, static):
    leaves, tree = jax.tree_util.tree_flatten(args)
    # weak types are part of a compiled program's signature (a Python float is weakly
    # typed); the dtype itself, not its name, is the key: naming every leaf's dtype cost
    # a fleet's block more than its Python work besides
    return tree, tuple(sorted(static.items())), tuple(
        (np.shape(v), getattr(v, "dtype", type(v)), bool(getattr(v, "weak_type", not hasattr(v, "dtype"))))
        for v in leaves)


class kept:  # noqa: N801 (used like a decorator, as jax.jit is)
    """Wrap a jitted function: calls with the same signature reuse one compiled program,
    which outlives `jax.clear_caches`. Static arguments are passed by keyword."""

    def __init__(self, jitted):
        self._jitted = jitted
        self._programs = {}
        self.__wrapped__ = jitted
        self.__doc__ = getattr(jitted, "__doc__", None)

    def __call__(self, *args, **static):
        return self._program(args, static)(*args)

    def prepare(self, *args, **static) -> None:
        """Compile the program for these arguments' signature without running it (any of
        them may be a jax.ShapeDtypeStruct): a process can compile while the inputs are
        still being computed, and with a compilation cache on disk every other process
        then loads the program instead of compiling it."""
        self._program(args, static)

    def _program(self, args, static):
        key = _signature(args, static)
        program = self._programs.get(key)
        if program is None:
            program = self._programs[key] = self._jitted.lower(*args, **static).compile()
        return program
