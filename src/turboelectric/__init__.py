"""turboelectric: dynamic simulation and control design of turboelectric aircraft propulsion.

Layers, lowest first (a layer imports only those before it in this list): the shared leaves
(units, notes, errors) → gas → maps → components → electrical → systems → solvers → control →
report → validation (the independent truth model) → studies → api → cli; pyproject.toml's
import-linter contract holds the code to it (tests/test_layers.py).
JAX runs in 64-bit: engine residuals need more than single precision to reach 1e-8.
"""

import os

# XLA:CPU's older loop emitters, not its new fusion emitters, for the programs here (the
# plant's long elementwise chains): they compile faster and hold less memory. Measured on
# the 2-core machine (benchmarks/bench_paper.py --xla-defaults, back to back): the whole
# `paper` run 222 s against 241 s, peak memory 1.6 GiB against 2.3 GiB; the steady,
# controller and takeoff stages, which compile most, 121 s against 149 s, while the
# mission's stepping is 5 s slower. XLA reads the flags when its CPU backend starts, so
# this has to be set before the first computation; a user's own setting of the flag
# wins, and TURBOELECTRIC_XLA_DEFAULTS=1 leaves XLA as it comes (jax is pinned, so the
# flag is known to this XLA).
if "xla_cpu_use_fusion_emitters" not in os.environ.get("XLA_FLAGS", "") and os.environ.get(
        "TURBOELECTRIC_XLA_DEFAULTS") != "1":
    os.environ["XLA_FLAGS"] = (os.environ.get("XLA_FLAGS", "") + " --xla_cpu_use_fusion_emitters=false").strip()

import jax  # noqa: E402

jax.config.update("jax_enable_x64", True)

__version__ = "0.1.0"


def use_compilation_cache(folder) -> None:
    """Keep compiled XLA programs in `folder` (created if missing) and load them from there
    when the same program is asked for again: in a later run, and in the same run after
    `report.writer.release_memory` dropped the in-memory copies between stages (a stage
    that shares a program with an earlier one then loads it in well under a second
    instead of compiling it for tens). Every program is kept, the small ones too: the
    run asks for hundreds of them (lookups, eager array operations, each compiled again
    after every release), and loading one costs a fraction of compiling it
    (benchmarks/bench_compile.py measures both)."""
    os.makedirs(folder, exist_ok=True)
    jax.config.update("jax_compilation_cache_dir", str(folder))
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)

